"""Every run-derived number in README.md and docs/*.md, checked against the archive in docs/results.

Each claim is a sentence (or a table row) quoted in a doc, written as a template whose
``{...}`` fields are the run-derived numbers. The test reads each number's source table under
``docs/results`` (the runs' long-form ``results.csv``, or an analysis table written from them),
recomputes the number, renders the template and asserts that the rendered text is in the doc.
A failure prints the text as the archive gives it, so a rerun's numbers are updated by pasting it.

The completeness check scans the results sections (``SCANNED``) for numbers with a decimal point,
a sign, a percent or pp, and fails on any that lies outside every rendered claim and every
allowlisted context (``ALLOWED``: settings, constants and delays, not results).

Improvements are the peak-displacement improvement 100 (1 - controlled / uncontrolled) [%];
held out, each seed's mean over the held-out records, then the mean over seeds with the
95 % bootstrap interval of ``jaxrl_delay.stats.bootstrap_ci`` (seed 0), as the reports do.
"""

from __future__ import annotations

import functools
import re
import string
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd
import pytest

from jaxrl_delay import stats

ROOT = Path(__file__).resolve().parents[1]
ARCHIVE = ROOT / "docs" / "results"


# --------------------------------------------------------------------------
# reading the archive
# --------------------------------------------------------------------------


@functools.lru_cache(maxsize=None)
def table(rel: str) -> pd.DataFrame:
    """A CSV table of the archive, by its path relative to docs/results."""
    path = ARCHIVE / rel
    if not path.is_file():
        raise FileNotFoundError(f"archived table {path} is missing")
    return pd.read_csv(path)


def improvement(run: str, method: str, delay: float, protocol: str = "held_out", policy: str = "final"):
    """Peak-displacement improvement [%] of ``method`` in ``run``'s results.csv at ``delay`` [s].

    A seeded learner gives a Series (seed -> mean over the protocol's records); a reference row
    (no seed: ``lqr_tuned``, ``clairvoyant``, ...) gives one float, the mean over the records."""
    t = table(f"{run}/results.csv")
    d = t[(t.metric == "peak_displacement") & (t.protocol == protocol) & np.isclose(t.delay, delay)]
    uncontrolled = d[d.method == "uncontrolled"].groupby("record").value.first()
    rows = d[(d.method == method) & (d.policy == policy)]
    if rows.empty:
        raise KeyError(f"{run}: no {method}/{policy} row at {delay} s ({protocol})")
    rows = rows.assign(imp=100.0 * (1.0 - rows.value.values / uncontrolled.loc[rows.record].values))
    if rows.seed.isna().all():
        return float(rows.imp.mean())
    return rows.groupby("seed").imp.mean()


def returns(run: str, method: str, delay: int, policy: str = "final") -> pd.Series:
    """A gymnax run's final greedy return per seed (mean over its evaluation episodes)."""
    t = table(f"{run}/results.csv")
    r = t[(t.metric == "return") & (t.method == method) & (t.policy == policy) & (t.delay == delay)]
    if r.empty:
        raise KeyError(f"{run}: no {method}/{policy} return at delay {delay}")
    return r.groupby("seed").value.mean()


def ci(values) -> tuple[float, float, float]:
    iv = stats.bootstrap_ci(np.asarray(values, dtype=np.float64), seed=0)
    return iv.mean, iv.low, iv.high


def mean(values) -> float:
    return float(np.mean(np.asarray(values, dtype=np.float64)))


def paired(a: pd.Series, b: pd.Series) -> stats.PairedComparison:
    a, b = a.sort_index(), b.sort_index()
    if list(a.index) != list(b.index):
        raise ValueError(f"unpaired seeds: {list(a.index)} and {list(b.index)}")
    return stats.paired_comparison(a.values, b.values)


def diff(a, b) -> tuple[float, float, float, float]:
    """Paired difference a - b: mean, interval, sign-flip p."""
    c = paired(a, b)
    return c.mean_difference, c.interval.low, c.interval.high, c.p_value


def holm(comparisons: list[stats.PairedComparison], index: int) -> str:
    """Holm's verdict for comparison ``index`` within the family ``comparisons``."""
    rejected = stats.holm_bonferroni([c.p_value for c in comparisons])
    return "significant" if rejected[index] else "not significant"


def holm_both(comparisons: list[stats.PairedComparison], indices) -> str:
    """``both stay``, ``one stays`` or ``neither stays``: Holm's verdict for two comparisons of a family."""
    rejected = stats.holm_bonferroni([c.p_value for c in comparisons])
    return {2: "both stay", 1: "one stays", 0: "neither stays"}[int(sum(rejected[i] for i in indices))]


# the runs
STUDY = "study/methods"
DC_HO, DC_HO_P, DC_IS = "delay_curve/held_out", "delay_curve/held_out_predicted", "delay_curve/in_sample"
SAFE = "safe_learner/held_out"
CC = "continuous_curve"
CURVE_DELAYS = [0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0]


def study(method, delay, policy="final", part=STUDY):
    return improvement(part, method, delay, "in_sample", policy)


def curve_learner(run, method="one_step", policy="final", protocol="held_out"):
    return {d: mean(improvement(run, method, d, protocol, policy)) for d in CURVE_DELAYS}


def first_below_zero(curve: dict) -> float:
    return min(d for d, v in curve.items() if v < 0)


def building(job: str, delay: float, criterion: str = "J1", abstaining: bool = False,
             rel: str = "benchmark_20story/building_study.csv") -> pd.Series:
    t = table(rel)
    rows = t[(t.job == job) & np.isclose(t.delay_s, delay) & (t.criterion == criterion)]
    rows = rows[rows.label.str.contains("abstaining, validated") == abstaining]
    if len(rows) != 1:
        raise KeyError(f"{rel}: {len(rows)} rows for {job} at {delay} s ({criterion}, abstaining={abstaining})")
    return rows.iloc[0]


