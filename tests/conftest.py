"""Test-wide settings: headless CPU rendering, no analytics, no network."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
os.environ.setdefault("DVC_NO_ANALYTICS", "1")
os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

# tests/interop runs against real LeRobot in its own venv (lerobot_interop.sh), never in this suite.
collect_ignore = ["interop"]
