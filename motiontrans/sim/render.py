"""Egocentric rendering: one ``mujoco.Renderer`` per world, shadows and reflections off, JPEG out.

Only recorded frames are rendered. JPEG quality is fixed so that files are byte-identical for the
same seed.
"""

from __future__ import annotations

import cv2
import numpy as np

from motiontrans.sim.world import CAMERA_NAME, World

JPEG_QUALITY = 90


class EgoRenderer:
    """Renders the world's egocentric camera at its intrinsics' size."""

    def __init__(self, world: World) -> None:
        import mujoco

        self._mj = mujoco
        self.world = world
        self.width, self.height = world.intrinsics.width, world.intrinsics.height
        self._renderer = mujoco.Renderer(world.model, self.height, self.width)
        flags = self._renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False
        self._option = mujoco.MjvOption()

    def rgb(self) -> np.ndarray:
        """(H, W, 3) uint8 RGB of the current state (call ``mj_forward`` first)."""
        self._renderer.update_scene(self.world.data, camera=CAMERA_NAME, scene_option=self._option)
        return self._renderer.render()

    def jpeg(self, quality: int = JPEG_QUALITY) -> bytes:
        return encode_jpeg(self.rgb(), quality)

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> EgoRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def encode_jpeg(rgb: np.ndarray, quality: int = JPEG_QUALITY) -> bytes:
    ok, data = cv2.imencode(
        ".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, int(quality)]
    )
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return data.tobytes()