def lqg_table(controller: Callable[[str], bool], building_name: str, delay: float, criterion: str,
              record: str | None = None, intensity: float | None = None) -> pd.Series:
    t = table("benchmark_lqg/benchmark_lqg.csv")
    rows = t[t.controller.map(controller) & (t.building == building_name) & np.isclose(t.delay_s, delay)
             & (t.criterion == criterion)]
    if record is not None:
        rows = rows[(rows.record == record) & np.isclose(rows.intensity, intensity)]
    if rows.empty:
        raise KeyError(f"benchmark_lqg.csv: no {criterion} rows for {building_name} at {delay} s")
    return rows.value


def is_lqg(c: str) -> bool:
    return c == "LQG"


def is_hindsight(c: str) -> bool:
    return "hindsight" in c.lower()


def is_sample(c: str) -> bool:
    return c.startswith("sample LQG")


def is_clairvoyant(c: str) -> bool:
    return c.lower().startswith("clairvoyant")


def classic(env: str, learner: str, delay: int, column: str = "final",
            rel: str = "classic_control/classic_control.csv") -> float:
    t = table(rel)
    rows = t[(t.env == env) & (t.learner == learner) & (t.delay == delay)]
    if len(rows) != 1:
        raise KeyError(f"{rel}: {len(rows)} rows for {env} {learner} at delay {delay}")
    return float(rows.iloc[0][column])


def gymnax_final(env: str, job: str, method: str, delay: int, folder: str = "classic_control"):
    return returns(f"{folder}/{env}/{job}", method, delay)


# --------------------------------------------------------------------------
# rendering
# --------------------------------------------------------------------------


class _DocFormatter(string.Formatter):
    """Numbers as the docs write them: a true minus sign; ``{:holm}``-free, plain ``format``."""

    def format_field(self, value, spec):
        text = format(value, spec)
        if isinstance(value, (int, float, np.floating, np.integer)):
            text = text.replace("-", "\u2212")
        return text


_FMT = _DocFormatter()


def _flat(values):
    out = []
    for v in values if isinstance(values, (tuple, list)) else (values,):
        out.extend(_flat(v) if isinstance(v, (tuple, list)) else [v])
    return out


@dataclass(frozen=True)
class Claim:
    doc: str
    template: str
    values: Callable[[], object]

    def render(self) -> str:
        return _FMT.format(self.template, *_flat(self.values()))


def _read(doc: str) -> str:
    return (ROOT / doc).read_text(encoding="utf-8")


F, R = "docs/findings.md", "README.md"


# --------------------------------------------------------------------------
# the claims
# --------------------------------------------------------------------------


def _study_finals():
    """The study's family for the default setting: filtered - one-step at 0, 5 and 10 s, final and best."""
    best = [paired(study("filtered", d, "best"), study("one_step", d, "best")) for d in (0, 5, 10)]
    final = [paired(study("filtered", d), study("one_step", d)) for d in (0, 5, 10)]
    return best, final


def _record_family():
    """The study's Holm family on Lucerne 260: n-step, delay-shifted and filtered minus one-step at 0, 5, 10 s."""
    return [paired(study(m, d), study("one_step", d)) for d in (0, 5, 10)
            for m in ("n_step", "delay_shifted", "filtered")]


def _best_of_claims():
    best, final = _study_finals()
    return (best[1].mean_difference, best[1].interval.low, best[1].interval.high,
            best[2].mean_difference, best[2].interval.low, best[2].interval.high,
            best[1].p_value, best[2].p_value, holm_both(best, (1, 2)), holm_both(best + final, (1, 2)),
            final[1].p_value, final[2].p_value)


def _filtered_0s():
    fam = _record_family()
    c = fam[2]
    return c.mean_difference, c.interval.low, c.interval.high, c.p_value, holm(fam, 2)


def _ablation(part, method, delay):
    return paired(study(method, delay, part=f"study/{part}"), study(method, delay))


def _ablation_family(part, rows):
    fam = [_ablation(part, m, d) for m, d in rows]
    return fam


