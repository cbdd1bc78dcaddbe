"""The LQG sample controller's evaluation criteria on the benchmark buildings.

    python -m jaxrl_delay.run.benchmark_lqg OUT_DIR [--records DIR]

For each building of :func:`benchmark_cases` and each record and intensity of :data:`RECORDS`
(read from ``--records``, default :func:`jaxrl_delay.run.config.records_dir`), simulates the
uncontrolled building, the LQG controller on the case's sensors and the full-state LQR (both
:mod:`jaxrl_delay.baselines.lqg`, delay 0), and scores them with
:func:`jaxrl_delay.physics.criteria.criteria` against the uncontrolled run. On
:data:`DELAY_RECORD` it also runs LQG at the delays :data:`DELAYS_S`, both designed for the
delay (the commands in flight in the model) and the delay-free design left as it is.

Writes ``OUT_DIR/benchmark_lqg.md`` (per building the J tables of
:func:`~jaxrl_delay.physics.criteria.criteria_table` and one line of J1/J2 per delay series) and
``OUT_DIR/benchmark_lqg.csv`` (long form: building, controller, delay_s, record, intensity,
criterion, value), both atomically. Deterministic: no noise, the design rule needs no record.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import sys
from pathlib import Path
from typing import Callable

import numpy as np

from ..baselines.lqg import LQGDesign, choose_r_weight, make_lqg, make_lqr
from ..files import write_text_atomic
from ..physics.building_response import Sensors, n_sensors, simulate_building
from ..physics.buildings import Building, benchmark_building
from ..physics.criteria import CRITERIA, criteria, criteria_table
from ..physics.ground_motion import GroundMotion, read_at2, read_text, scale
from .config import records_dir

CONTROL_DT = 0.01  # s
DELAYS_S = (0.01, 0.02, 0.05)
MARKDOWN = "benchmark_lqg.md"
CSV = "benchmark_lqg.csv"
CSV_COLUMNS = ("building", "controller", "delay_s", "record", "intensity", "criterion", "value")

LQG = "LQG"
LQR = "LQR (full state)"
LQG_DELAY_FREE = "LQG (delay-free design)"


@dataclasses.dataclass(frozen=True)
class BuildingCase:
    """A building, the LQG's sensors, the design rule's settings, and why those sensors."""

    name: str
    building: Building
    sensors: Sensors
    sensors_note: str
    design: LQGDesign = LQGDesign()


def benchmark_cases() -> list[BuildingCase]:
    """The Ohtori 3-, 9- and 20-story buildings and the 8-story, each with accelerometers at a few
    floors and the ground acceleration measured (counted in J16)."""

    def case(name, floors, note):
        sensors = Sensors(acceleration_floors=tuple(f - 1 for f in floors), ground=True)
        return BuildingCase(name, benchmark_building(name), sensors, note)

    return [
        case("ohtori_3story", (1, 2, 3), "accelerometers at floors 1, 2, 3 (every floor) and the ground: "
             "this project's choice, in the spirit of the 20-story sample controller"),
        case("ohtori_9story", (3, 5, 7, 9), "accelerometers at floors 3, 5, 7, 9 and the ground: this project's "
             "choice, in the spirit of the 20-story sample controller"),
        case("ohtori_20story", (4, 8, 12, 16, 20), "accelerometers at floors 4, 8, 12, 16, 20 (the benchmark sample "
             "controller's) and the ground"),
        case("eight_story", (2, 4, 6, 8), "accelerometers at floors 2, 4, 6, 8 and the ground: this project's choice"),
    ]


@dataclasses.dataclass(frozen=True)
class RecordSpec:
    """A record: its label, file name in the records folder, reader and intensities."""

    label: str
    filename: str
    read: Callable[[Path], GroundMotion]
    intensities: tuple[float, ...]
    note: str


RECORDS: tuple[RecordSpec, ...] = (
    RecordSpec("El Centro", "RSN6_IMPVALL.I_I-ELC180.AT2", read_at2, (0.5, 1.0, 1.5),
               "El Centro 1940 N-S (Imperial Valley, array #9, 180 deg), PEER NGA-West2 AT2"),
    RecordSpec("Kobe", "FDZ_kobe_JMA_FN_FP.txt",
               lambda path: read_text(path, dt=0.005, units="cm/s2", column=0, name="Kobe 1995 JMA FN"),
               (0.5, 1.0), "Kobe 1995, JMA station, column 0 (fault-normal), cm/s^2 at 0.005 s"),
    RecordSpec("Northridge", "FDZ_northridge_sylmar_FN_FP.txt",
               lambda path: read_text(path, dt=0.005, units="cm/s2", column=0, name="Northridge 1994 Sylmar FN"),
               (0.5, 1.0), "Northridge 1994, Sylmar station, column 0 (fault-normal), cm/s^2 at 0.005 s"),
)
DELAY_RECORD = ("El Centro", 1.0)

# Records a building run may also be scored on (env.records), outside the benchmark's set: the other
# components in the same files and the paper's Landers station, e.g. to confirm on records that no
# choice of configuration was made on.
OTHER_RECORDS: tuple[RecordSpec, ...] = (
    RecordSpec("Kobe FP", "FDZ_kobe_JMA_FN_FP.txt",
               lambda path: read_text(path, dt=0.005, units="cm/s2", column=1, name="Kobe 1995 JMA FP"),
               (0.5, 1.0), "Kobe 1995, JMA station, column 1 (fault-parallel), cm/s^2 at 0.005 s"),
    RecordSpec("Northridge FP", "FDZ_northridge_sylmar_FN_FP.txt",
               lambda path: read_text(path, dt=0.005, units="cm/s2", column=1, name="Northridge 1994 Sylmar FP"),
               (0.5, 1.0), "Northridge 1994, Sylmar station, column 1 (fault-parallel), cm/s^2 at 0.005 s"),
    RecordSpec("Landers LCN260", "RSN879_LANDERS_LCN260.AT2", read_at2, (0.5, 1.0),
               "Landers 1992, Lucerne station, 260 deg (the paper's record), PEER NGA-West2 AT2"),
    RecordSpec("Landers LCN345", "RSN879_LANDERS_LCN345.AT2", read_at2, (0.5, 1.0),
               "Landers 1992, Lucerne station, 345 deg, PEER NGA-West2 AT2"),
)

RECORD_NOTES = (
    "Hachinohe 1968, the benchmark's fourth record, has no openly licensed file here and is left out.",
    "The Kobe and Northridge files are the fault-normal rotations (their headers relate the first column to "
    "the JMA N-S and Sylmar 360 deg components); the benchmark used the unrotated N-S / 360 components, so "
    "these numbers are comparable in kind but are not the benchmark's own.",
)


def load_records(folder: Path) -> dict[str, GroundMotion]:
    """``{label: motion}`` for :data:`RECORDS` from ``folder``; errors name the missing path."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(
            f"benchmark_lqg: the records folder {folder} is absent (set JAXRL_DELAY_RECORDS or pass --records)"
        )
    motions = {}
    for spec in RECORDS:
        path = folder / spec.filename
        if not path.is_file():
            raise FileNotFoundError(f"benchmark_lqg: record {spec.label!r} not found at {path}")
        motions[spec.label] = spec.read(path)
    return motions


