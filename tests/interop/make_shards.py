"""Small synthetic shards for tests/interop/lerobot_interop.sh, from the factories the export tests use
(tests/dataset/conftest.py: 3 human and 2 robot sessions, 32x32 frames). Run with the project's
python from the repository root: ``python tests/interop/make_shards.py OUT_DIR``."""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from motiontrans.dataset.prepare import prepare_session, write_prepared
from motiontrans.dataset.shards import ShardsConfig, build_shards
from motiontrans.testing.dataset import write_session
from tests.dataset.conftest import DEFAULT_SESSIONS, SMALL


def make_shards(out: Path) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        dirs = []
        for i, (sid, kind, task, n) in enumerate(DEFAULT_SESSIONS):
            ingest, retarget = write_session(
                work / "ingest", work / "retarget", sid, kind=kind, task=task, n_frames=n, seed=i
            )
            write_prepared(prepare_session(ingest, retarget, SMALL), work / "prepared" / sid)
            dirs.append(work / "prepared" / sid)
        build_shards(dirs, out, ShardsConfig())


if __name__ == "__main__":
    make_shards(Path(sys.argv[1]))