CLAIMS: list[Claim] = [
    # ---- the study
    Claim(F, "one-step DQN reaches {:.1f} % [{:.1f}, {:.1f}] and filtered DQN {:.1f} % [{:.1f}, {:.1f}]",
          lambda: (ci(study("one_step", 0)), ci(study("filtered", 0)))),
    Claim(F, "filtered minus one-step is {:+.1f} pp [{:.1f}, {:.1f}], p = {:.3f}, {} after Holm",
          _filtered_0s),
    Claim(F, "Untrained networks, selected the same way, reach {:.1f} %; the filtered target's best of training ({:.1f} %)",
          lambda: (mean(study("one_step", 0, "chance")), mean(study("filtered", 0, "best")))),
    Claim(F, "filtered minus one-step is {:+.1f} pp [{:.1f}, {:.1f}] at 5 s and {:+.1f} pp [{:.1f}, {:.1f}] at 10 s "
             "(p = {:.4f} and {:.4f}). Within the family of the three best-of tests (0, 5 and 10 s) {} significant "
             "after Holm; within the default setting's six tests (final and best at three delays) {} significant. "
             "For the final policies the difference is not significant (p = {:.2f} and {:.2f}).",
          _best_of_claims),
    Claim(F, "every final policy amplifies the response, by {:.0f} % to {:.0f} %",
          lambda: (-max(mean(study(m, d)) for m in ("one_step", "n_step", "delay_shifted", "filtered") for d in (5, 10)),
                   -min(mean(study(m, d)) for m in ("one_step", "n_step", "delay_shifted", "filtered") for d in (5, 10)))),
    Claim(F, "The tuned LQR with the exact predictor gains {:.1f} % at 5 s and {:.1f} % at 10 s",
          lambda: (study("lqr_tuned", 5), study("lqr_tuned", 10))),
    Claim(F, "syncing the target network 20 times over the run raises one-step DQN at 0 s by {:+.1f} pp "
             "(p = {:.3f}, {} after Holm within the ablation's rows)",
          lambda: (lambda fam: (fam[0].mean_difference, fam[0].p_value, holm(fam, 0)))(
              _ablation_family("ablation_sync20", [("one_step", 0), ("filtered", 0), ("one_step", 5), ("filtered", 5)]))),
    Claim(F, "it removes the filtered target's best-of advantage at 5 s ({:+.1f} pp, p = {:.2f})",
          lambda: (lambda c: (c.mean_difference, c.p_value))(
              paired(study("filtered", 5, "best", "study/ablation_sync20"), study("one_step", 5, "best", "study/ablation_sync20")))),
    Claim(F, "makes one-step DQN apply no force ({:.1f} % at 0 s), while the filtered target's best of training still reaches {:.0f} %",
          lambda: (mean(study("one_step", 0, part="study/ablation_penalty_per_N")),
                   mean(study("filtered", 0, "best", part="study/ablation_penalty_per_N")))),
    Claim(F, "less harmful at 5 s ({:.0f} % against {:.0f} %, {:+.1f} pp, p = {:.3f}, {} after Holm within the ablation's two rows)",
          lambda: (lambda fam: (mean(study("filtered", 5, part="study/ablation_unscaled")), mean(study("filtered", 5)),
                                fam[1].mean_difference, fam[1].p_value, holm(fam, 1)))(
              _ablation_family("ablation_unscaled", [("filtered", 0), ("filtered", 5)]))),
    Claim(F, "change no final policy significantly (every p ≥ {:.2f})",
          lambda: np.floor(100 * min(_ablation(p, m, d).p_value for p in ("ablation_p05", "ablation_p30", "ablation_geometric_bootstrap", "ablation_no_penalty")
                                     for m, d in ((("filtered", 0), ("filtered", 5)) if p != "ablation_no_penalty" else
                                                  (("one_step", 0), ("filtered", 0), ("one_step", 5), ("filtered", 5))))) / 100),
    Claim(F, "the two targets are level: {:.1f} % and {:.1f} %, {:+.1f} pp, p = {:.2f}",
          lambda: (lambda a, b: (mean(a), mean(b), *diff(b, a)[:1], diff(b, a)[3]))(
              study("one_step", 0, part="study/paper_structure"), study("filtered", 0, part="study/paper_structure"))),
]


def _dqn_curves():
    return {"one-step DQN": curve_learner(DC_HO), "delay-shifted n-step DQN": curve_learner(DC_HO, "delay_shifted"),
            "filtered DQN": curve_learner(DC_HO, "filtered"), "predicted-state DQN": curve_learner(DC_HO_P)}


def _short_delay_gap():
    """The largest shortfall below the tuned LQR, 0-0.1 s, of the delay-shifted and predicted-state DQN."""
    curves = _dqn_curves()
    out = []
    for name in ("delay-shifted n-step DQN", "predicted-state DQN"):
        gaps = {d: improvement(DC_HO, "lqr_tuned", d) - curves[name][d] for d in CURVE_DELAYS if d <= 0.1}
        worst = max(gaps, key=gaps.get)
        out += [gaps[worst], worst]
    return out


def _safe(method, delay, policy="abstaining"):
    return improvement(SAFE, method, delay, "held_out", policy)


def _safe_lever_abstention():
    fam = [paired(_safe("one_step", d), _safe("one_step", d, "final")) for d in CURVE_DELAYS]
    long = [i for i, d in enumerate(CURVE_DELAYS) if d >= 1]
    verdict = stats.holm_bonferroni([c.p_value for c in fam])
    return (min(fam[i].mean_difference for i in long), max(fam[i].mean_difference for i in long),
            max(fam[i].p_value for i in long), "every" if all(verdict[i] for i in long) else "not every")


def _safe_lever_shift():
    fam = [paired(_safe("delay_shifted", d), _safe("one_step", d)) for d in CURVE_DELAYS if d <= 0.5]
    verdict = stats.holm_bonferroni([c.p_value for c in fam])
    sig = [d for d, v in zip(CURVE_DELAYS, verdict) if v]
    harm = [d for d in CURVE_DELAYS if mean(_safe("delay_shifted", d)) < 0]
    return (min(c.mean_difference for c in fam), max(c.mean_difference for c in fam),
            "no delay" if not sig else " and ".join(f"{d:g} s" for d in sig), ", ".join(f"{d:g}" for d in harm))


def _cc(job, delay, method="one_step", policy="final", protocol="held_out"):
    return improvement(f"{CC}/{job}", method, delay, protocol, policy)


def _lqr(delay, continuous=False):
    return improvement(f"{CC}/held_out_sac", "lqr_tuned_continuous" if continuous else "lqr_tuned", delay)


def _gap(job, delay, protocol, lqr_run):
    return mean(_cc(job, delay, protocol=protocol)) - improvement(lqr_run, "lqr_tuned", delay, protocol)


def _ac(env, delay):
    """Acrobot's learners: one-step, delay-shifted (the `shifted` job), augmented 40-40 and 120-84."""
    return {"one_step": gymnax_final("Acrobot-v1", "shifted", "one_step", delay),
            "delay_shifted": gymnax_final("Acrobot-v1", "shifted", "delay_shifted", delay),
            "augmented": gymnax_final("Acrobot-v1", "delay_aware", "one_step", delay),
            "augmented_wide": gymnax_final("Acrobot-v1", "delay_aware_wide", "one_step", delay)}


