"""The simulated collection world (MuJoCo): models, scenes, tasks, scripted demonstrators and the
recorders that write sessions in the same MCAP format as the real devices.

Modules, bottom up:

- :mod:`.camera` intrinsics, OpenCV <-> MuJoCo camera frames, look-at, projection;
- :mod:`.mjcf`, :mod:`.props` (primitive-geometry objects), :mod:`.scenes` (scene registry and the
  world frame: table top z = 0, user at -x looking along +x);
- :mod:`.world` one compiled world (scene + task props + clutter + embodiment + egocentric camera),
  :mod:`.render` the offscreen renderer (shadows off, JPEG out);
- :mod:`.grasp` **the grasp-assist rule** used by demonstrations and evaluation alike;
- :mod:`.motion` embodiment-neutral plans, :mod:`.robot_demo` (IK + 20 Hz control loop,
  :class:`~.robot_demo.RobotController` for policy rollouts too), :mod:`.human_demo` (hand avatar,
  human timing);
- :mod:`.tasks` the task registry (prompts, arrangements, demonstrators, rubrics),
  :mod:`.progress` traces and the Motion Progress Score, :mod:`.episode` one episode end to end;
- :mod:`.headset` / :mod:`.calibration_session` the headset, its ZED mount and calibration sessions;
- :mod:`.recorders` robot and human sessions as MCAP + ``.truth.json``; :mod:`.synth` the stage.
"""

from motiontrans.sim.env import register_env as _register_env

_register_env()
