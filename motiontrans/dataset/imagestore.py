"""JPEG frames in a zarr v3 group of per-episode arrays of variable-length bytes.

Layout (format 2)::

    images.zarr/
        zarr.json          the group; attributes: layout, ``episodes`` (array names in episode order)
        <key>/             one episode: a 1-D array of its frames, one JPEG an element
            zarr.json      array metadata; attributes: codec, size, ``frames``, ``jpeg_bytes``
            c/0, c/1, ...  shard files of at most ``frames_per_shard`` frames

``<key>`` is the episode's content key (:func:`motiontrans.dataset.shards.images_key`): a hash of
the JPEG bytes it holds and of the layout parameters. An array is written once, into a temporary
sibling that is renamed onto its key, and never changed afterwards: adding an episode writes one new
array and rewrites the group's ``zarr.json`` (the episode list), nothing else. Global frame ``i`` is
element ``i - start`` of the episode array that covers it, in the group's episode order.

Why this and not the imagecodecs JPEG codec: that codec only works in ``zarr_format=2`` arrays,
and zarr v2 has no sharding, so one frame a chunk means one file a frame (a million files for a
large dataset). Here every frame is still its own chunk (one JPEG, the bytes ``prepare`` made,
never re-encoded) but chunks are packed into one shard file per episode (or per
``frames_per_shard`` frames of a long one) by zarr's ``sharding_indexed`` codec. A shard is only as
long as its episode, so its index costs 16 bytes a frame, not 16 bytes a ``frames_per_shard`` slot.
Any zarr 3 reader opens an episode array (``arr[i]`` gives the JPEG bytes); the training loader
reads the shard indexes once and then fetches a frame with one ``pread``, because a zarr-API
element read costs about 1.4 ms here against 0.35 ms to decode the JPEG.

Shard file layout (zarr v3 sharding spec, index at the end, checked on open):
``[chunk 0][chunk 1]...[index: n x (offset u64, nbytes u64) little endian][crc32c u32]``; an
inner chunk is the ``vlen-bytes`` encoding of one element: ``u32 count (=1), u32 length, bytes``.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import struct
import tempfile
import threading
import warnings
from collections import OrderedDict
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import google_crc32c
import numpy as np
import zarr
from numpy.typing import NDArray

from motiontrans.io import write_json_atomic

_MISSING = np.uint64(2**64 - 1)
_VLEN_HEADER = struct.Struct("<II")  # count, length
STORE_LAYOUT = "motiontrans-episode-arrays"
# Descriptors a reader keeps open at most: an episode is a file, and thousands of episodes would
# otherwise exhaust the usual limit of 1,024 descriptors a process.
MAX_OPEN_FILES = 256


@contextlib.contextmanager
def _quiet_vlen_warning() -> Iterator[None]:
    # zarr flags variable-length bytes as lacking a final v3 spec; the layout we rely on is
    # checked explicitly in ImageStoreReader, so the warning adds nothing for us.
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*does not have a Zarr V3 specification.*")
        yield


def write_episode_array(
    store: Path, key: str, jpegs: Sequence[bytes], *, frames_per_shard: int, attributes: dict[str, Any]
) -> None:
    """Write one episode's JPEGs as the array ``store/key``: into a temporary sibling first, renamed
    onto ``key`` only when complete, so a crash never leaves a partial array under its key."""
    if not jpegs:
        raise ValueError("an episode array needs at least one frame")
    store = Path(store)
    store.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{key}.", suffix=".tmp", dir=store))
    try:
        n = len(jpegs)
        attrs = {**attributes, "frames": n, "jpeg_bytes": sum(len(j) for j in jpegs)}
        with _quiet_vlen_warning():
            array = zarr.create_array(
                str(tmp / "a"),
                shape=(n,),
                chunks=(1,),
                shards=(min(n, frames_per_shard),),
                dtype="bytes",
                compressors=None,
                fill_value=b"",
                attributes=attrs,
                zarr_format=3,
            )
            block = np.empty(n, dtype=object)
            block[:] = list(jpegs)
            array[:] = block
        os.replace(tmp / "a", store / key)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def write_store_group(store: Path, keys: Sequence[str]) -> None:
    """The group's ``zarr.json``: which episode arrays make the store, in episode order."""
    write_json_atomic(
        Path(store) / "zarr.json",
        {
            "zarr_format": 3,
            "node_type": "group",
            "attributes": {"layout": STORE_LAYOUT, "episodes": list(keys)},
        },
    )