def _holm_over_delays(a_of, b_of, delays, index):
    fam = [paired(a_of(d), b_of(d)) for d in delays]
    return holm(fam, index)


def _cartpole(job, method, delay):
    return gymnax_final("CartPole-v1", job, method, delay)


def _pendulum(job, delay):
    method = {"bpql": "delay_shifted"}.get(job, "one_step")
    return returns(f"pendulum_delay/Pendulum-v1/{job}", method, delay)


def _bpql_over_augmented():
    delays = (1, 2, 4, 8)
    fam = [paired(_pendulum("bpql", d), _pendulum("sac_augmented", d)) for d in delays]
    verdict = stats.holm_bonferroni([c.p_value for c in fam])
    return (fam[1].mean_difference, fam[2].mean_difference, fam[3].mean_difference,
            "significant" if all(verdict[1:]) else "not all significant")


def _b(job, delay, abstaining=False, criterion="J1"):
    return float(building(job, delay, criterion, abstaining)["mean"])


def _sample_j1_max(building_name: str, record_prefix: str) -> float:
    """The sample LQG's largest J1 at 0 ms in lqg_reference's table, over the records whose label
    starts with ``record_prefix`` ("benchmark ": the benchmark's own record files)."""
    t = table("benchmark_lqg/benchmark_lqg.csv")
    rows = t[t.controller.map(is_sample) & (t.building == building_name) & np.isclose(t.delay_s, 0.0)
             & (t.criterion == "J1") & t.record.str.startswith(record_prefix)]
    return float(rows.value.max())


def _sac_sample_harm():
    """The abstaining SAC residual at 20 ms: its acting percentage, and its largest J2 excess over the
    sample LQG on Hachinohe x0.5 (seed, excess), from the job's results.csv."""
    root = ARCHIVE / "benchmark_20story"
    rows = pd.read_csv(root / "sac_sample_residual_safe" / "results.csv")
    held = rows[(rows.protocol == "held_out") & np.isclose(rows.delay.astype(float), 0.02)]
    acting = held[(held.policy == "abstaining") & (held.metric == "acting_fraction")]
    percent = 100 * float(np.mean([sel.value.mean() for _, sel in acting.groupby("seed", sort=False)]))
    column = "benchmark Hachinohe x0.5"
    mine = held[(held.policy == "abstaining") & (held.metric == "J2") & (held.record == column)]
    ref = held[(held.method == "sample_lqg") & (held.metric == "J2") & (held.record == column)].value.iloc[0]
    worst = mine.loc[mine.value.idxmax()]
    return percent, int(worst.seed), float(worst.value - ref)


NONLINEAR = "benchmark_20story_nonlinear/building_study.csv"


def _nl(job, delay, abstaining=False, criterion="J1"):
    return float(building(job, delay, criterion, abstaining, rel=NONLINEAR)["mean"])


def _nl_harm():
    """The abstaining SAC residual on the yielding frame at 20 ms, from the job's results.csv: the
    run with the largest J2 excess over the sample LQG (seed, its acting percentage on that case,
    the case), its J2 and J1 excess there, and how many runs never correct at 20 ms."""
    rows = pd.read_csv(ARCHIVE / "benchmark_20story_nonlinear" / "sac_sample_residual_safe" / "results.csv")
    held = rows[(rows.protocol == "held_out") & np.isclose(rows.delay.astype(float), 0.02)]
    mine = held[held.policy == "abstaining"]
    ref = held[held.method == "sample_lqg"]
    excess = {}
    for k in ("J1", "J2"):
        r = ref[ref.metric == k].set_index("record").value
        m = mine[mine.metric == k]
        excess[k] = (m.value.to_numpy() - r.loc[m.record].to_numpy(), m.seed.to_numpy(), m.record.to_numpy())
    i = int(np.argmax(excess["J2"][0]))
    seed, case = int(excess["J2"][1][i]), excess["J2"][2][i]
    acting = mine[mine.metric == "acting_fraction"]
    share = float(acting[(acting.seed == seed) & (acting.record == case)].value.iloc[0]) * 100
    j1 = excess["J1"][0][(excess["J1"][1] == seed) & (excess["J1"][2] == case)][0]
    silent = sum(int(sel.value.max() == 0) for _, sel in acting.groupby("seed"))
    return seed, share, case.removeprefix("benchmark "), float(excess["J2"][0][i]), float(j1), silent


