"""Write every generated robot/avatar model to a folder (for viewers and for users who want files).

``python -m motiontrans.model_files OUT_DIR`` writes ``franka_inspire.xml``, ``inspire_hand.xml``
(mocap-driven), ``inspire_hand_fixed.xml``, ``hand_avatar.xml``, ``franka_inspire.urdf``,
``franka.urdf`` and ``inspire_hand.urdf``. Files are written atomically (temp file, then rename)
and are byte-identical from run to run.

It sits above both model packages (the robot's and the person's avatar): the robot model does not
depend on the human side.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

from motiontrans.human.avatar import hand_avatar_mjcf
from motiontrans.robots import mjcf, urdf


def model_texts() -> dict[str, str]:
    return {
        "franka_inspire.xml": mjcf.franka_inspire_mjcf(),
        "inspire_hand.xml": mjcf.inspire_hand_mjcf(floating="mocap"),
        "inspire_hand_fixed.xml": mjcf.inspire_hand_mjcf(floating="fixed"),
        "hand_avatar.xml": hand_avatar_mjcf(),
        "franka_inspire.urdf": urdf.franka_inspire_urdf(),
        "franka.urdf": urdf.franka_urdf(),
        "inspire_hand.urdf": urdf.inspire_hand_urdf(),
    }


def _write_atomic(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_model_files(directory: Path | str) -> dict[str, Path]:
    """Write all models into ``directory`` (created if needed); returns name -> path."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    for name, text in model_texts().items():
        _write_atomic(out / name, text)
        paths[name] = out / name
    return paths


if __name__ == "__main__":  # pragma: no cover
    for path in write_model_files(sys.argv[1] if len(sys.argv) > 1 else ".").values():
        print(path)
