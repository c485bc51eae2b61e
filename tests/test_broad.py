"""BROAD benchmark: loader (datasets.broad), scoring, command, and our best filter against vqf on real data."""

import json
import os

import numpy as np
import pytest

from gaitwatch_lib import conventions as cv
from gaitwatch_lib.orientation import quaternion as qf
from gaitwatch_lib.benchmarks import broad
from gaitwatch_lib.cli.bench import broad as broad_cli
from gaitwatch_lib.datasets.broad import load_broad_trial
from gaitwatch_lib.errors import FileFormatError
from gaitwatch_lib.orientation.methods import TRIAXIAL, method
from gaitwatch_lib.paths import shared_dir
from gaitwatch_lib.orientation.peers import Q_ZUP_TO_ZDOWN

TRIAL = "02_undisturbed_slow_rotation_B"


@pytest.fixture(scope="module")
def broad_dir():
    d = shared_dir() / "data" / "real" / "broad"
    if not (d / f"{TRIAL}.hdf5").is_file():
        msg = f"BROAD data missing: {d / (TRIAL + '.hdf5')}"
        if os.environ.get("CI") == "true":
            pytest.fail(msg)
        pytest.skip(msg)
    return d


@pytest.fixture(scope="module")
def trial(broad_dir):
    return load_broad_trial(broad_dir / f"{TRIAL}.hdf5")


def test_loader_converts_to_project_convention(trial):
    assert trial.name == TRIAL
    assert np.isclose(trial.fs_hz, 285.714, atol=1e-3)
    n = len(trial.gyro_rps)
    assert trial.acc_g.shape == (n, 3) and trial.ref_quat.shape == (n, 4) and trial.movement.dtype == bool
    # at rest (before the movement) the reference rotates the gravity-positive reading onto +z (down)
    rest = slice(0, int(5 * trial.fs_hz))
    a_nav = cv.quat_rotate(trial.ref_quat[rest], trial.acc_g[rest])
    ok = np.isfinite(a_nav).all(axis=1)
    assert np.allclose(np.mean(a_nav[ok], axis=0), [0, 0, 1.0], atol=0.02)


def test_best_filter_within_2x_vqf_on_a_slice(trial):
    # the first 70 s: 40 s of rest, then 30 s of movement (scored)
    s = slice(0, int(70 * trial.fs_hz))
    ref_pitch = cv.quat_pitch_deg(trial.ref_quat[s])
    mv = trial.movement[s]
    assert mv.sum() > 20 * trial.fs_hz

    def rmse(f):
        q = f(trial.gyro_rps[s], trial.acc_g[s], trial.fs_hz)
        return broad.pitch_rmse_deg(cv.quat_pitch_deg(q), ref_pitch, mv)[0]

    ours = rmse(qf.QUATERNION_FILTERS["mekf-offline"])
    vqf = rmse(method("vqf-offline-6d", TRIAXIAL).function)
    acc_only = broad.pitch_rmse_deg(cv.trunk_pitch_roll_from_acc_deg(trial.acc_g[s])[0], ref_pitch, mv)[0]
    assert ours < 2.0 * vqf
    assert ours < acc_only / 5


def test_reference_implementation_equal_on_real_recording(trial):
    s = slice(int(45 * trial.fs_hz), int(45 * trial.fs_hz) + 1500)
    for offline in (False, True):
        q_fast = qf.mekf_orientation(trial.gyro_rps[s], trial.acc_g[s], trial.fs_hz, offline=offline)
        q_ref = qf.mekf_orientation_reference(trial.gyro_rps[s], trial.acc_g[s], trial.fs_hz, offline=offline)
        assert np.max(np.abs(cv.quat_pitch_deg(q_fast) - cv.quat_pitch_deg(q_ref))) < 1e-6


def test_pitch_rmse_skips_nan_and_unflagged():
    rmse, n = broad.pitch_rmse_deg([1.0, 2.0, np.nan, 10.0], [0.0, 0.0, 0.0, 0.0], [True, True, True, False])
    assert n == 2 and np.isclose(rmse, np.sqrt(2.5))
    with pytest.raises(ValueError, match="no sample"):
        broad.pitch_rmse_deg([1.0], [np.nan], [True])


def write_fake_trial(path, pitch_deg=15.0, n=600, fs=100.0):
    """A BROAD-layout file of a static sensor (ENU reference, specific force)."""
    import h5py

    q = cv.euler_zyx_to_quat(0.0, pitch_deg, 0.0)
    acc_g = cv.quat_rotate(cv.quat_conjugate(q), [0, 0, 1.0])
    q_enu = cv.quat_multiply(cv.quat_conjugate(Q_ZUP_TO_ZDOWN), q)
    quat = np.tile(q_enu, (n, 1))
    quat[100:110] = np.nan
    with h5py.File(path, "w") as h5:
        h5["imu_acc"] = np.tile(-acc_g * cv.STANDARD_GRAVITY_MS2, (n, 1))
        h5["imu_gyr"] = np.zeros((n, 3))
        h5["imu_mag"] = np.ones((n, 3))
        h5["opt_quat"] = quat
        h5["opt_pos"] = np.zeros((n, 3))
        h5["movement"] = np.arange(n) >= 200
        h5.attrs["sampling_rate"] = fs


def test_command_prints_json_lines(tmp_path, capsys):
    write_fake_trial(tmp_path / "01_fake.hdf5")
    write_fake_trial(tmp_path / "02_fake.hdf5", pitch_deg=-20.0)
    assert broad_cli.main([str(tmp_path)]) == 0
    records = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    names = set(broad.methods()) | {broad.ACC_ONLY}
    assert {r["method"] for r in records} == names
    assert any(m.startswith("vqf") for m in names)
    assert len(records) == 3 * len(names)
    for r in records:
        assert r["rmse_deg"] < 0.1, r
    means = [r for r in records if r["trial"] == "mean"]
    assert len(means) == len(names) and all(r["n_trials"] == 2 for r in means)
    per_trial = [r for r in records if r["trial"] == "01_fake"]
    assert all(r["n_scored"] == 400 for r in per_trial)


def test_command_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="not found"):
        broad_cli.main([str(tmp_path / "missing")])
    with pytest.raises(ValueError, match="no BROAD trial"):
        broad_cli.main([str(tmp_path)])
    import h5py

    with h5py.File(tmp_path / "bad.hdf5", "w") as h5:
        h5["imu_acc"] = np.zeros((5, 3))
    with pytest.raises(FileFormatError, match="imu_gyr"):
        load_broad_trial(tmp_path / "bad.hdf5")
    (tmp_path / "text.hdf5").write_text("not hdf5")
    with pytest.raises(FileFormatError, match="not an HDF5"):
        load_broad_trial(tmp_path / "text.hdf5")