CLAIMS += [
    # ---- the delay curve (DQN)
    Claim(F, "Held out, the tuned LQR falls from {:.1f} % at 0 s to {:.1f} % at 0.1 s and to {:.1f} % from 1 s on",
          lambda: (improvement(DC_HO, "lqr_tuned", 0), improvement(DC_HO, "lqr_tuned", 0.1),
                   max(abs(improvement(DC_HO, "lqr_tuned", d)) for d in CURVE_DELAYS if d >= 1))),
    Claim(F, "The clairvoyant plan, which knows the record, still reaches {:.1f} % at 2 s held out ({:.1f} % in-sample)",
          lambda: (improvement(DC_HO, "clairvoyant", 2), improvement(DC_IS, "clairvoyant", 2, "in_sample"))),
    Claim(F, "does harm from {:g} s (one-step and filtered DQN) or {:g} s (delay-shifted and predicted-state DQN) on",
          lambda: (max(first_below_zero(_dqn_curves()[k]) for k in ("one-step DQN", "filtered DQN")),
                   min(first_below_zero(_dqn_curves()[k]) for k in ("delay-shifted n-step DQN", "predicted-state DQN")))),
    Claim(F, "Below 0.1 s none of them reaches the tuned LQR: the delay-shifted target is up to {:.1f} points below it "
             "(at {:g} s), the predicted-state learner up to {:.1f} points (at {:g} s)", _short_delay_gap),
    Claim(F, "The filtered target is the weakest learner at 0 s held out ({:.1f} %, against {:.1f} % for one-step DQN)",
          lambda: (_dqn_curves()["filtered DQN"][0.0], _dqn_curves()["one-step DQN"][0.0])),
    # ---- the safe learner
    Claim(F, "**No harm: met at every delay.** The lowest mean is {:.1f} %, and the lowest lower interval end is "
             "{:.1f} % (at {:g} s), inside the −5 % limit.",
          lambda: (lambda ivs: (min(iv[0] for iv in ivs.values()), min(iv[1] for iv in ivs.values()),
                                min(ivs, key=lambda d: ivs[d][1])))(
              {d: ci(_safe("one_step", d)) for d in CURVE_DELAYS})),
    Claim(F, "It is above the tuned LQR only at 0.05 s ({:.1f} % against {:.1f} %), and {:.1f}–{:.1f} points below it at "
             "0, 0.01, 0.02 and 0.1 s",
          lambda: (mean(_safe("one_step", 0.05)), improvement(SAFE, "lqr_tuned", 0.05),
                   min(improvement(SAFE, "lqr_tuned", d) - mean(_safe("one_step", d)) for d in (0, 0.01, 0.02, 0.1)),
                   max(improvement(SAFE, "lqr_tuned", d) - mean(_safe("one_step", d)) for d in (0, 0.01, 0.02, 0.1)))),
    Claim(F, "At 0.5 s it reaches {:.1f} % against the tuned LQR's {:.1f} %",
          lambda: (mean(_safe("one_step", 0.5)), improvement(SAFE, "lqr_tuned", 0.5))),
    Claim(F, "In-sample at 0 s (Lucerne 260) it reaches {:.1f} % [{:.1f}, {:.1f}] abstaining and {:.1f} % greedy",
          lambda: (ci(improvement("safe_learner/in_sample_0s", "one_step", 0, "in_sample", "abstaining")),
                   mean(improvement("safe_learner/in_sample_0s", "one_step", 0, "in_sample")))),
    Claim(F, "Abstaining against the same network's greedy policy is {:+.0f} to {:+.0f} points at 1–10 s "
             "(p ≤ {:.3f}; Holm over the lever's 11 delays: significant at {} delay from 1 s on)", _safe_lever_abstention),
    Claim(F, "Both abstaining, the delay-shifted target is {:+.1f} to {:+.1f} points against the one-step target at "
             "0–0.5 s (Holm over those 7 delays: significant at {}), and it does harm at {} s", _safe_lever_shift),
    # ---- the continuous curve
    Claim(F, "At 0 s held out the greedy continuous learners are above the continuous tuned LQR ({:.1f} %): "
             "residual SAC {:.1f} %, SAC {:.1f} %, predicted-state SAC {:.1f} %, TD3 {:.1f} %, predicted-state TD3 {:.1f} %. "
             "The abstaining predicted-state TD3 is below it ({:.1f} %).",
          lambda: (_lqr(0, True), *(mean(_cc(j, 0)) for j in ("held_out_sac_residual", "held_out_sac", "held_out_sac_predicted",
                                                               "held_out_td3", "held_out_td3_predicted")),
                   mean(_cc("held_out_abstaining", 0, policy="abstaining")))),
    Claim(F, "residual SAC reaches {:.1f} / {:.1f} / {:.1f} / {:.1f} / {:.1f} % at 0 / 0.01 / 0.02 / 0.05 / 0.1 s, against "
             "the 11-level tuned LQR's {:.1f} / {:.1f} / {:.1f} / {:.1f} / {:.1f} %",
          lambda: ([mean(_cc("held_out_sac_residual", d)) for d in (0, 0.01, 0.02, 0.05, 0.1)],
                   [_lqr(d) for d in (0, 0.01, 0.02, 0.05, 0.1)])),
    Claim(F, "At 0.02 s its interval, {:.1f} [{:.1f}, {:.1f}], covers the LQR's {:.1f} %; at 0.1 s it is {:.1f} [{:.1f}, {:.1f}]",
          lambda: (ci(_cc("held_out_sac_residual", 0.02)), _lqr(0.02), ci(_cc("held_out_sac_residual", 0.1)))),
    Claim(F, "Predicted-state SAC is above the 11-level tuned LQR at 0.05 s ({:.1f} % against {:.1f} %) and below it at "
             "0.1 s ({:.1f} % [{:.1f}, {:.1f}] against {:.1f} %)",
          lambda: (mean(_cc("held_out_sac_predicted", 0.05)), _lqr(0.05), ci(_cc("held_out_sac_predicted", 0.1)), _lqr(0.1))),
    Claim(F, "On the training distribution's reference draw the same runs reach {:.1f} % [{:.1f}, {:.1f}] at 0.1 s against "
             "the tuned LQR's {:.1f} %: {:+.1f} pp there, {:+.1f} pp on the held-out records.",
          lambda: (ci(_cc("held_out_sac_predicted", 0.1, protocol="training_reference")),
                   improvement(f"{CC}/lever_sac_predicted_delay_shifted", "lqr_tuned", 0.1, "training_reference"),
                   _gap("held_out_sac_predicted", 0.1, "training_reference", f"{CC}/lever_sac_predicted_delay_shifted"),
                   _gap("held_out_sac_predicted", 0.1, "held_out", f"{CC}/lever_sac_predicted_delay_shifted"))),
    Claim(F, "100 episodes instead of 30 give {:.1f} % [{:.1f}, {:.1f}]",
          lambda: ci(_cc("lever_sac_predicted_100_episodes", 0.1))),
    Claim(F, "the delay-shifted target, trained beside the one-step one, gives {:.1f} % against {:.1f} %",
          lambda: (mean(_cc("lever_sac_predicted_delay_shifted", 0.1, "delay_shifted")),
                   mean(_cc("lever_sac_predicted_delay_shifted", 0.1)))),
    Claim(F, "Plain SAC is at {:.1f} % at 0.05 s and {:.0f} % at 0.1 s, where one-step DQN is at {:.1f} %",
          lambda: (mean(_cc("held_out_sac", 0.05)), mean(_cc("held_out_sac", 0.1)), _dqn_curves()["one-step DQN"][0.1])),
    Claim(F, "its worst mean is {:.1f} [{:.1f}, {:.1f}] (at {:g} s)",
          lambda: (lambda ivs: (*ivs[min(ivs, key=lambda d: ivs[d][0])], min(ivs, key=lambda d: ivs[d][0])))(
              {d: ci(_cc("held_out_abstaining_sac_residual", d, policy="abstaining")) for d in CURVE_DELAYS})),
    Claim(F, "The abstaining predicted-state TD3 fails once, at 1 s ({:.1f} [{:.1f}, {:.1f}])",
          lambda: ci(_cc("held_out_abstaining", 1.0, policy="abstaining"))),
    Claim(F, "The continuous tuned LQR is within {:.1f} pp of the 11-level one at every delay held out",
          lambda: np.ceil(10 * max(abs(_lqr(d, True) - _lqr(d)) for d in CURVE_DELAYS)) / 10),
    Claim(F, "tuned at 5 s on Lucerne 260, it does harm on Lucerne 345 ({:.1f} %)",
          lambda: (lambda t: float(100 * (1 - t[(t.method == "lqr_tuned")].value.iloc[0] / t[t.method == "uncontrolled"].value.iloc[0])))(
              (lambda t: t[(t.metric == "peak_displacement") & np.isclose(t.delay, 5.0) & (t.record == "Landers, 6/28/1992, Lucerne, 345")])(
                  table(f"{STUDY}/results.csv")))),
    # ---- classic control
    Claim(F, "| Acrobot-v1 | 0 | {:.0f} | {:.0f} | {:.0f} | **{:.0f}** |",
          lambda: [mean(v) for v in _ac("Acrobot-v1", 0).values()]),
    Claim(F, "| Acrobot-v1 | 5 | {:.0f} | {:.0f} | {:.0f} | **{:.0f}** |",
          lambda: [mean(v) for v in _ac("Acrobot-v1", 5).values()]),
    Claim(F, "| Acrobot-v1 | 10 | {:.0f} | **{:.0f}** | {:.0f} | {:.0f} |",
          lambda: [mean(v) for v in _ac("Acrobot-v1", 10).values()]),
    Claim(F, "| Acrobot-v1 | 20 | {:.0f} | **{:.0f}** | {:.0f} | {:.0f} |",
          lambda: [mean(v) for v in _ac("Acrobot-v1", 20).values()]),
]

