"""The robot PC's side of deployment: client, control loop, chunk executor, real-robot adapter and
rollout recorder. It imports ``motiontrans.contract`` (numpy, msgpack), websockets and the robot's
unit conversions, never the policy, torch, mujoco or pinocchio
(``tests/contract/test_isolation.py``, ``tests/deploy/test_robot_venv.py``)."""
