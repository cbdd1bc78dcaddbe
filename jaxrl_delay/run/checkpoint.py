"""Atomic, streamed checkpoints of the training state between chunks.

One file holds everything a resume needs: the batched training state, the metric and evaluation
history and a JSON header (the episode counter, a fingerprint of the config, and the shape and
dtype of every array). It is written to a temporary file in the same folder, flushed to disk and
renamed over the old one (:mod:`jaxrl_delay.files`), so the checkpoint on disk is always the old
one or the new one, never half of either.

The state is streamed: each array is written shard by shard, straight from the device buffers,
so writing never holds a second in-memory copy of the replay (the largest array: about 240 MB per
run when the forces in flight are observed). Reading maps the file and fills the template's
arrays one at a time.

Layout: ``MAGIC``, an 8-byte little-endian header length, the UTF-8 JSON header, then the raw
C-order bytes of every state leaf (in ``jax.tree.leaves`` order) and of every history array.

Hand-written instead of orbax: the state is one pytree written by one process, orbax-checkpoint
pulls in some forty packages (tensorstore, Google Cloud clients) for features this does not
need, and its writes of host-sharded arrays go through the same per-shard copies this avoids.
"""

from __future__ import annotations

import json
import os
import struct
from pathlib import Path

import jax
import numpy as np

from ..files import temporary_path

MAGIC = b"JAXRL_DELAY_CKPT_V2\n"


def _shards(leaf):
    """The leaf's data as host arrays, one at a time, whose concatenation along axis 0 is the
    whole array (a generator: at most one shard is on the host at once)."""
    if not isinstance(leaf, jax.Array) or leaf.is_fully_replicated:
        yield np.asarray(leaf)
        return
    by_start = {}
    for shard in leaf.addressable_shards:
        index = shard.index
        if any(s != slice(None) and (s.start, s.stop) != (0, n) for s, n in zip(index[1:], leaf.shape[1:])):
            raise ValueError(f"checkpoint: arrays must be split along their first axis only, got {index}")
        by_start.setdefault(index[0].start or 0, shard)
    for start in sorted(by_start):
        yield np.asarray(by_start[start].data)


def _entry(array) -> dict:
    return {"shape": list(array.shape), "dtype": np.dtype(array.dtype).str}


def save(path: Path, state, meta: dict, history: dict) -> int:
    """Write ``state`` (any pytree of arrays), ``meta`` (JSON) and ``history`` (name -> array).
    Returns the file's size in bytes."""
    path = Path(path)
    leaves = jax.tree.leaves(state)
    history = {k: np.asarray(v) for k, v in history.items()}
    header = json.dumps({
        "meta": meta,
        "leaves": [_entry(leaf) for leaf in leaves],
        "history": [[k, _entry(v)] for k, v in history.items()],  # a list: the order the bytes follow
    }, sort_keys=True).encode()
    tmp = temporary_path(path)
    with open(tmp, "wb") as f:
        f.write(MAGIC + struct.pack("<Q", len(header)) + header)
        for leaf in leaves:
            for shard in _shards(leaf):
                f.write(memoryview(np.ascontiguousarray(shard)).cast("B"))
        for value in history.values():
            f.write(memoryview(np.ascontiguousarray(value)).cast("B"))
        f.flush()
        os.fsync(f.fileno())
        size = f.tell()
    os.replace(tmp, path)
    return size


def _read_header(f, path):
    if f.read(len(MAGIC)) != MAGIC:
        raise ValueError(f"{path}: not a jaxrl_delay checkpoint (or one of an older format); "
                         "delete it to start over")
    (length,) = struct.unpack("<Q", f.read(8))
    return json.loads(f.read(length)), len(MAGIC) + 8 + length


def load(path: Path, state_template):
    """Returns ``(state, meta, history)``: host arrays shaped like ``state_template``'s leaves."""
    path = Path(path)
    with open(path, "rb") as f:
        header, offset = _read_header(f, path)
    leaves, treedef = jax.tree.flatten(state_template)
    if len(header["leaves"]) != len(leaves):
        raise ValueError(f"{path}: holds {len(header['leaves'])} arrays, the training state has {len(leaves)}")
    data = np.memmap(path, mode="r", dtype=np.uint8)

    def take(entry):
        nonlocal offset
        dtype, shape = np.dtype(entry["dtype"]), tuple(entry["shape"])
        count = int(np.prod(shape, dtype=np.int64))
        out = np.array(data[offset:offset + count * dtype.itemsize].view(dtype).reshape(shape))
        offset += count * dtype.itemsize
        return out

    restored = []
    for entry, like in zip(header["leaves"], leaves):
        array = take(entry)
        if array.shape != tuple(like.shape) or array.dtype != like.dtype:
            raise ValueError(f"{path}: an array of shape {array.shape} {array.dtype} where the training state has "
                             f"{tuple(like.shape)} {like.dtype}")
        restored.append(array)
    history = {k: take(entry) for k, entry in header["history"]}
    return jax.tree.unflatten(treedef, restored), header["meta"], history
