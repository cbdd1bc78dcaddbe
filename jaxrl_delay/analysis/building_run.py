"""A benchmark building's ``results.md``: the J criteria of its held-out records, rendered from its
``results.csv``."""

from __future__ import annotations

import math
from pathlib import Path

from ..files import write_text_atomic
from ..run.results_table import RESULTS_CSV, read
from .labels import REFERENCES


BASELINES = ("sample_lqg", "lqg", "lqr_full_state", "lqr_hindsight")  # the model-based rows
COUNT_CRITERIA = ("J15", "J16")


def criteria_lines(cells: dict, labels: list[str], names: list[str]) -> list[str]:
    """A J table laid out as the benchmark's: criteria as rows, one column per record x intensity
    (``cells[label][criterion]``) and the maximum over them (over the defined ones: J8 and J9 are
    nan where the uncontrolled frame stays elastic, shown as –)."""
    def cell(name, value):
        if value != value:  # nan: J8, J9 where the uncontrolled frame stays elastic
            return "–"
        return f"{int(round(value))}" if name in COUNT_CRITERIA else f"{value:#.3g}"

    def largest(values):
        finite = [v for v in values if v == v]
        return max(finite) if finite else float("nan")

    lines = ["| criterion | " + " | ".join(labels) + " | max over records |", "|---|" + "---:|" * (len(labels) + 1)]
    for name in names:
        values = [cells[label][name] for label in labels]
        lines.append(f"| {name} | " + " | ".join(cell(name, v) for v in values) + f" | {cell(name, largest(values))} |")
    return lines + [""]


def building_tables(frame, labels: list[str]) -> tuple[list[tuple[str, dict]], list[str]]:
    """``([(title, {label: {criterion: value}})], criteria names)`` from a building's held-out rows of results.csv: each
    learner's (method, delay) as its mean over seeds (its final policies, then, with abstention, the same
    abstaining with their validated margins, with their acting fraction), then each model-based row per delay."""
    held = frame[frame["protocol"] == "held_out"]
    names = list(dict.fromkeys(held.loc[held["policy"] == "final", "metric"]))
    tables = []

    def cells(rows, metrics=names):
        means = rows.groupby(["record", "metric"])["value"].mean()
        return {label: {name: float(means[(label, name)]) for name in metrics} for label in labels}

    learned = held[held["learner"] != ""]
    margins = frame[(frame["policy"] == "abstaining") & (frame["metric"] == "margin")]
    for (method, delay), rows in learned.groupby(["method", "delay"], sort=False):
        seeds = rows["seed"].nunique()
        title = f"{method}, delay {float(delay) * 1000:g} ms"
        tables.append((f"{title} (final policy, mean over {seeds} seeds)", cells(rows[rows["policy"] == "final"])))
        abstaining = rows[rows["policy"] == "abstaining"]
        if len(abstaining):
            chosen = margins[(margins["method"] == method) & (margins["delay"] == delay)]["value"]
            tables.append((f"{title} (abstaining with its validated margin, mean over {seeds} seeds; margins chosen: "
                           f"{', '.join(_margin_label(m) for m in chosen)})",
                           cells(abstaining, names + [m for m in ABSTAINING_ROWS if m in set(abstaining["metric"])])))
    for method in BASELINES:
        title = REFERENCES[method]
        for delay, rows in held[held["method"] == method].groupby("delay", sort=False):
            tables.append((f"{title}, delay {float(delay) * 1000:g} ms", cells(rows)))
    return tables, names


ABSTAINING_ROWS = ("acting_fraction",)  # below an abstaining policy's J rows


def _margin_label(margin: float) -> str:
    return "never act" if math.isinf(margin) else f"{margin:g}"


def _baselines_text(building: dict, baselines: dict) -> str:
    """What the report says of the plant and of its model-based rows."""
    if "plant" in building:  # the yielding frame: the sample controller is its only reference row
        return (f"Plant: the {building['plant']}; the uncontrolled frame and the sample LQG are simulated in "
                "float64 on the same frame (`jaxrl_delay.baselines.nonlinear_sample`: designed on the linear "
                "preset, with the benchmark's sensor noise and 16-bit converters, its commands delayed by the run's "
                "delay); J7-J10 are the frame's ductility, energy and plastic-connection criteria.")
    return ("LQG and full-state LQR: `jaxrl_delay.baselines.lqg`, designed for each delay, noise-free; force "
            f"price r = {baselines['lqg_r_weight']:.4g}.")


