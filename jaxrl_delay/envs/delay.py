"""The actuator's delay line: a ring buffer of commanded forces.

The buffer has a static length ``d_max + 1`` and an integer head that points at the newest
command. The command that takes effect now is the one pushed ``delay`` steps ago::

    applied = buffer[(head - delay) % (d_max + 1)]

``delay`` is an ordinary traced integer, so environments with different delays share one
compiled program (and vmap). Before any command has arrived the buffer holds zeros, so the
structure sees no force for the first ``delay`` steps.

A hand-written buffer: Brax's and delayed_env_wrapper's delay wrappers size the buffer by the
delay itself, which fixes the delay at trace time and so cannot vmap over delays.
"""

from __future__ import annotations

import jax.numpy as jnp
from flax import struct


@struct.dataclass
class DelayLine:
    buffer: jnp.ndarray  # (d_max + 1,) commanded forces [N]
    head: jnp.ndarray  # int32 index of the newest command


def init(d_max: int, dtype=jnp.float32) -> DelayLine:
    """An empty line (all zeros) that can hold delays of 0..d_max steps."""
    return DelayLine(buffer=jnp.zeros((d_max + 1,), dtype), head=jnp.zeros((), jnp.int32))


def push(line: DelayLine, command) -> DelayLine:
    """Append the newest command; the oldest slot is overwritten."""
    size = line.buffer.shape[0]
    head = (line.head + 1) % size
    return DelayLine(buffer=line.buffer.at[head].set(command), head=head)


def read(line: DelayLine, delay) -> jnp.ndarray:
    """The command pushed ``delay`` pushes ago (0 = the newest)."""
    size = line.buffer.shape[0]
    return line.buffer[(line.head - delay) % size]


def pending(line: DelayLine, delay) -> jnp.ndarray:
    """Commands already issued but not yet applied, soonest first, zero-padded to d_max.

    Entry j is the command that takes effect j + 1 pushes from now; entries j >= delay are
    zero because nothing is in flight that far ahead.
    """
    size = line.buffer.shape[0]
    j = jnp.arange(size - 1)
    lag = delay - 1 - j
    values = line.buffer[(line.head - lag) % size]
    return jnp.where(j < delay, values, 0.0)
