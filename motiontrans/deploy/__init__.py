"""Deployment: a policy server and the robot-side client with chunked execution.

``wire`` (msgpack + typed numpy arrays), ``protocol`` (the messages), ``session`` (what server and
in-process use share), ``server`` (``motiontrans serve-policy``), ``client`` (``PolicyLink``:
served or in-process), ``robot`` (``RobotInterface``, commands, clocks), ``executor`` (chunk
execution: ensembling, latency compensation, watchdog), ``safety`` (workspace box, hand limits),
``loop`` (the 20 Hz control loop), ``real`` (the real-robot adapter skeleton), ``recording``
(rollouts as format-1 robot recordings), ``sheet`` (real-robot rubric sheets, ``eval-sheet``).
See ``docs/deployment.md``.
"""