# --------------------------------------------------------------------------------------
# Running the cases
# --------------------------------------------------------------------------------------


@dataclasses.dataclass
class CaseResult:
    """One building's results: ``scores[(controller, delay_s)][(record, intensity)] = criteria``."""

    case: BuildingCase
    design: LQGDesign
    scores: dict
    uncontrolled_peaks: dict


def _score(case: BuildingCase, controlled, uncontrolled, sensors: Sensors) -> dict:
    b = case.building
    return criteria(controlled, uncontrolled, np.diag(b.mass), b.story_heights, n_sensors(b, sensors))


def evaluate_case(case: BuildingCase, motions: dict[str, GroundMotion]) -> CaseResult:
    building = case.building
    design = case.design
    if design.r_weight is None:
        design = dataclasses.replace(design, r_weight=choose_r_weight(building, CONTROL_DT, design))
    lqg = make_lqg(building, case.sensors, CONTROL_DT, 0, design)
    lqr = make_lqr(building, CONTROL_DT, 0, design)
    full_state = Sensors.full_state()
    scores: dict = {(LQG, 0.0): {}, (LQR, 0.0): {}}
    uncontrolled_runs, peaks = {}, {}
    for spec in RECORDS:
        for intensity in spec.intensities:
            key = (spec.label, intensity)
            motion = scale(motions[spec.label], intensity)
            uncontrolled = simulate_building(building, motion, None, CONTROL_DT)
            uncontrolled_runs[key] = (motion, uncontrolled)
            drift_ratio = np.diff(uncontrolled.displacement, axis=1, prepend=0.0) / building.story_heights
            peaks[key] = (float(np.abs(drift_ratio).max()), float(np.abs(uncontrolled.absolute_acceleration).max()))
            with_lqg = simulate_building(building, motion, lqg, CONTROL_DT, sensors=case.sensors)
            scores[(LQG, 0.0)][key] = _score(case, with_lqg, uncontrolled, case.sensors)
            with_lqr = simulate_building(building, motion, lqr, CONTROL_DT, sensors=full_state)
            scores[(LQR, 0.0)][key] = _score(case, with_lqr, uncontrolled, full_state)
    motion, uncontrolled = uncontrolled_runs[DELAY_RECORD]
    for delay_s in DELAYS_S:
        steps = int(round(delay_s / CONTROL_DT))
        for label, design_delay in ((LQG, steps), (LQG_DELAY_FREE, 0)):
            controller = make_lqg(building, case.sensors, CONTROL_DT, design_delay, design)
            run = simulate_building(building, motion, controller, CONTROL_DT, steps, sensors=case.sensors)
            scores.setdefault((label, delay_s), {})[DELAY_RECORD] = _score(case, run, uncontrolled, case.sensors)
    return CaseResult(case, design, scores, peaks)


