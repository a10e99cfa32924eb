"""What both sides of a policy socket agree on, importable with numpy and msgpack alone.

The robot PC (``motiontrans.deploy.robot``, installed with ``pip install motiontrans[robot]``) and
the policy server (``motiontrans.deploy.serve``) import this package and nothing of each other:

- :mod:`.types`: the state layout, :class:`~.types.Observation`, :class:`~.types.ActionChunk`,
  :class:`~.types.RobotFrame`, :class:`~.types.RobotCommand`;
- :mod:`.poses`: rigid poses, rot6d, states, relative <-> absolute (numpy; the loader uses the same
  functions, so training and run time cannot drift apart);
- :mod:`.actions`: a represented chunk back to absolute actions (the pose representations' inverse);
- :mod:`.wire`: the msgpack codec (typed numpy arrays, never pickle);
- :mod:`.protocol`: the policy server's messages (version 1);
- :mod:`.openpi`: openpi's dialect of them (an ``openpi_client`` talks to the same server);
- :mod:`.safety`: the safety box every command passes.

Rule (``tests/contract/test_isolation.py``): these modules import numpy, msgpack, the standard
library and the two stdlib-only project modules ``motiontrans.errors`` and
``motiontrans.registry`` -- never torch, mujoco, pinocchio, scipy, OpenCV or pyarrow.
"""
