"""Automatic synchronisation of GaitWatch and Qualisys."""

import functools

import numpy as np
import pytest

from gaitwatch_lib.device.profile import calibrate_recording
from gaitwatch_lib.errors import SynchronisationError
from gaitwatch_lib.simulate import simulate_trial, true_device_profile
from gaitwatch_lib.validation.marker_pitch import segment_pitch
from gaitwatch_lib.validation.synchronisation import estimate_sync, resample_onto

SEGS = ("left_thigh", "left_shank", "right_thigh", "right_shank")


def _pitch_fn(seed, walk_s=(5.0, np.inf)):
    """Gait-like pitch: quiet standing, strides of varying length (as real gait) in ``walk_s``, quiet again."""
    rng = np.random.default_rng(seed)
    t_fine = np.arange(0, 60, 0.001)
    smooth = np.convolve(rng.normal(size=t_fine.size), np.ones(800) / 800 ** 0.5, "same")
    freq = 0.9 * (1 + 0.03 * smooth)  # stride-to-stride variability of a few percent
    phase = 2 * np.pi * np.cumsum(freq) * 0.001
    ramp = np.clip((t_fine - walk_s[0]) / 1.5, 0, 1) * np.clip((walk_s[1] - t_fine) / 1.5, 0, 1)

    def pitch(t, ph):
        p = np.interp(t, t_fine, phase)
        a = np.interp(t, t_fine, ramp)
        return a * (20 * np.sin(p + ph) + 8 * np.sin(2 * p + 2 * ph))
    return pitch


def _streams(offset_s=3.217, drift_ppm=60.0, seed=1, fs_gw=200.0, fs_q=100.0, noise_dps=3.0, sign=1.0,
             periodic=False, pitch=None):
    rng = np.random.default_rng(seed)
    if pitch is None:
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
    # Adapted: the unrelated marker pitch was a random walk of 0.1-deg steps, which the motion
    # criterion (pitch SD > 2 deg over 1 s) now calls quiet and refuses as "no motion"; with
    # 2-deg steps it moves, and unrelated motion must still be refused as too weak.
    gw, qs, fs_gw, fs_q = _streams()
    rng = np.random.default_rng(9)
    still = {s: np.cumsum(rng.normal(0, 1, v.size)) * 0.1 for s, v in qs.items()}
    with pytest.raises(SynchronisationError, match="no motion to synchronise on"):
        estimate_sync(gw, fs_gw, still, fs_q)
    qs = {s: np.cumsum(rng.normal(0, 1, v.size)) * 2.0 for s, v in qs.items()}
    with pytest.raises(SynchronisationError, match="too weak") as exc:
        estimate_sync(gw, fs_gw, qs, fs_q)
    assert exc.value.evidence["reason"] in ("weak_peak", "low_correlation")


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


# --- simulated trials: short captures, drift, no overlap (tolerances hold for any seed) ---------------------

@functools.lru_cache(maxsize=None)
def _sim(seed, duration_s, offset_s=None, drift_ppm=None):
    """Calibrated gyroscope Y rates, marker pitches and the truth of a simulated normal-gait trial."""
    rec, mk, truth = simulate_trial("normal_gait", seed, duration_s=duration_s, qualisys_offset_s=offset_s,
                                    qualisys_drift_ppm=drift_ppm)
    sig = calibrate_recording(rec, true_device_profile(seed))
    rates = {s: sig.gyro_dps[s][:, 1] for s in SEGS}
    pitch = {s: segment_pitch(mk, s).pitch_deg for s in SEGS}
    header_s = (mk.timestamp - rec.header.start).total_seconds()
    return rates, sig.fs_hz, pitch, mk.rate_hz, truth, header_s


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_short_capture_finds_the_offset_and_fixes_the_drift(seed):
    # 14 s recorded, the capture from 1.5 s, about 4-6 s of it walking: the offset within one
    # GaitWatch sample, the drift (true +40 ppm) not constrained, so fixed at 0 and flagged.
    rates, fs, pitch, fq, truth, _ = _sim(seed, 14.0, 1.5, 40.0)
    r = estimate_sync(rates, fs, pitch, fq)
    assert abs(r.offset_s - truth["qualisys_offset_s"]) < 1.0 / fs
    assert r.drift_ppm == 0.0 and not r.drift_constrained
    assert 2.0 < r.motion_s < 20.0 and "min_motion_for_drift_s=20" in r.drift_note
    assert r.drift_se_ppm > 20.0  # the free fit's SE says how little a short capture constrains drift
    assert r.window_offsets and all(abs(w[1] - r.offset_s) < 2.0 / fs for w in r.window_offsets)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_walking_trial_estimates_the_drift_with_its_standard_error(seed):
    # 32 s (a 30-s trial has 20.5-22 s of walking inside the capture, just above the 20-s rule)
    rates, fs, pitch, fq, truth, header_s = _sim(seed, 32.0, None, 80.0)
    r = estimate_sync(rates, fs, pitch, fq, header_offset_s=header_s)
    assert r.drift_constrained and r.motion_s >= 20.0
    assert abs(r.drift_ppm - 80.0) < 20.0
    assert 0.0 < r.drift_se_ppm < 20.0 and abs(r.drift_ppm - 80.0) < 3.0 * r.drift_se_ppm
    assert abs(r.offset_s - truth["qualisys_offset_s"]) < 1.0 / fs
    assert r.search_s == pytest.approx((header_s - 5.0, header_s + 5.0))


