"""Checkpoint size, write time and the memory a write needs, for two study parts' training states.

The states are those the study's parts train (built by ``runner.prepare`` and ``init``, no
training needed: a checkpoint's size and cost depend on the shapes only):

* ``methods``: 120 runs (4 methods x 3 delays x 10 seeds), paper_matched, 6000-step episodes,
  a replay of 10 episodes per run;
* ``delay_aware``: 10 runs at 5 s that observe the forces in flight (506 inputs per observation).

Two writers, each in a fresh subprocess so its peak resident memory (``ru_maxrss``) is its own:

* ``streamed``: :func:`jaxrl_delay.run.checkpoint.save`, the project's (shard by shard to a file);
* ``msgpack``: the peer, ``flax.serialization.msgpack_serialize`` of the whole state
  dict in memory, then one write (what a flax user writes without orbax).

"extra memory" is the peak resident memory during the write (sampled every 2 ms) minus the
resident memory just before it. Usage: ``python benchmarks/bench_checkpoint.py`` (about two minutes).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import harness  # noqa: E402
from _provenance import machine, provenance  # noqa: E402

PARTS = {
    "methods": ["experiment=paper_matched", "grid.seeds=[0,1,2,3,4,5,6,7,8,9]",
                "methods.names=[one_step,n_step,delay_shifted,filtered]"],
    "delay_aware": ["experiment=paper_matched", "grid.seeds=[0,1,2,3,4,5,6,7,8,9]", "agent=dqn", "methods=one_step",
                    "observe=pending", "grid.delays=[5.0]"],
}


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


def measure(part: str, writer: str) -> dict:
    harness.configure_xla(2)
    import jax

    from jaxrl_delay.run import checkpoint, runner

    cfg = harness.compose([*PARTS[part], "eval.records=[]"])
    with tempfile.TemporaryDirectory() as tmp:
        prep = runner.prepare(cfg, tmp)
        state = prep.init(prep.run_params)
        jax.block_until_ready(state)
        state_mb = sum(x.nbytes for x in jax.tree.leaves(state)) / 1e6
        path = Path(tmp) / "state.ckpt"
        before = rss_mb()
        peak = [before]
        done = threading.Event()

        def sample():  # ru_maxrss is the process's lifetime peak; sample the write's own
            while not done.is_set():
                peak[0] = max(peak[0], rss_mb())
                time.sleep(0.002)

        sampler = threading.Thread(target=sample)
        sampler.start()
        t0 = time.perf_counter()
        if writer == "streamed":
            size = checkpoint.save(path, state, {"episodes_done": 0}, {})
        else:
            from flax import serialization

            blob = serialization.msgpack_serialize({"state": serialization.to_state_dict(jax.device_get(state))})
            with open(path, "wb") as f:
                f.write(blob)
                f.flush()
                os.fsync(f.fileno())
            size = len(blob)
        seconds = time.perf_counter() - t0
        done.set()
        sampler.join()
        peak = max(peak[0], rss_mb())
    return {"part": part, "writer": writer, "runs": len(prep.exp.runs), "state_mb": state_mb,
            "file_mb": size / 1e6, "write_s": seconds, "rss_before_mb": before, "peak_rss_mb": peak,
            "extra_memory_mb": peak - before}


def main() -> None:
    rows = []
    for part in PARTS:
        for writer in ("streamed", "msgpack"):
            out = subprocess.run([sys.executable, __file__, part, writer], capture_output=True, text=True)
            if out.returncode:
                raise SystemExit(out.stderr[-3000:])
            rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
            r = rows[-1]
            print(f"{r['part']:>12s} {r['writer']:>9s}: {r['runs']:4d} runs, state {r['state_mb']:7.0f} MB, file "
                  f"{r['file_mb']:7.0f} MB, write {r['write_s']:5.2f} s, extra memory {r['extra_memory_mb']:7.0f} MB",
                  flush=True)
    out_path = Path(__file__).resolve().parent / "results" / "bench_checkpoint.json"
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps({"provenance": provenance(), "machine": machine(), "cases": rows}, indent=2) + "\n")
    print(f"wrote {out_path}")


if __name__ == "__main__":
    if len(sys.argv) == 3:
        print(json.dumps(measure(sys.argv[1], sys.argv[2])))
    else:
        main()
