"""Figures and tables of the axes and calibration reports (manual figures 2.4-2.9, 3.1-3.10; tables 3.1, 3.2).

What each figure marks is checked by counting what is drawn (lines, shaded
spans, labels) on small synthetic signals or the default study's recordings
(``data/default_study``, part of the repository).
"""

import tomllib
from dataclasses import replace

import numpy as np
import pytest
from matplotlib.colors import to_hex
from mpl_toolkits.mplot3d.art3d import Line3DCollection

from gaitwatch_lib.calibration import plots as cp
from gaitwatch_lib.calibration import study as cs
from gaitwatch_lib.calibration.axes import gyro_first_turn, identification_positions, identify_axes
from gaitwatch_lib.benchmarks import calibration as bc
from gaitwatch_lib.benchmarks.calibration import RecoveryRow
from gaitwatch_lib.calibration.gyro import calibrate_gyro
from gaitwatch_lib.device.profile import default_profile, parse_profile, profile_to_toml
from gaitwatch_lib.paths import default_study_manifest
from gaitwatch_lib.study_manifest import load_study

GREEN, RED = "#2ca02c", "#d62728"


@pytest.fixture(scope="module")
def study():
    return load_study(default_study_manifest())


@pytest.fixture(scope="module")
def study_cal(study):
    return cs.calibrate_study(study)


def _trial(study, rid):
    return next(t for t in cs.identification_trials(study) if t.name == rid)


def _spans(ax, color):
    return [p for p in ax.patches if to_hex(p.get_facecolor()) == color]


def _span_samples(patch, fs_hz):
    x = patch.get_x()
    return int(round(x * fs_hz)), int(round((x + patch.get_width()) * fs_hz))


# --------------------------------------------------------------------------
# Chapter 2: identification figures
# --------------------------------------------------------------------------

def test_trunk_accelerometer_figure_draws_the_three_axes_and_marks_down_and_up(study):
    ref = study.profile()
    trial = _trial(study, "axes_trunk_acc_z")
    ident = identify_axes([trial], ref)
    fig = cp.plot_identification(trial, ident, ref)
    ax = fig.axes[0]
    assert len(ax.lines) == 3  # figure 2.4: the three trunk axes, not only the winner
    down, up = _spans(ax, GREEN), _spans(ax, RED)
    assert len(down) == 1 and len(up) == 1
    assert sorted(t.get_text() for t in ax.texts) == ["Z down", "Z up"]
    ev = ident.evidence[0]
    u = trial.recording.channel(ev.channel).astype(float)
    (a0, b0), (a1, b1) = (_span_samples(p, trial.recording.fs_hz) for p in (down[0], up[0]))
    assert b0 <= a1  # down first
    # the marked positions give the evidence's change (down minus up), about 2 g of counts
    assert np.median(u[a0:b0]) - np.median(u[a1:b1]) == pytest.approx(ev.per_channel[ev.channel], rel=0.02)


def test_leg_accelerometer_figure_marks_both_axes(study):
    ref = study.profile()
    trial = _trial(study, "axes_right_shank_acc")
    fig = cp.plot_identification(trial, identify_axes([trial], ref), ref)
    ax = fig.axes[0]
    assert len(ax.lines) == 2  # the unit's x and z channels
    assert len(_spans(ax, GREEN)) == 2 and len(_spans(ax, RED)) == 2
    assert [t.get_text() for t in ax.texts] == ["Z down", "Z up", "X down", "X up"]


def test_identification_positions_are_the_detectors(study):
    trial = _trial(study, "axes_trunk_acc_z")
    chans, pos = identification_positions(trial.recording, study.profile())
    assert chans == sorted(c.channel for c in study.profile().channels if c.sensor == "acc")
    ev = identify_axes([trial], study.profile()).evidence[0]
    i = cp._down_up_pair(pos, chans, ev)
    assert i is not None
    assert pos.modes[i][chans.index(ev.channel)] > pos.modes[i + 1][chans.index(ev.channel)]


