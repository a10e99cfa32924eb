"""The robot (Franka Panda + Inspire RH56 right hand) from one parameter source.

- :mod:`motiontrans.robots.params`: every number (DH, limits, mount, hand geometry, canonical hand
  joint order, fingertip frame names, human stabilised wrist -> hand base transform).
- :mod:`motiontrans.robots.tree`: the neutral kinematic tree both writers serialise.
- :mod:`motiontrans.robots.mjcf`: MuJoCo models, scene fragments, MjSpec attachment, state helpers.
- :mod:`motiontrans.robots.urdf`: URDF (with ``<mimic>``) for pinocchio.
- :mod:`motiontrans.robots.kinematics`: hand fingertip FK/Jacobians, arm FK and IK (pinocchio).

Nothing heavy is imported here; import the submodule you need.
"""