# --------------------------------------------------------------------------------------
# Output
# --------------------------------------------------------------------------------------


def _delay_line(result: CaseResult, label: str) -> str:
    record, intensity = DELAY_RECORD
    cells = []
    for delay_s in DELAYS_S:
        j = result.scores[(label, delay_s)][DELAY_RECORD]
        cells.append(f"{delay_s * 1000:g} ms: J1 {j['J1']:#.3g}, J2 {j['J2']:#.3g}")
    return f"- {label}, {record} x{intensity:g}: " + "; ".join(cells)


def render_markdown(results: list[CaseResult], motions: dict[str, GroundMotion]) -> str:
    lines = [
        "# The LQG sample controller on the benchmark buildings",
        "",
        "Written by `python -m jaxrl_delay.run.benchmark_lqg`. Criteria of Ohtori et al. (2004) "
        "(`jaxrl_delay.physics.criteria`), each structural criterion normalised by this project's own "
        "uncontrolled simulation of the same record and intensity; J7-J10 (plastic hinges) do not apply "
        "to the linear models. The buildings are the lumped linear shear models of "
        "`jaxrl_delay.physics.buildings`, not the benchmark's own finite-element models.",
        "",
        f"- Control step {CONTROL_DT:g} s; the device forces are held over each step and clipped to each "
        "device's cap; no actuator dynamics, no measurement noise in the simulation.",
        "- Controllers (`jaxrl_delay.baselines.lqg`): **LQG**, a discrete LQR on a steady-state Kalman "
        "filter of the sensors below; **LQR (full state)**, the same gain on the exact state (J16 counts "
        "the 2n states). The weights: story drift ratios and absolute floor accelerations, each kind "
        "normalised by its uncontrolled white-noise mean square, then weighted (values per building); "
        "force price r chosen so that the delay-free unclipped LQR just reaches the caps on the "
        "project's default synthetic motion (Clough-Penzien, PGA 0.725 g), never on a scored record. "
        "Filter: white ground acceleration, a sensor-noise regulariser on the noise-free sensors.",
        f"- Delays ({', '.join(f'{d * 1000:g} ms' for d in DELAYS_S)}): **LQG** is designed for the "
        "delay (the commands in flight in its model, an exact predictor); **LQG (delay-free design)** is "
        "the delay-0 controller run under the delay.",
        "",
        "Records (from the shared records folder):",
        "",
    ]
    for spec in RECORDS:
        motion = motions[spec.label]
        lines.append(f"- {spec.label}: {spec.note}; `{spec.filename}`; PGA {motion.pga:.3g} m/s^2 as read, "
                     f"{motion.duration:.1f} s; intensities {', '.join(f'x{i:g}' for i in spec.intensities)}.")
    lines += ["", *[f"- {note}" for note in RECORD_NOTES], ""]
    for result in results:
        case, b, d = result.case, result.case.building, result.design
        freqs = ", ".join(f"{f:.3g}" for f in b.natural_frequencies_hz[:3])
        counts = np.count_nonzero(b.devices > 0, axis=1) if b.devices.size else []
        record, intensity = DELAY_RECORD
        drift, acc = result.uncontrolled_peaks[DELAY_RECORD]
        lines += [
            f"## {case.name}",
            "",
            f"- {b.n_floors} floors, first frequencies {freqs} Hz, weight {b.weight:.4g} N; {b.n_devices} devices "
            f"(per story: {', '.join(str(int(c)) for c in counts)}), caps {np.unique(b.force_caps).tolist()} N "
            f"(J11 at the cap: {b.force_caps.max() / b.weight:.3g}).",
            f"- LQG sensors: {case.sensors_note}; J16 = {n_sensors(b, case.sensors)}.",
            f"- Design: force price r = {d.r_weight:.4g}, drift weight {d.drift_weight:g}, acceleration weight "
            f"{d.acceleration_weight:g}; filter ground RMS {d.ground_rms:g} m/s^2, sensor-noise regulariser "
            f"{d.sensor_noise_fraction:g} of each sensor's uncontrolled RMS.",
            f"- Uncontrolled, {record} x{intensity:g}: peak drift ratio {drift:.3g}, peak absolute "
            f"acceleration {acc:.3g} m/s^2.",
            "",
            f"### {LQG}, delay 0",
            "",
            *criteria_table(result.scores[(LQG, 0.0)]),
            "",
            f"### {LQR}, delay 0",
            "",
            *criteria_table(result.scores[(LQR, 0.0)]),
            "",
            "### Under a delay",
            "",
            _delay_line(result, LQG),
            _delay_line(result, LQG_DELAY_FREE),
            "",
        ]
    return "\n".join(lines)


