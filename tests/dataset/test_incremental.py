"""Incremental shards: arrival order, add-one cost, removals, crash + rerun, foreign folders."""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from motiontrans.dataset import shards as shards_module
from motiontrans.dataset.shards import ShardsConfig, build_shards
from motiontrans.errors import SessionError

# (session_id, kind, task, raw frames); A and B interleave in the episode order
SESSIONS: tuple[tuple[str, str, str, int], ...] = (
    ("h-b", "human", "pick_cup", 22),
    ("h-a", "human", "pick_cup", 31),
    ("h-c", "human", "wipe_table", 18),
    ("r-a", "robot", "place_box", 21),
    ("r-b", "robot", "pick_cup", 15),
)
A = ("h-b", "r-a", "h-c")
B = ("h-a", "r-b")
CONFIG = ShardsConfig(frames_per_shard=16)  # h-a (23 frames) takes two shard files


def files_of(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def stamps(root: Path) -> dict[str, tuple[int, int]]:
    return {
        str(p.relative_to(root)): (p.stat().st_ino, p.stat().st_mtime_ns)
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


@pytest.fixture
def prepared(make_prepared: Callable[..., Path]) -> dict[str, Path]:
    return {
        sid: make_prepared(sid, kind=kind, task=task, n_frames=n, seed=i)
        for i, (sid, kind, task, n) in enumerate(SESSIONS)
    }


def build(prepared: dict[str, Path], ids: Sequence[str], out: Path) -> None:
    build_shards([prepared[s] for s in ids], out, CONFIG)


def keys_of(root: Path, sid: str) -> tuple[str, str]:
    rows = pq.read_table(root / "meta/episodes.parquet").to_pydict()
    i = rows["session_id"].index(sid)
    return rows["images_key"][i], rows["stats_key"][i]


def test_arrival_order_does_not_change_a_byte(tmp_path: Path, prepared: dict[str, Path]) -> None:
    build(prepared, A + B, tmp_path / "once")
    build(prepared, A, tmp_path / "ab")
    build(prepared, A + B, tmp_path / "ab")
    build(prepared, B, tmp_path / "ba")
    build(prepared, B + A, tmp_path / "ba")
    once = files_of(tmp_path / "once")
    assert files_of(tmp_path / "ab") == once
    assert files_of(tmp_path / "ba") == once
    # a rerun over an up-to-date folder changes nothing either
    build(prepared, tuple(reversed(A + B)), tmp_path / "once")
    assert files_of(tmp_path / "once") == once


def test_adding_one_episode_writes_only_its_files_and_the_metadata(
    tmp_path: Path, prepared: dict[str, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "ds"
    build(prepared, ("h-b", "h-c", "r-a", "r-b"), out)
    before = stamps(out)
    written: list[str] = []
    computed: list[int] = []
    read: list[str] = []
    write_array, sums = shards_module.write_episode_array, shards_module.episode_sums
    read_frames = shards_module._read_frames

    def counting_read(ep: shards_module._Episode) -> object:
        read.append(str(ep.meta["session_id"]))
        return read_frames(ep)

    def counting_write(store: Path, key: str, *args: object, **kwargs: object) -> None:
        written.append(key)
        write_array(store, key, *args, **kwargs)  # type: ignore[arg-type]

    def counting_sums(*args: object) -> object:
        computed.append(1)
        return sums(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(shards_module, "write_episode_array", counting_write)
    monkeypatch.setattr(shards_module, "episode_sums", counting_sums)
    monkeypatch.setattr(shards_module, "_read_frames", counting_read)
    build(prepared, A + B, out)
    images_key, stats_key = keys_of(out, "h-a")
    # one array written, one episode's sums computed, one prepared table read (the other
    # episodes' rows come from the previous data/frames.parquet)
    assert written == [images_key] and computed == [1] and read == ["h-a"]
    after = stamps(out)
    added = sorted(set(after) - set(before))
    assert added == sorted(
        [
            f"images.zarr/{images_key}/zarr.json",
            f"images.zarr/{images_key}/c/0",
            f"images.zarr/{images_key}/c/1",
            f"meta/episode_stats/{stats_key}.json",
        ]
    )
    rewritten = sorted(k for k in before if after[k] != before[k])
    assert rewritten == [
        "data/frames.parquet",
        "images.zarr/zarr.json",
        "meta/episodes.parquet",
        "meta/info.json",
        "meta/stats.json",
        "meta/tasks.parquet",
    ]
    assert set(before) <= set(after)  # the other episodes' files: same inode, same mtime


def test_a_removed_session_takes_its_files_with_it(tmp_path: Path, prepared: dict[str, Path]) -> None:
    build(prepared, A + B, tmp_path / "ds")
    gone_images, gone_stats = keys_of(tmp_path / "ds", "h-a")
    build(prepared, (*A, "r-b"), tmp_path / "ds")
    build(prepared, (*A, "r-b"), tmp_path / "clean")
    assert files_of(tmp_path / "ds") == files_of(tmp_path / "clean")
    assert not (tmp_path / "ds/images.zarr" / gone_images).exists()
    assert not (tmp_path / "ds/meta/episode_stats" / f"{gone_stats}.json").exists()


def test_a_crash_mid_run_then_a_rerun_gives_the_clean_bytes(
    tmp_path: Path, prepared: dict[str, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "ds"
    build(prepared, A, out)
    write_array = shards_module.write_episode_array
    calls: list[str] = []

    def crash_on_second(store: Path, key: str, *args: object, **kwargs: object) -> None:
        calls.append(key)
        if len(calls) == 2:  # die half way through an array: a temporary is all it leaves
            (store / f".{key}.crash.tmp" / "c").mkdir(parents=True)
            (store / f".{key}.crash.tmp" / "c" / "0").write_bytes(b"half")
            raise RuntimeError("killed")
        write_array(store, key, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(shards_module, "write_episode_array", crash_on_second)
    with pytest.raises(RuntimeError):
        build(prepared, A + B, out)
    # every array under a final name is whole (it has its metadata); the old dataset still reads
    for array in (out / "images.zarr").iterdir():
        assert array.name.startswith(".") or array.name == "zarr.json" or (array / "zarr.json").is_file()
    assert json.loads((out / "meta/info.json").read_text())["totals"]["episodes"] == 3
    monkeypatch.undo()

    def crash_in_metadata(*args: object, **kwargs: object) -> None:
        raise RuntimeError("killed")

    monkeypatch.setattr(shards_module, "merge_sums", crash_in_metadata)
    with pytest.raises(RuntimeError):
        build(prepared, A + B, out)
    monkeypatch.undo()
    build(prepared, A + B, out)
    build(prepared, A + B, tmp_path / "clean")
    assert files_of(out) == files_of(tmp_path / "clean")


def test_an_older_layout_is_replaced_and_a_foreign_folder_refused(
    tmp_path: Path, prepared: dict[str, Path]
) -> None:
    out = tmp_path / "ds"
    build(prepared, A, out)
    # format 1's global array and episode ends, as an existing output would hold them
    for rel in ("images.zarr/data/rgb/c/0", "images.zarr/meta/episode_ends/zarr.json", "meta/old.json"):
        (out / rel).parent.mkdir(parents=True, exist_ok=True)
        (out / rel).write_bytes(b"old")
    build(prepared, A, out)
    build(prepared, A, tmp_path / "clean")
    assert files_of(out) == files_of(tmp_path / "clean")
    # A frames table of format 2 (no franka_q column) with its episode list: read every episode again.
    frames = pq.read_table(out / "data/frames.parquet")
    pq.write_table(frames.drop_columns(["franka_q"]), out / "data/frames.parquet")
    build(prepared, A, out)
    assert files_of(out) == files_of(tmp_path / "clean")

    foreign = tmp_path / "notes"
    foreign.mkdir()
    (foreign / "todo.txt").write_text("keep me")
    with pytest.raises(SessionError) as info:
        build(prepared, A, foreign)
    assert info.value.code == "shards.foreign_output" and "todo.txt" in str(info.value)
    assert os.listdir(foreign) == ["todo.txt"]
    shutil.rmtree(foreign)


def test_a_prepared_table_that_does_not_match_its_digest_is_refused(
    tmp_path: Path, prepared: dict[str, Path]
) -> None:
    build(prepared, A, tmp_path / "ds")
    images = prepared["h-a"] / "images.parquet"
    images.write_bytes(images.read_bytes() + b"tampered")
    with pytest.raises(SessionError, match="images_sha256") as info:
        build(prepared, A + B, tmp_path / "ds")
    assert info.value.code == "shards.bad_episode" and info.value.session_id == "h-a"
