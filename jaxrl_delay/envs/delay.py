"""The delay line: a ring buffer of the last ``d_max + 1`` entries, for every delayed env.

The structural env's line holds commanded forces [N]; the gymnax wrappers'
(:mod:`jaxrl_delay.envs.gymnax_delay`) hold actions or observations, any pytree of arrays. Each
leaf of the buffer has a static leading axis of length ``d_max + 1``, and an integer head points
at the newest entry. The entry that takes effect now is the one pushed ``delay`` steps ago::

    applied = buffer[(head - delay) % (d_max + 1)]

``delay`` is an ordinary traced integer, so environments with different delays share one
compiled program (and vmap). A line starts with every slot holding one value (:func:`full`;
:func:`init` is all zeros), which is what comes out while it fills: the structural env sees no
force for the first ``delay`` steps, a delayed gymnax action is the noop.

A hand-written buffer: Brax's and delayed_env_wrapper's delay wrappers size the buffer by the
delay itself, which fixes the delay at trace time and so cannot vmap over delays.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class DelayLine:
    buffer: Any  # (d_max + 1, ...) per leaf, e.g. commanded forces [N]; any pytree of arrays
    head: jnp.ndarray  # int32 index of the newest entry


def full(d_max: int, value) -> DelayLine:
    """A line that can hold delays of 0..d_max steps, every slot holding ``value`` (a pytree)."""
    buffer = jax.tree.map(lambda x: jnp.broadcast_to(jnp.asarray(x), (d_max + 1,) + jnp.shape(x)), value)
    return DelayLine(buffer=buffer, head=jnp.zeros((), jnp.int32))


def init(d_max: int, dtype=jnp.float32) -> DelayLine:
    """An empty line of scalars (all zeros) that can hold delays of 0..d_max steps."""
    return DelayLine(buffer=jnp.zeros((d_max + 1,), dtype), head=jnp.zeros((), jnp.int32))


def size(line: DelayLine) -> int:
    """``d_max + 1``, the static number of slots."""
    return jax.tree.leaves(line.buffer)[0].shape[0]


def push(line: DelayLine, entry) -> DelayLine:
    """Append the newest entry (the buffer's pytree structure); the oldest slot is overwritten."""
    head = (line.head + 1) % size(line)
    return DelayLine(buffer=jax.tree.map(lambda buf, x: buf.at[head].set(x), line.buffer, entry), head=head)


def read(line: DelayLine, delay) -> Any:
    """The entry pushed ``delay`` pushes ago (0 = the newest).

    An integer array of delays reads one entry for each, stacked along a new leading axis.
    """
    index = (line.head - delay) % size(line)
    return jax.tree.map(lambda buf: buf[index], line.buffer)


def in_flight(line: DelayLine, delay) -> jnp.ndarray:
    """(d_max,) bool: which entries of :func:`pending` are really in flight (j < delay)."""
    return jnp.arange(size(line) - 1) < delay


def pending(line: DelayLine, delay, fill=0.0) -> Any:
    """Entries already pushed but not yet applied, soonest first, padded to d_max with ``fill``.

    Entry j is the one that takes effect j + 1 pushes from now; entries j >= delay are
    ``fill`` because nothing is in flight that far ahead. ``fill`` is one value for every leaf
    or a pytree like the entries; each of its leaves broadcasts against the (d_max, ...) leaf
    it pads (so it may hold one padding entry per row) and takes that leaf's dtype, so integer
    actions stay integers.
    """
    mask = in_flight(line, delay)
    values = read(line, delay - 1 - jnp.arange(mask.shape[0]))
    if jax.tree.structure(fill) != jax.tree.structure(values):
        fill = jax.tree.map(lambda _: fill, values)

    def pad(v, f):
        rows = mask.reshape(mask.shape + (1,) * (v.ndim - 1))
        return jnp.where(rows, v, jnp.asarray(f, v.dtype))

    return jax.tree.map(pad, values, fill)