def _warped_streams(wobble_ms, drift_ppm=40.0, offset_s=3.217, lag_ms=(0.0, 0.0, 0.0, 0.0), seed=4):
    """Streams whose marker clock wobbles slowly (model mismatch: +-wobble_ms over ~7 s) about the clock model."""
    fs_gw, fs_q = 200.0, 100.0
    rng = np.random.default_rng(seed)
    pitch = _pitch_fn(seed)
    t_gw = np.arange(int(40 * fs_gw)) / fs_gw
    t_q = np.arange(int(30 * fs_q)) / fs_q
    warp = 1e-3 * wobble_ms * (np.sin(2 * np.pi * t_q / 7.0) + 0.6 * np.sin(2 * np.pi * t_q / 4.3 + 1.0))
    gw, qs = {}, {}
    for i, s in enumerate(SEGS):
        gw[s] = np.gradient(pitch(t_gw, 1.3 * i), t_gw) + rng.normal(0, 3.0, t_gw.size)
        t_true = offset_s + (1 + drift_ppm * 1e-6) * t_q + warp - 1e-3 * lag_ms[i]
        qs[s] = pitch(t_true, 1.3 * i) + rng.normal(0, 0.3, t_q.size)
    return gw, fs_gw, qs, fs_q


def test_drift_standard_error_grows_with_slow_model_mismatch():
    # A slow wobble of the marker clock (as soft tissue or cross-coupling in turns) biases every
    # window the same way for seconds: the SE, from the windows' scatter, must grow to cover it.
    clean = estimate_sync(*_warped_streams(0.0))
    wobbly = estimate_sync(*_warped_streams(2.0), max_drift_se_ppm=1e3)
    assert clean.drift_constrained and abs(clean.drift_ppm - 40.0) < 3.0 * clean.drift_se_ppm
    assert wobbly.drift_se_ppm > 3.0 * clean.drift_se_ppm
    assert abs(wobbly.drift_ppm - 40.0) < 3.0 * wobbly.drift_se_ppm


def test_a_segment_lag_does_not_pose_as_drift():
    # Left leg moves only in the first half of the capture, right leg only in the second, the right
    # leg's markers 2 ms late: without an intercept per segment that is 2 ms over ~15 s, ~130 ppm.
    gw, fs_gw, qs, fs_q = _warped_streams(0.0, drift_ppm=0.0, lag_ms=(0.0, 0.0, 2.0, 2.0))
    t_q = np.arange(qs[SEGS[0]].size) / fs_q
    for s in SEGS:
        first = s.startswith("left")
        quiet_q = (t_q > 16.0) if first else (t_q < 14.0)
        qs[s] = np.where(quiet_q, np.nanmean(qs[s]), qs[s])
        t_gw = np.arange(gw[s].size) / fs_gw
        quiet_g = (t_gw > 3.217 + 16.0) if first else (t_gw < 3.217 + 14.0)
        gw[s] = np.where(quiet_g, 0.0, gw[s])
    r = estimate_sync(gw, fs_gw, qs, fs_q, min_motion_for_drift_s=10.0, max_drift_se_ppm=1e3)
    assert abs(r.drift_ppm) < 40.0 and abs(r.drift_ppm) < 3.0 * r.drift_se_ppm  # far from ~130 ppm


