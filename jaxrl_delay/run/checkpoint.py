"""Atomic checkpoints of the training state between chunks.

One file holds everything a resume needs (the batched training state, the episode counter,
the metric and evaluation history, and a fingerprint of the config), so it is either the old
checkpoint or the new one, never half of each: it is written to a temporary file in the same
folder, flushed to disk, then renamed over the old one (``os.replace`` is atomic on POSIX).

Hand-written instead of orbax: the state is one host-side pytree written by one process, and
orbax-checkpoint pulls in some forty packages (tensorstore, Google Cloud clients) for
features this does not need. flax.serialization provides the pytree <-> msgpack mapping.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import jax
import numpy as np
from flax import serialization


def save(path: Path, state, meta: dict, history: dict) -> None:
    path = Path(path)
    payload = {
        "state": serialization.to_state_dict(jax.device_get(state)),
        "meta": json.dumps(meta, sort_keys=True),
        "history": {k: np.asarray(v) for k, v in history.items()},
    }
    blob = serialization.msgpack_serialize(payload)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "wb") as f:
        f.write(blob)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def load(path: Path, state_template):
    """Returns (state, meta, history); the state takes the template's structure and dtypes."""
    with open(path, "rb") as f:
        payload = serialization.msgpack_restore(f.read())
    state = serialization.from_state_dict(jax.device_get(state_template), payload["state"])
    return state, json.loads(payload["meta"]), {k: np.asarray(v) for k, v in payload["history"].items()}