def write_building_report(out_dir: Path, results: dict) -> dict:
    """A building's ``results.md``: the J criteria of the final policies (mean over seeds; with
    abstention, also of the abstaining ones) and of the LQG and full-state LQR baselines, per delay,
    rendered from its ``results.csv``."""
    out_dir = Path(out_dir)
    frame = read(out_dir / RESULTS_CSV)
    b, crit = results["building"], results["criteria"]
    labels = [c["label"] for c in crit["columns"]]
    tables, _ = building_tables(frame, labels)
    sensors = (f"accelerometers at floors {', '.join(map(str, b['accelerometer_floors']))}"
               if b["accelerometer_floors"] else "the full state")
    if b["drift_stories"]:
        sensors += f", drift sensors in stories {', '.join(map(str, b['drift_stories']))}"
    if b["observe_ground"]:
        sensors += ", the ground acceleration"
    beyond = {"pending": ", plus the commands in flight",
              "predicted": ", plus the state predicted through the delay from the LQG's Kalman estimate"}
    sensors += beyond.get(results["observe"], "")
    lines = [f"# Results: {results['name']}", "",
             f"Building `{b['name']}` ({b['n_floors']} floors, {b['n_devices']} devices, caps "
             f"{sorted(set(b['force_caps']))} N, weight {b['weight']:.4g} N); the learner ({results['learner']}, "
             f"agent `{results['agent']}`, observing `{results['observe']}`) sees {sensors} "
             f"(J16 = {b['n_sensors']}). Trained for {results['episodes']} episodes of {results['slot_steps']} "
             f"control steps of {results['control_dt']:g} s, each on a fresh synthetic motion; the benchmark "
             "records below are held out (never trained or selected on). Criteria of Ohtori et al. (2004) "
             "(`jaxrl_delay.physics.criteria`), each structural criterion normalised by this project's "
             "uncontrolled simulation of the same record and intensity (so the uncontrolled J1-J6 are 1). "
             + _baselines_text(b, crit["baselines"]), ""]
    calibration = next(iter(results["evaluations"].values()), {}).get("calibration")
    if calibration:
        times = calibration.get("validation_intensities", [1.0])
        draws = f"{calibration['validation_motions']} synthetic validation motions" + (
            "" if times == [1.0] else f" (each at {', '.join(f'{i:g}' for i in times)} times its intensity)")
    if calibration and results.get("residual_base"):
        base = str(results["residual_base"]).upper()
        lines += [f"Abstaining: each run's final policy corrects the {base} only where its critic's advantage over "
                  f"the zero correction is above margin x |Q(zero correction)|, elsewhere the {base} acts alone; the "
                  f"margin (or never correct) chosen per run on {draws} from the training distribution "
                  "(never a record below) by the mean of "
                  f"100 (1 - max(J1, J2)); never correcting is the {base} row. `acting_fraction`: the fraction of "
                  f"the record's control steps that correct the {base}.", ""]
    elif calibration:
        lines += ["Abstaining: each run's final policy commands zero force wherever its critic's advantage over "
                  "zero force is at most margin x |Q(zero force)|, the margin (or never act) chosen per run on "
                  f"{draws} from the training distribution "
                  "(never a record below) by the mean of 100 (1 - max(J1, J2)); never acting is the uncontrolled "
                  "building (J1-J6 = 1). `acting_fraction`: the fraction of the record's control steps that command "
                  "a force.", ""]
    for title, cells in tables:
        lines += [f"## {title}", "", *criteria_lines(cells, labels, list(next(iter(cells.values()))))]
    timings = results["timings"]
    lines.append(f"Wall time {timings['total_s']:.0f} s (training {timings['train_s']:.0f} s at "
                 f"{timings['env_steps_per_s']:.0f} env-steps/s).")
    write_text_atomic(out_dir / "results.md", "\n".join(lines) + "\n")
    return {"tables": tables}