CLAIMS += [
    Claim(F, "| CartPole-v1 | {} | {:.0f} | {:.0f} | {:.0f} | {:.0f} | {:.0f} |",
          lambda: (0, *[classic("CartPole-v1", k, 0) for k in ("one_step", "filtered", "delay_shifted", "delay_aware", "delay_aware_wide")])),
    Claim(F, "| CartPole-v1 | {} | {:.0f} | {:.0f} | {:.0f} | {:.0f} | {:.0f} |",
          lambda: (5, *[classic("CartPole-v1", k, 5) for k in ("one_step", "filtered", "delay_shifted", "delay_aware", "delay_aware_wide")])),
    Claim(F, "| CartPole-v1 | {} | {:.0f} | {:.0f} | {:.0f} | {:.0f} | {:.0f} |",
          lambda: (10, *[classic("CartPole-v1", k, 10) for k in ("one_step", "filtered", "delay_shifted", "delay_aware", "delay_aware_wide")])),
    Claim(F, "| CartPole-v1 | {} | {:.0f} | {:.0f} | {:.0f} | {:.0f} | {:.0f} |",
          lambda: (20, *[classic("CartPole-v1", k, 20) for k in ("one_step", "filtered", "delay_shifted", "delay_aware", "delay_aware_wide")])),
    Claim(F, "the filtered target is above one-step DQN at 5, 10 and 20 steps ({}, Holm over the four delays)",
          lambda: (lambda fam: "each significant" if all(stats.holm_bonferroni([c.p_value for c in fam])[1:]) else "not all significant")(
              [paired(_cartpole("paper", "filtered", d), _cartpole("paper", "one_step", d)) for d in (0, 5, 10, 20)])),
    Claim(F, "On Acrobot the delay-shifted target is above one-step DQN from 5 steps on ({}, Holm over the four delays)",
          lambda: (lambda fam: "each significant" if all(stats.holm_bonferroni([c.p_value for c in fam])[1:]) else "not all significant")(
              [paired(_ac("Acrobot-v1", d)["delay_shifted"], _ac("Acrobot-v1", d)["one_step"]) for d in (0, 5, 10, 20)])),
    Claim(F, "against the 120-84 augmented state it is {} at 10 and 20 steps and {} at 0 and 5 (Holm over the four delays)",
          lambda: (lambda v: ("significantly better" if v[2] and v[3] else "not significantly better",
                              "no different" if not (v[0] or v[1]) else "different"))(
              stats.holm_bonferroni([paired(_ac("Acrobot-v1", d)["delay_shifted"], _ac("Acrobot-v1", d)["augmented_wide"]).p_value
                                     for d in (0, 5, 10, 20)]))),
    # ---- Pendulum
    *[Claim(F, "| {} | {:.1f} [{:.1f}, {:.1f}] | {:.1f} [{:.1f}, {:.1f}] | {:.1f} [{:.1f}, {:.1f}] |",
            (lambda d: lambda: (d, *[ci(_pendulum(j, d)) for j in ("sac", "sac_augmented", "bpql")]))(d)) for d in (0, 1, 2, 4, 8)],
    Claim(F, "BPQL is above the augmented state by {:+.1f}, {:+.1f} and {:+.0f} at 2, 4 and 8 steps ({} after Holm over the delays 1–8)",
          _bpql_over_augmented),
    # ---- the yielding 20-story frame
    *[Claim(F, "| " + label + " | {:.3f} / {:.3f} | {:.3f} / {:.3f} | {:.3f} / {:.3f} |",
            (lambda job, ab: lambda: [_nl(job, d, ab, k) for d in (0, 0.01, 0.02) for k in ("J1", "J2")])(job, ab))
      for label, job, ab in (("the benchmark's sample LQG", "sample_lqg", False), ("TD3", "td3", False),
                             ("SAC correcting the sample LQG (10 % reach)", "sac_sample_residual_safe", False),
                             ("the same, abstaining to the sample LQG", "sac_sample_residual_safe", True))],
    Claim(F, "TD3 also makes more connections yield than the uncontrolled frame (J9 {:.3f} at 0 ms)",
          lambda: (_nl("td3", 0.0, criterion="J9"),)),
    Claim(F, "One run (seed {}) corrects at {:.2f} % of the steps of {}, and there its J2 is above the sample "
             "LQG's by {:.3f} (J1 by {:.4f}).", lambda: _nl_harm()[:5]),
    Claim(F, "The other {} runs never correct at 20 ms.",
          lambda: ({4: "four", 3: "three", 2: "two", 1: "one", 0: "zero"}[_nl_harm()[5]],)),
    Claim(F, "Its J1 is {:.3f} at\n  0 ms, against {:.3f} on the linear preset, and its J9 (plastic connections) {:.3f}.",
          lambda: (_nl("sample_lqg", 0.0), _b("sample_lqg", 0.0), _nl("sample_lqg", 0.0, criterion="J9"))),
    Claim(R, "at 20 ms one run's rare corrections put its J2 {:.3f} above it", lambda: (_nl_harm()[3],)),
    # ---- the 20-story building
    *[Claim(F, "| " + label + " | {:.3f} | {:.3f} | {:.3f} | {:.3f} |",
            (lambda job, ab: lambda: [_b(job, d, ab) for d in (0, 0.01, 0.02, 0.05)])(job, ab))
      for label, job, ab in (("the benchmark's sample LQG", "sample_lqg", False),
                             ("the project's LQG (sensors)", "lqg", False), ("TD3", "td3", False),
                             ("TD3 correcting the sample LQG", "td3_sample_residual", False),
                             ("abstaining TD3", "td3_abstaining", True),
                             ("SAC correcting the sample LQG (10 % reach)", "sac_sample_residual_safe", False),
                             ("the same, abstaining to the sample LQG", "sac_sample_residual_safe", True))],
    Claim(F, "The abstaining SAC residual corrects at {:.1f} % of the steps, and on Hachinohe x0.5 (seed {}) its "
             "J2 is above the sample LQG's by {:.3f}", _sac_sample_harm),
    Claim(F, "J1 {:.3f} against {:.3f} and J2 {:.3f}\n  against {:.3f} at 0 ms",
          lambda: (_b("lqg", 0.0), _b("sample_lqg", 0.0), _b("lqg", 0.0, criterion="J2"),
                   _b("sample_lqg", 0.0, criterion="J2"))),
    Claim(F, "The sample LQG scores J1 {:.3f} (max over the ten cases) on the benchmark's own model `red_mod.mat`",
          lambda: (_sample_j1_max("red_mod.mat", ""),)),
    Claim(F, "and {:.3f} on the preset (designed on its first 10\n  modes)",
          lambda: (_sample_j1_max("ohtori_20story", "benchmark "),)),
    Claim(F, "the hindsight LQR reaches J1 {:.3f} (max over records at 0 ms), and its J2 reaches {:.2f}",
          lambda: (lqg_table(is_hindsight, "ohtori_20story", 0.0, "J1").max(),
                   lqg_table(is_hindsight, "ohtori_20story", 0.0, "J2").max())),
]