def test_gyro_identification_figure_marks_the_first_turn(study):
    trial = _trial(study, "axes_left_arm_gyro_x")
    ident = identify_axes([trial], study.profile())
    ev = ident.evidence[0]
    fig = cp.plot_identification(trial, ident)
    ax = fig.axes[0]
    spans = _spans(ax, GREEN if ev.sense > 0 else RED)
    assert len(spans) == 1
    a, b = _span_samples(spans[0], trial.recording.fs_hz)
    rest = gyro_first_turn(trial.recording.channel(ev.channel), trial.recording.fs_hz).rest
    d = trial.recording.channel(ev.channel)[a:b].astype(float) - rest
    assert np.sign(np.median(d)) == ev.sense
    assert sum(ln.get_linestyle() == "--" for ln in ax.lines) == 2  # +-threshold


# --------------------------------------------------------------------------
# Chapter 3: point cloud, gyroscope grids
# --------------------------------------------------------------------------

def test_ellipsoid_surface_lies_on_the_ellipsoid():
    S = np.array([[260.0, 3.0, -2.0], [3.0, 270.0, 1.0], [-2.0, 1.0, 265.0]])
    b = np.array([-27.0, -7.5, 28.0])
    x, y, z = cp.ellipsoid_surface(S, b, 0.48)
    v = np.stack([x, y, z], axis=-1).reshape(-1, 3)
    assert np.allclose(np.linalg.norm(np.linalg.solve(S, (v - b).T), axis=0), 0.48)
    with pytest.raises(ValueError, match="radius"):
        cp.ellipsoid_surface(S, b, -1.0)
    with pytest.raises(ValueError, match=r"\(3, 3\)"):
        cp.ellipsoid_surface(S[:2], b)


def test_point_cloud_draws_the_fitted_ellipsoid_and_the_sphere(study_cal):
    fig = cp.plot_point_cloud(study_cal.trunk_mag)
    raw_ax, cal_ax = fig.axes
    assert sum(isinstance(c, Line3DCollection) for c in raw_ax.collections) == 1  # fitted ellipsoid
    assert sum(isinstance(c, Line3DCollection) for c in cal_ax.collections) == 1  # the sphere


def test_gyro_grid_has_a_panel_per_axis_with_its_marks(study_cal):
    raws = cs.gyro_raw_signals(study_cal)
    assert set(raws) == set(study_cal.gyro) and len(raws) == 11
    fig = cp.plot_gyro_calibration_grid(raws, study_cal.gyro)
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert len(panels) == 11
    for ax, c in zip(panels, study_cal.gyro.values()):
        assert len(ax.patches) == len(c.static_intervals) + c.n_turns + len(c.rejected_turns)
        assert len(_spans(ax, GREEN)) == c.n_turns
    with pytest.raises(KeyError, match="no signal"):
        cp.plot_gyro_calibration_grid({}, study_cal.gyro)
    with pytest.raises(ValueError, match="no gyroscope"):
        cp.plot_gyro_calibration_grid(raws, {})


def test_turn_scales_grid_draws_every_turn_and_the_reference():
    fs = 100.0
    rng = np.random.default_rng(3)
    t = np.arange(int(30 * fs)) / fs
    cals = {}
    for key, k in ((("left_arm", "x"), -6.0), (("trunk", "z"), 16.5)):
        rate = np.zeros_like(t)
        for t0 in (5.0, 10.0, 15.0, 20.0):  # +180 deg then -180 deg, 1 s each
            for sgn, start in ((1, t0), (-1, t0 + 2.0)):
                m = (t >= start) & (t < start + 1.0)
                rate[m] = sgn * 180.0 * (np.pi / 2) * np.sin(np.pi * (t[m] - start))
        u = 11000.0 + k * rate + rng.normal(0.0, 2.0, t.size)
        cals[key] = calibrate_gyro(u, fs, sense=1 if k > 0 else -1)
    fig = cp.plot_turn_scales_grid(cals, reference_k={("left_arm", "x"): -5.9})
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert len(panels) == 2
    for ax, c in zip(panels, cals.values()):
        assert len(ax.lines[0].get_xdata()) == c.n_turns == 4
    assert sum(ln.get_linestyle() == "--" for ln in panels[0].lines) == 1  # the reference
    assert sum(ln.get_linestyle() == "--" for ln in panels[1].lines) == 0  # none given