def _csv_value(name: str, value) -> str:
    return str(int(value)) if name in ("J15", "J16") else repr(float(value))


def render_csv(results: list[CaseResult]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for result in results:
        for (controller, delay_s), columns in result.scores.items():
            for (record, intensity), values in columns.items():
                for name in (c.name for c in CRITERIA):
                    writer.writerow([result.case.name, controller, repr(float(delay_s)), record,
                                     repr(float(intensity)), name, _csv_value(name, values[name])])
    return buffer.getvalue()


def run(out_dir: Path, records_folder: Path | None = None) -> tuple[Path, Path]:
    """Evaluate every case and write the markdown and CSV files; returns their paths."""
    motions = load_records(Path(records_dir() if records_folder is None else records_folder))
    results = [evaluate_case(case, motions) for case in benchmark_cases()]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    markdown, table = out_dir / MARKDOWN, out_dir / CSV
    write_text_atomic(markdown, render_markdown(results, motions) + "\n")
    write_text_atomic(table, render_csv(results))
    return markdown, table


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir", type=Path, help="folder for benchmark_lqg.md and benchmark_lqg.csv")
    parser.add_argument("--records", type=Path, default=None, help="records folder (default: records_dir())")
    args = parser.parse_args(argv)
    try:
        paths = run(args.out_dir, args.records)
    except FileNotFoundError as err:
        sys.exit(str(err))
    for path in paths:
        print(path)


if __name__ == "__main__":
    main()