@pytest.mark.parametrize("seed", [1, 2])
@pytest.mark.parametrize("with_header", [False, True])
def test_no_overlap_is_refused_with_the_curve(seed, with_header):
    # The GaitWatch recording cut to 0-12 s, the capture starting at 15 s GaitWatch time.
    rates, fs, pitch, fq, truth, _ = _sim(seed, 30.0)
    gw = {s: v[:int(12 * fs)] for s, v in rates.items()}
    k0 = int(np.ceil((15.0 - truth["qualisys_offset_s"]) * fq))
    qs = {s: v[k0:] for s, v in pitch.items()}
    with pytest.raises(SynchronisationError) as exc:
        estimate_sync(gw, fs, qs, fq, header_offset_s=15.0 if with_header else None)
    ev = exc.value.evidence
    assert ev["lag_s"].shape == ev["xcorr"].shape and ev["xcorr"].size > 1000
    assert np.all(np.abs(ev["xcorr"]) <= 1.0)
    if with_header:
        assert ev["reason"] == "no_overlap" and "no overlap" in str(exc.value)
    else:
        assert ev["reason"] in ("motion_mismatch", "windows_disagree", "low_correlation", "no_motion_window",
                                "implausible_drift")


def _repeating_pitch(period_s=12.0):
    """A pitch that repeats exactly every ``period_s`` but not within it (sines at k / period_s Hz)."""
    rng = np.random.default_rng(5)
    ks = np.arange(8, 17)
    amp, ph0 = rng.uniform(3, 10, ks.size), rng.uniform(0, 2 * np.pi, ks.size)
    return lambda t, ph: sum(a * np.sin(2 * np.pi * k / period_s * t + p + ph * k / 10)
                             for k, a, p in zip(ks, amp, ph0))


@pytest.mark.parametrize("header_error_s", [1.8, -1.9, 0.0])
def test_header_bound_picks_the_right_period(header_error_s):
    gw, qs, fs_gw, fs_q = _streams(3.217, 0.0, pitch=_repeating_pitch())
    with pytest.raises(SynchronisationError, match="ambiguous"):  # peaks every 12 s without the header
        estimate_sync(gw, fs_gw, qs, fs_q)
    r = estimate_sync(gw, fs_gw, qs, fs_q, header_offset_s=3.217 + header_error_s)
    assert abs(r.offset_s - 3.217) < 0.5 / fs_gw and "header offset" in r.search_note


def test_header_bound_names_a_strong_peak_outside_it():
    # Walking only 20-26 s of a 40-s recording; a header 12 s off puts the search where the capture's
    # walking meets the GaitWatch's standing: weak inside, strong outside, and the message says so.
    gw, qs, fs_gw, fs_q = _streams(3.217, 0.0, pitch=_pitch_fn(1, walk_s=(20.0, 26.0)))
    r = estimate_sync(gw, fs_gw, qs, fs_q)  # mostly standing: still within one sample
    assert abs(r.offset_s - 3.217) < 1.0 / fs_gw and not r.drift_constrained and r.motion_s < 10.0
    with pytest.raises(SynchronisationError, match="outside the header's bound the correlation reaches") as exc:
        estimate_sync(gw, fs_gw, qs, fs_q, header_offset_s=3.217 + 12.0, header_tolerance_s=2.0)
    assert abs(exc.value.evidence["outside_offset_s"] - 3.217) < 0.01


@pytest.mark.parametrize("header_s", [float("nan"), 100.0])
def test_an_implausible_header_is_ignored(header_s):
    gw, qs, fs_gw, fs_q = _streams()
    r = estimate_sync(gw, fs_gw, qs, fs_q, header_offset_s=header_s)
    assert abs(r.offset_s - 3.217) < 0.5 / fs_gw and "ignored" in r.search_note


def test_refuses_an_implausible_drift():
    gw, qs, fs_gw, fs_q = _streams(3.217, 1000.0)
    with pytest.raises(SynchronisationError, match=r"implausible clock drift.*max_drift_ppm=200") as exc:
        estimate_sync(gw, fs_gw, qs, fs_q)
    assert exc.value.evidence["reason"] == "implausible_drift"
    assert exc.value.evidence["drift_ppm"] == pytest.approx(1000.0, abs=20.0)


