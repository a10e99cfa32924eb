"""Tiny helpers to write MJCF text deterministically.

The simulated world is assembled from XML snippets (scenes, props, embodiments). Numbers are
always formatted the same way so that the same inputs give byte-identical model text, which keeps
synthetic data reproducible across runs.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike


def num(value: float) -> str:
    """A float as short, fixed-precision text (1e-6 resolution, no trailing zeros)."""
    text = f"{float(value):.6f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def vec(values: ArrayLike | Iterable[float]) -> str:
    return " ".join(num(v) for v in np.asarray(values, dtype=np.float64).ravel())


def attrs(**kwargs: object) -> str:
    """``key="value"`` pairs; floats and sequences are formatted with :func:`num`/:func:`vec`.

    A trailing underscore in a keyword is dropped (``class_`` -> ``class``); ``None`` is skipped.
    """
    parts = []
    for key, value in kwargs.items():
        if value is None:
            continue
        key = key.rstrip("_")
        if isinstance(value, str):
            text = value
        elif isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, int | float | np.floating | np.integer):
            text = num(float(value))
        else:
            text = vec(value)  # type: ignore[arg-type]
        parts.append(f'{key}="{text}"')
    return " ".join(parts)


def geom(**kwargs: object) -> str:
    return f"<geom {attrs(**kwargs)}/>"


def rgba_with_alpha(rgb: tuple[float, float, float], alpha: float = 1.0) -> tuple[float, float, float, float]:
    return (rgb[0], rgb[1], rgb[2], alpha)


def tag(element: str, /, **kwargs: object) -> str:
    """A self-closing element, e.g. ``tag("geom", type="box", size=(1, 1, 1))``."""
    return f"<{element} {attrs(**kwargs)}/>"
