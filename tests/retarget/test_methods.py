"""Methods registry, targets and the DexPilot pinch projection."""

from __future__ import annotations

import numpy as np
import pytest

from motiontrans.errors import ConfigError
from motiontrans.retarget.config import MethodConfig
from motiontrans.retarget.methods import METHODS, DexPilotMethod, build_method, hysteresis
from tests.retarget.factories import preset_keypoints


def test_registry():
    assert METHODS.names() == ["dexpilot", "position", "vector"]
    with pytest.raises(ConfigError, match="unknown retargeting method"):
        build_method(MethodConfig(name="nope"))


def test_vector_targets_are_scaled_wrist_to_tip_vectors():
    kp = preset_keypoints("open", 2)
    targets = build_method(MethodConfig(scaling=1.1)).targets(kp)
    np.testing.assert_allclose(targets.y, 1.1 * (kp[:, [4, 8, 12, 16, 20]] - kp[:, :1]))
    np.testing.assert_array_equal(targets.weights, 0.2)


def test_hysteresis():
    close = np.array([0, 1, 0, 0, 0, 1, 0])[:, None].astype(bool)
    far = np.array([0, 0, 0, 1, 0, 0, 0])[:, None].astype(bool)
    np.testing.assert_array_equal(hysteresis(close, far)[:, 0], [0, 1, 1, 0, 0, 1, 1])


def test_dexpilot_projects_the_pinch_only():
    method = DexPilotMethod(MethodConfig(name="dexpilot"))
    proj = method.projected(np.concatenate([preset_keypoints("open", 2), preset_keypoints("pinch", 2)]))
    assert not proj[:2].any()
    assert proj[2:, 0].all()  # thumb-index pinched
    targets = method.targets(preset_keypoints("pinch"))
    assert np.linalg.norm(targets.y[0, 0]) == pytest.approx(1e-4, rel=1e-3)
    assert targets.weights[0, 0] == pytest.approx(200 / 15)
    assert targets.weights[0, -1] == pytest.approx(1.0)


def test_config_validation():
    with pytest.raises(ValueError):
        MethodConfig(low_pass_alpha=0.0)
    with pytest.raises(ValueError):
        MethodConfig(scaling=-1.0)