def test_a_drift_with_a_large_standard_error_is_fixed_and_flagged():
    gw, qs, fs_gw, fs_q = _streams(3.217, 60.0)
    free = estimate_sync(gw, fs_gw, qs, fs_q)
    assert free.drift_constrained and 0.0 < free.drift_se_ppm < 20.0
    r = estimate_sync(gw, fs_gw, qs, fs_q, max_drift_se_ppm=0.5 * free.drift_se_ppm)
    assert r.drift_ppm == 0.0 and not r.drift_constrained and "max_drift_se_ppm" in r.drift_note
    assert r.drift_se_ppm == pytest.approx(free.drift_se_ppm)


def test_no_window_with_motion_in_both_is_refused():
    # Walking only in 36-40 s of the GaitWatch recording, beyond the capture (3.2-33.2 s): the capture
    # is quiet standing throughout, and a quiet capture is no evidence at any offset.
    gw, qs, fs_gw, fs_q = _streams(3.217, 0.0, pitch=_pitch_fn(1, walk_s=(36.5, 60.0)))
    with pytest.raises(SynchronisationError, match="no motion to synchronise on"):
        estimate_sync(gw, fs_gw, qs, fs_q)


def _refusals():
    """(expected message, estimate_sync arguments, keywords) of refusals made after the cross-correlation."""
    def args(gw, qs, fs_gw, fs_q):
        return gw, fs_gw, qs, fs_q
    gw, qs, fs_gw, fs_q = _streams()
    rng = np.random.default_rng(9)
    yield "too weak", args(gw, {s: np.cumsum(rng.normal(0, 1, v.size)) * 2.0 for s, v in qs.items()}, fs_gw, fs_q), {}
    yield "ambiguous", args(*_streams(periodic=True)), {}
    yield "anti-correlated", args(*_streams(sign=-1.0)), {}
    yield "implausible clock drift", args(*_streams(3.217, 1000.0)), {}
    yield "no overlap", args(gw, qs, fs_gw, fs_q), {"header_offset_s": 29.0, "header_tolerance_s": 0.5}


@pytest.mark.parametrize("what, args, kwargs", list(_refusals()), ids=[r[0] for r in _refusals()])
def test_every_refusal_after_the_cross_correlation_carries_evidence(what, args, kwargs):
    with pytest.raises(SynchronisationError, match=what) as exc:
        estimate_sync(*args, **kwargs)
    ev = exc.value.evidence
    assert {"lag_s", "xcorr", "best_offset_s", "best_correlation", "reason"} <= set(ev)
    assert ev["lag_s"].shape == ev["xcorr"].shape and isinstance(ev["reason"], str)
    assert str(exc.value) == exc.value.args[0]  # the message alone, as before


def test_refusal_before_the_cross_correlation_has_no_evidence():
    gw, qs, fs_gw, fs_q = _streams()
    with pytest.raises(SynchronisationError) as exc:
        estimate_sync({"left_thigh": gw["left_thigh"]}, fs_gw, {"right_shank": qs["right_shank"]}, fs_q)
    assert exc.value.evidence is None


def test_a_moving_segment_whose_markers_are_lost_for_a_moment_is_not_taken_for_standing():
    # one leg (thigh, shank) keeps moving while the other stops at 12 s and stands. The moving leg's marker
    # pitch is lost for 1 s after that; the standing leg's markers are there. The motion check compares the
    # segments that have a marker pitch: before, the GaitWatch's moving leg against the standing leg's
    # markers was 1 s of "one recording moves while the other stands still", and the trial was refused.
    moving, stopping = _pitch_fn(1, walk_s=(5.0, np.inf)), _pitch_fn(1, walk_s=(5.0, 12.0))

    def pitch(t, ph):  # _streams gives segment i the phase 1.3 i
        return (moving if round(ph / 1.3) < 2 else stopping)(t, ph)
    gw, qs, fs_gw, fs_q = _streams(drift_ppm=0.0, pitch=pitch)
    for s in SEGS[:2]:
        qs[s][1800:1900] = np.nan  # capture 18-19 s: GaitWatch 21.2-22.2 s, the other leg standing
    r = estimate_sync(gw, fs_gw, qs, fs_q)
    assert abs(r.offset_s - 3.217) < 0.5 / fs_gw
