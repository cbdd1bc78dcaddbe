"""The peak drift profile of a building run: the per-story peak drift ratio against a hand
computation and against J1, and its figure drawn from a results dict alone (older folders
without profiles skipped)."""

import copy

import numpy as np
import pytest

from jaxrl_delay.analysis import report
from jaxrl_delay.physics.criteria import Response, criteria, story_drift_ratio_peaks


def _response(displacement, velocity=None, acceleration=None, dt=0.01) -> Response:
    displacement = np.asarray(displacement, np.float64)
    zeros = np.zeros_like(displacement)
    no_devices = np.zeros((displacement.shape[0], 0))
    return Response(displacement=displacement, velocity=zeros if velocity is None else velocity,
                            absolute_acceleration=zeros if acceleration is None else acceleration,
                            device_force=no_devices, device_stroke=no_devices, device_velocity=no_devices, dt=dt)


def test_the_profile_of_a_two_story_response_by_hand():
    # Story heights 3 m and 4 m; floor displacements [m] at four samples.
    response = _response([[0.0, 0.0],
                          [0.03, 0.07],     # drifts 0.03, 0.04 -> ratios 0.01, 0.01
                          [-0.06, -0.02],   # drifts -0.06, 0.04 -> ratios 0.02, 0.01
                          [0.015, -0.105]])  # drifts 0.015, -0.12 -> ratios 0.005, 0.03
    # Story 1's peak is a negative drift against the ground; story 2's is its drift relative to
    # floor 1 (-0.12 m), not floor 2's own displacement (0.105 m / 4 m = 0.02625).
    peaks = story_drift_ratio_peaks(response, [3.0, 4.0])
    assert peaks.shape == (2,)
    np.testing.assert_allclose(peaks, [0.02, 0.03], rtol=1e-12)


def test_the_heights_must_be_one_positive_value_per_story():
    response = _response(np.ones((3, 2)))
    for heights in ([3.0], [3.0, 0.0], [3.0, np.nan]):
        with pytest.raises(ValueError, match="story_heights"):
            story_drift_ratio_peaks(response, heights)
    with pytest.raises(TypeError, match="must be a Response"):
        story_drift_ratio_peaks(np.ones((3, 2)), [3.0, 4.0])


def test_the_profile_maximum_is_j1s_numerator():
    rng = np.random.default_rng(7)
    heights = np.array([5.49, 3.96, 3.96])

    def random_response():
        return _response(*(rng.normal(scale=s, size=(50, 3)) for s in (0.02, 0.2, 3.0)))

    controlled, uncontrolled = random_response(), random_response()
    j1 = criteria(controlled, uncontrolled, np.full(3, 9.6e5), heights, n_sensors=3)["J1"]
    peak_controlled = story_drift_ratio_peaks(controlled, heights).max()
    peak_uncontrolled = story_drift_ratio_peaks(uncontrolled, heights).max()
    assert j1 == peak_controlled / peak_uncontrolled  # the same numbers, not merely close
    # ... and the uncontrolled peak is J1's denominator: the uncontrolled J1 against itself is 1.
    assert criteria(uncontrolled, uncontrolled, np.full(3, 9.6e5), heights, n_sensors=0)["J1"] == 1.0


def minimal_building_results() -> dict:
    """What figure_drift_profile reads of a building's results.json: 2 stories, 2 columns, one method
    at 2 delays x 2 seeds, the LQG and full-state LQR per delay."""
    runs = [{"index": i, "method": "one_step", "delay": d, "delay_s": d, "seed": s, "delay_unit": "s"}
            for i, (d, s) in enumerate([(0.0, 0), (0.0, 1), (0.02, 0), (0.02, 1)])]
    column_profiles = lambda a, b: [[a, 0.5 * a], [b, 0.8 * b]]  # noqa: E731 (per column, per story)
    return {
        "kind": "building", "learner": "td3", "runs": runs, "building": {"name": "tiny_2story", "n_floors": 2},
        "criteria": {
            "columns": [{"record": "A", "intensity": 1.0, "label": "A x1"},
                        {"record": "B", "intensity": 1.0, "label": "B x1"}],
            "uncontrolled": [{"J1": 1.0}, {"J1": 1.0}], "final": [[{"J1": 0.8}, {"J1": 0.7}]] * 4,
            "drift_profile": {"uncontrolled": column_profiles(0.010, 0.020),
                              "final": [column_profiles(0.008, 0.012 + 0.001 * i) for i in range(4)]},
            "baselines": {"lqg": {}, "lqr_full_state": {}, "lqg_r_weight": 1.0,
                          "drift_profile": {"lqg": {"0.0": column_profiles(0.006, 0.011),
                                                    "0.02": column_profiles(0.007, 0.013)},
                                            "lqr_full_state": {"0.0": column_profiles(0.005, 0.010),
                                                               "0.02": column_profiles(0.006, 0.012)}}},
        },
    }


def _is_png(path) -> bool:
    return path.is_file() and path.stat().st_size > 1000 and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_column_is_the_one_with_the_largest_uncontrolled_peak_drift():
    # Column B's uncontrolled profile peaks at 0.020 (story 1), above A's 0.010.
    assert report.drift_profile_column(minimal_building_results()["criteria"]["drift_profile"]) == 1


def test_write_figures_draws_the_drift_profile_of_a_building(tmp_path):
    results = minimal_building_results()
    report.write_figures(tmp_path, results)
    assert _is_png(tmp_path / report.FIG_DRIFT_PROFILE)
    assert [p.name for p in tmp_path.iterdir()] == [report.FIG_DRIFT_PROFILE]  # no figure data needed


def test_the_figure_leaves_out_missing_baselines(tmp_path):
    results = minimal_building_results()
    del results["criteria"]["baselines"]["drift_profile"]["lqr_full_state"]["0.02"]
    del results["criteria"]["baselines"]["drift_profile"]["lqg"]
    assert report.figure_drift_profile(tmp_path / "fig.png", results)
    assert _is_png(tmp_path / "fig.png")


def test_an_older_building_folder_without_profiles_draws_nothing(tmp_path):
    results = minimal_building_results()
    older = copy.deepcopy(results)
    del older["criteria"]["drift_profile"]
    del older["criteria"]["baselines"]["drift_profile"]
    report.write_figures(tmp_path, older)
    assert not (tmp_path / report.FIG_DRIFT_PROFILE).exists()
    assert report.figure_drift_profile(tmp_path / "fig.png", older) is False
    no_criteria = {k: v for k, v in results.items() if k != "criteria"}
    assert report.figure_drift_profile(tmp_path / "fig.png", no_criteria) is False
    assert list(tmp_path.iterdir()) == []