# --------------------------------------------------------------------------
# completeness: every result-like number in the scanned sections is a checked claim or allowed
# --------------------------------------------------------------------------

# (doc, first line of the scanned part or None for the whole file, the line that ends it or None)
SCANNED = [
    (F, None, None),
    (R, "## What the results say", "## More"),
]

# Contexts whose numbers are settings, constants, delays or definitions, not results.
ALLOWED: dict[str, list[str]] = {
    F: [
        "100 (1 − controlled / uncontrolled)", "95 % bootstrap interval", "smallest possible p is 0.0625",
        "the smallest p is 0.002", "no paired test there can\nreach p < 0.05", "0.005 per N", "(5 % or 30 %)",
        "T = 0.1 s, ζ = 0.994", "at 0, 0.01, 0.02, 0.05, 0.1,\n0.2, 0.5, 1, 2, 5 and 10 s", "past about half a second",
        "inside the −5 % limit", "[−10, 10] kN", "more runs at 0.05 and 0.1 s", "(its step is 0.05 s)", "(10 % reach)",
        "with a 10 % reach", "env.correction_scale=0.1 'env.reward_weights=[1.0,0.0]'", "never above\n  1.0",
        "El Centro ×1", "delays 0, 5 and 10 s", "−1 until the goal",
    ],
    R: ["0.1 s of delay", "5 steps of delay", "at 0 and 5 steps", "at 10\n  and 20", "at 600 N", "at 0 ms"],
}

