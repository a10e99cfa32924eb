"""Centre crop (scaled with the frame size) + resize."""

from __future__ import annotations

import numpy as np
import pytest

from motiontrans.dataset.images import ImageTransform, decode_bgr, decode_rgb_into


@pytest.mark.parametrize(
    ("size", "box"),
    [
        ((1280, 720), (320, 120, 640, 480)),  # the reference: 640x480 out of 1280x720
        ((640, 360), (160, 60, 320, 240)),  # same fraction (0.5 x 2/3) of a smaller frame
        ((2560, 1440), (640, 240, 1280, 960)),
        ((64, 48), (16, 8, 32, 32)),
        ((1279, 719), (319, 120, 640, 479)),  # 639.5 -> 640, 479.33 -> 479; odd margin: extra px right
    ],
)
def test_crop_box_keeps_the_same_fraction_of_the_frame(size: tuple[int, int], box: tuple[int, ...]) -> None:
    assert ImageTransform().crop_box(*size) == box


def test_apply_crops_the_centre_then_resizes() -> None:
    image = np.zeros((360, 640, 3), dtype=np.uint8)
    image[60:300, 160:480] = 200  # exactly the crop region of a 640x360 frame
    out = ImageTransform().apply(image)
    assert out.shape == (224, 224, 3)
    assert out.min() == 200 and out.max() == 200  # nothing from outside the crop leaks in


def test_output_size_and_crop_are_parameters() -> None:
    transform = ImageTransform(crop_width=720, crop_height=720, out_width=96, out_height=64)
    assert transform.crop_box(1280, 720) == (280, 0, 720, 720)
    assert transform.apply(np.zeros((720, 1280, 3), np.uint8)).shape == (64, 96, 3)


def test_invalid_crop_is_rejected() -> None:
    with pytest.raises(ValueError):
        ImageTransform(crop_width=2000)
    with pytest.raises(ValueError):
        ImageTransform(jpeg_quality=0)


def test_encode_then_decode_keeps_colour_order() -> None:
    bgr = np.zeros((32, 32, 3), dtype=np.uint8)
    bgr[..., 0] = 250  # blue in OpenCV order
    jpeg = ImageTransform().encode(bgr)
    assert decode_bgr(jpeg)[..., 0].mean() > 240
    rgb = np.empty((32, 32, 3), np.uint8)
    decode_rgb_into(jpeg, rgb)
    assert rgb[..., 2].mean() > 240 and rgb[..., 0].mean() < 10  # blue is the last RGB channel


def test_decode_errors_are_value_errors() -> None:
    with pytest.raises(ValueError):
        decode_bgr(b"not a jpeg")
    with pytest.raises(ValueError):
        decode_rgb_into(ImageTransform().encode(np.zeros((8, 8, 3), np.uint8)), np.empty((4, 4, 3), np.uint8))
