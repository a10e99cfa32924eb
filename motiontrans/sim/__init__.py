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
- :mod:`.recorders` robot and human sessions as MCAP + ``.truth.json``; :mod:`.synth` the stage;
- :mod:`.env` ``MotionTrans-v0``, the robot world as a Gymnasium environment (policy rollouts).
"""

import gymnasium as _gym

# ``gymnasium.make("MotionTrans-v0", task=..., scene=...)``: registered by name only, so importing
# the simulator does not import the environment (and its dataset conventions) until one is made.
ENV_ID = "MotionTrans-v0"
if ENV_ID not in _gym.registry:
    _gym.register(id=ENV_ID, entry_point="motiontrans.sim.env:MotionTransEnv")
