"""Automatic synchronisation of GaitWatch and Qualisys."""

import numpy as np
import pytest

from gaitwatch_lib.errors import SynchronisationError
from gaitwatch_lib.validation.synchronisation import estimate_sync, resample_onto

SEGS = ("left_thigh", "left_shank", "right_thigh", "right_shank")


def _pitch_fn(seed):
    """Gait-like pitch: quiet standing for 5 s, then strides of varying length (as real gait)."""
    rng = np.random.default_rng(seed)
    t_fine = np.arange(0, 60, 0.001)
    smooth = np.convolve(rng.normal(size=t_fine.size), np.ones(800) / 800 ** 0.5, "same")
    freq = 0.9 * (1 + 0.03 * smooth)  # stride-to-stride variability of a few percent
    phase = 2 * np.pi * np.cumsum(freq) * 0.001
    ramp = np.clip((t_fine - 5.0) / 1.5, 0, 1)

    def pitch(t, ph):
        p = np.interp(t, t_fine, phase)
        a = np.interp(t, t_fine, ramp)
        return a * (20 * np.sin(p + ph) + 8 * np.sin(2 * p + 2 * ph))
    return pitch


def _streams(offset_s=3.217, drift_ppm=60.0, seed=1, fs_gw=200.0, fs_q=100.0, noise_dps=3.0, sign=1.0,
             periodic=False):
    rng = np.random.default_rng(seed)
    pitch = _pitch_fn(seed) if not periodic else (lambda t, ph: 20 * np.sin(2 * np.pi * 0.9 * t + ph))
    t_gw = np.arange(int(40 * fs_gw)) / fs_gw
    t_q = np.arange(int(30 * fs_q)) / fs_q
    gw, qs = {}, {}
    for i, s in enumerate(SEGS):
        gw[s] = sign * np.gradient(pitch(t_gw, 1.3 * i), t_gw) + rng.normal(0, noise_dps, t_gw.size)
        p = pitch(offset_s + (1 + drift_ppm * 1e-6) * t_q, 1.3 * i) + rng.normal(0, 0.3, t_q.size)
        p[900 + 40 * i: 960 + 40 * i] = np.nan
        qs[s] = p
    return gw, qs, fs_gw, fs_q


@pytest.mark.parametrize("offset_s,drift_ppm", [(3.217, 60.0), (0.5, -40.0), (-0.8, 0.0)])
def test_recovers_offset_and_drift(offset_s, drift_ppm):
    gw, qs, fs_gw, fs_q = _streams(offset_s, drift_ppm)
    r = estimate_sync(gw, fs_gw, qs, fs_q)
    assert abs(r.offset_s - offset_s) < 0.5 / fs_gw  # within half a GaitWatch sample
    assert abs(r.drift_ppm - drift_ppm) < 20.0
    assert r.correlation > 0.99 and set(r.segments) == set(SEGS)
    assert len(r.window_offsets) == 4


def test_one_segment_missing_still_synchronises():
    gw, qs, fs_gw, fs_q = _streams()
    del qs["right_shank"]
    r = estimate_sync(gw, fs_gw, qs, fs_q)
    assert "right_shank" not in r.segments and abs(r.offset_s - 3.217) < 0.0025


def test_refuses_unrelated_signals():
    gw, qs, fs_gw, fs_q = _streams()
    rng = np.random.default_rng(9)
    qs = {s: np.cumsum(rng.normal(0, 1, v.size)) * 0.1 for s, v in qs.items()}
    with pytest.raises(SynchronisationError, match="too weak"):
        estimate_sync(gw, fs_gw, qs, fs_q)


def test_refuses_a_strictly_periodic_motion():
    gw, qs, fs_gw, fs_q = _streams(periodic=True)
    with pytest.raises(SynchronisationError, match="ambiguous"):
        estimate_sync(gw, fs_gw, qs, fs_q)


def test_refuses_sign_error():
    gw, qs, fs_gw, fs_q = _streams(sign=-1.0)
    with pytest.raises(SynchronisationError, match="anti-correlated"):
        estimate_sync(gw, fs_gw, qs, fs_q)


def test_no_common_segment():
    gw, qs, fs_gw, fs_q = _streams()
    with pytest.raises(SynchronisationError, match="no segment"):
        estimate_sync({"left_thigh": gw["left_thigh"]}, fs_gw, {"right_shank": qs["right_shank"]}, fs_q)


def test_resample_onto_marks_outside_and_gaps():
    t = np.arange(10.0)
    v = t.copy()
    v[5] = np.nan
    out = resample_onto(t, v, np.array([-1.0, 0.5, 4.5, 6.5, 9.5]))
    assert np.isnan(out[0]) and out[1] == pytest.approx(0.5) and np.isnan(out[2])
    assert out[3] == pytest.approx(6.5) and np.isnan(out[4])


def test_resample_with_the_clock_model():
    gw, qs, fs_gw, fs_q = _streams(2.0, 80.0)
    r = estimate_sync(gw, fs_gw, qs, fs_q)
    t_q = np.arange(qs["left_thigh"].size) / fs_q
    t_gw = np.arange(8000) / fs_gw
    on_gw = r.resample(t_q, qs["left_thigh"], t_gw)
    ok = np.isfinite(on_gw)
    assert ok[int(2.5 * fs_gw)] and not ok[int(1.5 * fs_gw)]
    assert np.nanmax(np.abs(on_gw[ok] - _pitch_fn(1)(t_gw[ok], 0.0))) < 2.0


@pytest.mark.parametrize("name, rates", [("fs_gw_hz", (0.0, 100.0)), ("fs_qs_hz", (200.0, float("nan"))),
                                         ("fs_qs_hz", (200.0, "100"))])
def test_refuses_a_bad_sampling_rate_naming_it(name, rates):
    gw, qs, _, _ = _streams()
    bad = rates[0] if name == "fs_gw_hz" else rates[1]
    with pytest.raises(ValueError, match=rf"{name} must be a positive finite sampling rate in Hz, got {bad!r}"):
        estimate_sync(gw, rates[0], qs, rates[1])
