"""Deployment: the robot side and the policy server, which share only ``motiontrans.contract``.

- :mod:`.robot` -- what runs on the robot PC: ``client`` (``PolicyLink``, ``RemotePolicy``),
  ``robot`` (``RobotInterface``, clocks, camera intrinsics), ``executor`` (chunk execution:
  ensembling, latency compensation, watchdog), ``loop`` (the 20 Hz control loop through the safety
  box), ``real`` (the real-robot adapter skeleton), ``recording`` (rollouts as format-1 robot
  recordings). It imports the contract and no policy: ``pip install motiontrans[robot]`` is enough
  (``motiontrans[robot-record]`` adds what the recorder and JPEG frames need).
- :mod:`.serve` -- what loads the model: ``server`` (``motiontrans serve-policy``), ``session``
  (what server and in-process use share), ``local`` (``LocalPolicy``: in-process), ``process``
  (``serve-policy`` as a child process), ``config`` (its settings, without torch).

Real-robot rubric sheets (``eval-sheet``) are the evaluation's: ``motiontrans.evaluate.sheet``.
See ``docs/deployment.md``.
"""