# --------------------------------------------------------------------------
# Tables
# --------------------------------------------------------------------------

def test_tables_give_b_against_the_true_constant(study, study_cal):
    truth = bc.true_profile(study)
    g = bc.gyro_table(study_cal, truth)
    assert {"b true (counts)", "b error (counts)", "k error (%)"} <= set(g.columns)
    c = study_cal.gyro[("trunk", "z")]
    row = g.loc[("trunk", "Z")]
    assert row["b error (counts)"] == pytest.approx(c.bias - truth.gyro["trunk"]["z"].b)
    assert g["b error (counts)"].abs().max() < 50  # the day's turn-on bias: a few counts, not a wrong b

    a = bc.accelerometer_table(study_cal, truth)
    assert {"b true (g)", "b error (%)"} <= set(a.columns)
    r = study_cal.biaxial["left_shank"].x
    assert a.loc[("left shank", "X"), "b error (%)"] == pytest.approx(
        100 * (r.b / truth.acc["left_shank"]["x"].b - 1))

    e = bc.ellipsoid_summary(study_cal, truth)
    assert {"b error (counts)", "b SE (counts)"} <= set(e.columns)
    assert e.loc[("trunk magnetometer", "y"), "b error (counts)"] == pytest.approx(
        study_cal.trunk_mag.b[1] - truth.trunk_mag.b_array[1])
    assert np.all(np.isfinite(e["b SE (counts)"])) and np.all(e["b SE (counts)"] > 0)

    # without the truth: no truth columns
    assert "b error (counts)" not in bc.gyro_table(study_cal).columns
    assert "b error (counts)" not in bc.ellipsoid_summary(study_cal).columns


def test_channel_map_toml_is_the_profiles_map():
    prof = default_profile()
    doc = tomllib.loads(cs.channel_map_toml(prof))
    full = tomllib.loads(profile_to_toml(prof))
    assert doc["channels"] == full["channels"]
    assert doc["magnetometer_demux"] == full["magnetometer_demux"]
    assert parse_profile(full).channels == prof.channels


def test_simulated_recovery_table_uses_the_studys_seed(study, monkeypatch):
    seen = {}

    def fake(seed, noise_scale=1.0, **kw):
        seen.update(seed=seed, noise=noise_scale)
        return [RecoveryRow("trunk gyro z bias b", 3.0, 2.0, 1.0, 2.0, "counts"),
                RecoveryRow("trunk gyro z scale k", 16.0, 15.0, 6.7, 0.5, "%")]

    # the evaluation itself (6 s) is tests/test_calibration_benchmark.py's
    monkeypatch.setattr(bc, "evaluate_simulated_calibration", fake)
    tab = bc.simulated_recovery_table(study)
    assert seen == {"seed": study.simulation.seed, "noise": study.simulation.noise_scale}
    assert list(tab["ok"]) == [True, False] and len(tab) == 2
    assert {"quantity", "recovered", "true", "error", "tolerance", "unit", "note"} <= set(tab.columns)
    assert bc.simulated_recovery_table(replace(study, simulation=None)) is None


def test_simulated_recovery_table_reusing_the_studys_recordings_and_calibrations_is_the_full_evaluation(
        study, study_cal):
    # the report's shortcut (the chapter-2 recordings read, the chapter-3 calibrations reused where they
    # ran on the same counts) against the benchmark's evaluation that simulates and calibrates everything
    full = bc.recovery_table(bc.evaluate_simulated_calibration(int(study.simulation.seed),
                                                               float(study.simulation.noise_scale)))
    fast = bc.simulated_recovery_table(study, study_cal)
    assert fast.equals(full)
