"""VR headset -> ZED camera calibration through a ChArUco board (paper appendix).

``calibrate(session_path, config)`` turns one calibration session into ``vr_to_camera``
(T_camera_headset): a VR-world point p reaches the camera frame at time t as
``vr_to_camera @ inv(T_world_headset(t)) @ p``.
"""

from __future__ import annotations

from motiontrans.calibration.aggregate import AGGREGATORS
from motiontrans.calibration.calibrate import (
    CalibrationConfig,
    CalibrationResult,
    calibrate,
    load_calibration,
    write_calibration,
)
from motiontrans.calibration.detect import BoardDetector, FrameDetection

__all__ = [
    "AGGREGATORS",
    "BoardDetector",
    "CalibrationConfig",
    "CalibrationResult",
    "FrameDetection",
    "calibrate",
    "load_calibration",
    "write_calibration",
]