_NUMBER = re.compile(r"(?<![\w.])[−+-]?\d+(?:\.\d+)?(?:\s?(?:%|pp))?")
_RESULT_LIKE = re.compile(r"^[−+]|\.\d|%|pp$")


def _scanned_text(doc: str, start: str | None, end: str | None) -> str:
    text = _read(doc)
    if start is not None:
        text = text[text.index(start):]
    if end is not None:
        text = text[:text.index(end)]
    return text


def _masked(text: str) -> str:
    """Code spans, code blocks, link targets and image paths blanked out (same length)."""
    blank = lambda m: " " * len(m.group(0))  # noqa: E731
    text = re.sub(r"```.*?```", blank, text, flags=re.S)
    text = re.sub(r"`[^`]*`", blank, text)
    text = re.sub(r"\]\([^)]*\)", blank, text)
    return text


def _covered(text: str, contexts: list[str]) -> np.ndarray:
    mask = np.zeros(len(text), dtype=bool)
    for c in contexts:
        start = text.find(c)
        while start >= 0:
            mask[start:start + len(c)] = True
            start = text.find(c, start + 1)
    return mask


def uncovered_numbers(doc: str, start: str | None, end: str | None, rendered: list[str]) -> list[str]:
    text = _scanned_text(doc, start, end)
    masked = _masked(text)
    mask = _covered(text, rendered + ALLOWED.get(doc, []))
    out = []
    for m in _NUMBER.finditer(masked):
        token = m.group(0)
        if _RESULT_LIKE.search(token) and not mask[m.start():m.end()].all():
            line = text.count("\n", 0, m.start()) + 1
            out.append(f"{doc}:{line}: {token!r} in {text[max(0, m.start() - 40):m.end() + 20]!r}")
    return out


# --------------------------------------------------------------------------
# tests
# --------------------------------------------------------------------------


@pytest.mark.parametrize("claim", CLAIMS, ids=lambda c: f"{c.doc}:{c.template[:50]}")
def test_claim_matches_archive(claim: Claim):
    rendered = claim.render()
    assert rendered in _read(claim.doc), (
        f"{claim.doc} does not say what the archive gives; the archive's text is:\n{rendered}")


def test_every_result_number_is_checked():
    rendered: dict[str, list[str]] = {}
    for c in CLAIMS:
        try:
            rendered.setdefault(c.doc, []).append(c.render())
        except Exception:  # noqa: BLE001 -- a claim that cannot be computed fails in test_claim_matches_archive
            pass
    missing = [n for doc, start, end in SCANNED for n in uncovered_numbers(doc, start, end, rendered.get(doc, []))]
    assert not missing, "numbers in the results sections with no claim in CLAIMS and no ALLOWED context:\n" + "\n".join(missing)


def test_completeness_check_finds_an_unchecked_number():
    """The scan flags a result-like number outside every claim, and passes code and claimed numbers."""
    text = "The learner reaches 42.0 % here, and `x=0.5` is code.\nChecked: 91.7 % [90.0, 93.5].\n"
    mask = _covered(text, ["Checked: 91.7 % [90.0, 93.5]"])
    flagged = [m.group(0) for m in _NUMBER.finditer(_masked(text))
               if _RESULT_LIKE.search(m.group(0)) and not mask[m.start():m.end()].all()]
    assert flagged == ["42.0 %"]


def test_a_changed_number_fails():
    """A claim whose archived value differs from the doc's text does not render to it."""
    claim = next(c for c in CLAIMS if c.template.startswith("one-step DQN reaches"))
    shifted = Claim(claim.doc, claim.template, lambda: [v + 0.1 for v in _flat(claim.values())])
    assert shifted.render() != claim.render()
    assert shifted.render() not in _read(claim.doc)


def _readme(template_in_findings: str) -> Claim:
    """The README quotes a findings claim word for word."""
    claim = next(c for c in CLAIMS if c.doc == F and c.template.startswith(template_in_findings))
    return Claim(R, claim.template, claim.values)


CLAIMS += [
    Claim(R, "filtered minus one-step is {:+.1f} pp [{:.1f}, {:.1f}] at 5 s and {:+.1f} pp [{:.1f}, {:.1f}] at 10 s "
             "(p = {:.4f} and {:.4f}),\n  significant after Holm only within the three best-of tests",
          lambda: _best_of_claims()[:8]),
    Claim(R, "does harm from {:g} s (one-step and filtered DQN) or {:g} s (delay-shifted and predicted-state DQN) on",
          next(c for c in CLAIMS if c.template.startswith("does harm from")).values),
    Claim(R, "falls from {:.1f} % at 0 s to {:.1f} % at 0.1 s and to {:.1f} % from 1 s on",
          next(c for c in CLAIMS if c.template.startswith("Held out, the tuned LQR falls")).values),
    _readme("BPQL is above the augmented state"),
    Claim(R, "residual SAC reaches {:.1f} / {:.1f} / {:.1f} / {:.1f} / {:.1f} % at 0 / 0.01 / 0.02 / 0.05 / 0.1 s, against "
             "the 11-level tuned LQR's {:.1f} / {:.1f} / {:.1f} / {:.1f} / {:.1f} %",
          next(c for c in CLAIMS if c.template.startswith("residual SAC reaches")).values),
    Claim(R, "at 0.02 s its interval, {:.1f} [{:.1f}, {:.1f}], covers the LQR's {:.1f} %",
          lambda: (ci(_cc("held_out_sac_residual", 0.02)), _lqr(0.02))),
]