def store_episode_keys(store: Path) -> list[str]:
    meta_path = Path(store) / "zarr.json"
    try:
        meta = json.loads(meta_path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{meta_path}: image store group metadata missing") from None
    attrs = meta.get("attributes", {}) if isinstance(meta, dict) else {}
    if meta.get("node_type") != "group" or attrs.get("layout") != STORE_LAYOUT:
        raise ValueError(f"{meta_path}: not a {STORE_LAYOUT} image store (shards format too old?)")
    return [str(k) for k in attrs["episodes"]]


def episode_array_attributes(store: Path, key: str) -> dict[str, Any]:
    attrs: dict[str, Any] = json.loads((Path(store) / key / "zarr.json").read_text())["attributes"]
    return attrs


def read_episode_ends(store: Path) -> NDArray[np.int64]:
    """Cumulative episode ends (the Diffusion Policy ``episode_ends`` convention)."""
    lengths = [int(episode_array_attributes(store, k)["frames"]) for k in store_episode_keys(store)]
    return np.cumsum(np.asarray(lengths, dtype=np.int64))


def read_with_zarr(store: Path, index: int) -> bytes:
    """One frame through the zarr API (slow; for checks and for other tools)."""
    ends = read_episode_ends(store)
    episode = int(np.searchsorted(ends, index, side="right"))
    local = index - (int(ends[episode - 1]) if episode else 0)
    with _quiet_vlen_warning():
        array = zarr.open_array(str(Path(store) / store_episode_keys(store)[episode]), mode="r")
        selection: Any = array.get_basic_selection(slice(local, local + 1))
        return bytes(selection[0])


class ImageStoreReader:
    """Random access to the JPEG bytes of an image store by global frame index.

    Index parsing happens once (in the process that builds the reader); file handles open lazily
    per process and at most MAX_OPEN_FILES stay open (least recently used closed first, never one
    a read is using), so a reader can be handed to DataLoader workers (pread needs no shared offset).
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        keys = store_episode_keys(self.path)
        self.attributes: dict[str, Any] = {}
        files: list[Path] = []
        offsets: list[NDArray[np.int64]] = []
        nbytes: list[NDArray[np.int64]] = []
        file_of: list[NDArray[np.int32]] = []
        for key in keys:
            array_dir = self.path / key
            meta = json.loads((array_dir / "zarr.json").read_text())
            self.attributes = {
                k: v for k, v in meta.get("attributes", {}).items() if k not in ("frames", "jpeg_bytes")
            }
            n, per_shard = _check_layout(meta, array_dir)
            for s in range(-(-n // per_shard)):
                file = array_dir / "c" / str(s)
                count = min(per_shard, n - s * per_shard)
                index = _read_shard_index(file, per_shard)[:count]
                if np.any(index[:, 0] == _MISSING):
                    raise ValueError(f"{file}: shard has missing frames")
                offsets.append(index[:, 0].astype(np.int64))
                nbytes.append(index[:, 1].astype(np.int64))
                file_of.append(np.full(count, len(files), dtype=np.int32))
                files.append(file)
        if not files:
            raise ValueError(f"{self.path}: image store has no episodes")
        self._files = files
        self.offsets = np.concatenate(offsets)
        self.nbytes = np.concatenate(nbytes)
        self.file_of = np.concatenate(file_of)
        self.n_frames = len(self.offsets)
        self._fds: OrderedDict[int, list[int]] = OrderedDict()  # file -> [fd, reads in flight]
        self._pid = os.getpid()
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return self.n_frames

    @property
    def n_files(self) -> int:
        return len(self._files)

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_fds"] = OrderedDict()
        del state["_lock"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._lock = threading.Lock()

    def _acquire(self, file: int) -> int:
        with self._lock:  # threads share descriptors: pread uses no file offset
            if self._pid != os.getpid():  # forked: never share descriptors across processes
                self._fds, self._pid = OrderedDict(), os.getpid()
            entry = self._fds.get(file)
            if entry is None:
                self._evict_idle(MAX_OPEN_FILES - 1)
                entry = [os.open(self._files[file], os.O_RDONLY), 0]
                self._fds[file] = entry
            else:
                self._fds.move_to_end(file)
            entry[1] += 1
            return entry[0]

    def _release(self, file: int) -> None:
        with self._lock:
            entry = self._fds.get(file)
            if entry is not None:
                entry[1] -= 1

    def _evict_idle(self, keep: int) -> None:
        """Close least recently used descriptors no read is using until at most ``keep`` remain."""
        for file in list(self._fds):
            if len(self._fds) <= keep:
                return
            fd, in_flight = self._fds[file]
            if in_flight == 0:
                del self._fds[file]
                os.close(fd)

    def get(self, index: int) -> memoryview:
        """The JPEG bytes of frame ``index`` (a view; valid until the next call's buffer is freed)."""
        if not 0 <= index < self.n_frames:
            raise IndexError(index)
        size = int(self.nbytes[index])
        file = int(self.file_of[index])
        fd = self._acquire(file)
        try:
            raw = os.pread(fd, size, int(self.offsets[index]))
        finally:
            self._release(file)
        count, length = _VLEN_HEADER.unpack_from(raw)
        if count != 1 or length != size - _VLEN_HEADER.size:
            raise ValueError(f"{self.path}: frame {index} is not a single vlen-bytes element")
        return memoryview(raw)[_VLEN_HEADER.size :]

    def close(self) -> None:
        with self._lock:
            for fd, _ in self._fds.values():
                os.close(fd)
            self._fds = OrderedDict()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            if self._pid == os.getpid():
                self.close()


def _check_layout(meta: dict[str, Any], where: Path) -> tuple[int, int]:
    """Accept exactly the layout we write: 1-D vlen bytes, 1-element chunks, index at the end."""
    problem = None
    codecs = meta.get("codecs", [])
    if meta.get("zarr_format") != 3 or meta.get("data_type") != "variable_length_bytes":
        problem = "not a zarr v3 variable-length-bytes array"
    elif len(meta.get("shape", [])) != 1 or len(codecs) != 1 or codecs[0].get("name") != "sharding_indexed":
        problem = "not a 1-D array with one sharding codec"
    else:
        conf = codecs[0]["configuration"]
        inner = [c["name"] for c in conf["codecs"]]
        index = [c["name"] for c in conf["index_codecs"]]
        endian = conf["index_codecs"][0].get("configuration", {}).get("endian")
        if conf["chunk_shape"] != [1] or inner != ["vlen-bytes"]:
            problem = "inner chunks are not single vlen-bytes elements"
        elif index != ["bytes", "crc32c"] or endian != "little" or conf.get("index_location") != "end":
            problem = "shard index is not little-endian + crc32c at the end"
        elif meta.get("chunk_key_encoding", {}).get("configuration", {}).get("separator") != "/":
            problem = "unexpected chunk key encoding"
    if problem:
        raise ValueError(f"{where}: {problem}")
    return int(meta["shape"][0]), int(meta["chunk_grid"]["configuration"]["chunk_shape"][0])


def _read_shard_index(file: Path, chunks_per_shard: int) -> NDArray[np.uint64]:
    size = chunks_per_shard * 16 + 4
    with open(file, "rb") as handle:
        handle.seek(-size, os.SEEK_END)
        blob = handle.read(size)
    body, crc = blob[:-4], blob[-4:]
    if np.uint32(google_crc32c.value(body)).tobytes() != crc:
        raise ValueError(f"{file}: shard index checksum mismatch")
    return np.frombuffer(body, dtype="<u8").reshape(chunks_per_shard, 2)
