"""FSD and LTSD motion-intensity detectors (docs/lab-orientation.md, "Motion-intensity detectors FSD and LTSD")."""

import numpy as np
import pytest

from gaitwatch_lib.orientation.pitch import intensity
from gaitwatch_lib.orientation.pitch.intensity import fsd_intensity, ltsd_intensity


def calm(n=3000, seed=1):
    return 1.0 + 0.001 * np.random.default_rng(seed).standard_normal(n)


def test_calm_signal_not_intense():
    for f in (fsd_intensity, ltsd_intensity):
        res = f(calm(), threshold_db=3.0)
        assert not res.mask.any()
        assert res.mask.shape == (3000,)


def test_burst_marks_frames_around_it():
    a = calm()
    a[1500:1700] += 0.4 * np.sin(2 * np.pi * np.arange(200) / 7.0)
    res = fsd_intensity(a, threshold_db=6.0)
    assert res.mask[1520:1680].all()
    assert not res.mask[:1400].any() and not res.mask[1800:].any()
    hot_frames = res.frame_start[res.frame_intense]
    assert hot_frames.min() >= 1500 - 20 and hot_frames.max() <= 1700
    assert res.t_db.shape == res.frame_start.shape == ((3000 - 20) // 19 + 1,)


def test_frames_are_20_shifted_by_19():
    res = fsd_intensity(calm(400))
    np.testing.assert_array_equal(res.frame_start[:4], [0, 19, 38, 57])


def test_statistic_is_zero_db_on_first_frame():
    res = fsd_intensity(calm(200))
    assert res.t_db[0] == pytest.approx(0.0, abs=1e-9)


def test_statistic_matches_definition_for_a_jump():
    a = np.ones(100)
    a[40:] = 2.0
    res = fsd_intensity(a, threshold_db=3.0)
    # frames 0, 1 constant at 1: spectrum unchanged, T = 0 dB; from frame 3 (start 57) level 2
    w = np.hamming(20)
    ne = np.abs(np.fft.rfft(w, 512))[:256]
    sp = np.abs(np.fft.rfft(2.0 * w, 512))[:256]
    assert res.t_db[3] == pytest.approx(10 * np.log10(np.mean(sp ** 2 / ne ** 2)))
    assert res.frame_intense[3]


def test_ltsd_holds_decision_longer():
    a = calm()
    a[1500:1520] += 0.5
    f = fsd_intensity(a, threshold_db=3.0)
    lt = ltsd_intensity(a, threshold_db=3.0)
    assert f.mask[1500:1520].all() and lt.mask[1500:1520].all()
    assert lt.mask.sum() > 2 * f.mask.sum()
    assert lt.mask[1500:1620].all() and not lt.mask[1700:].any()


def test_zero_signal_is_calm():
    res = fsd_intensity(np.zeros(100))
    assert not res.mask.any()


def test_bad_inputs():
    with pytest.raises(ValueError, match="at least one frame"):
        fsd_intensity(np.ones(10))
    with pytest.raises(ValueError, match=r"signal must be one-dimensional \(n,\), got shape \(30, 2\)"):
        fsd_intensity(np.ones((30, 2)))
    with pytest.raises(ValueError, match=r"signal\[3\]"):
        fsd_intensity(np.r_[np.ones(3), np.nan, np.ones(30)])
    with pytest.raises(ValueError, match=r"shift_samples must be an integer in 1 \.\.\. 20, got 25"):
        fsd_intensity(np.ones(100), shift_samples=25)
    with pytest.raises(ValueError, match=r"threshold_db must be finite, got nan"):
        fsd_intensity(np.ones(100), threshold_db=np.nan)


def test_chunked_processing_matches_single_chunk(monkeypatch):
    a = calm(5000)
    a[1500:1700] += 0.4 * np.sin(np.arange(200))
    a[3000:3020] += 0.5
    full = [f(a, 3.0) for f in (fsd_intensity, ltsd_intensity)]
    monkeypatch.setattr(intensity, "CHUNK_FRAMES", 5)
    small = [f(a, 3.0) for f in (fsd_intensity, ltsd_intensity)]
    for x, y in zip(full, small):
        np.testing.assert_array_equal(x.mask, y.mask)
        np.testing.assert_allclose(x.t_db, y.t_db, rtol=1e-12)


def test_mask_covers_frames_exactly():
    a = calm(400)
    a[100:105] += 1.0
    res = fsd_intensity(a, 3.0)
    expect = np.zeros(400, bool)
    for s, h in zip(res.frame_start, res.frame_intense):
        if h:
            expect[s:s + 20] = True
    expect[res.frame_start[-1] + 20:] = res.frame_intense[-1]
    np.testing.assert_array_equal(res.mask, expect)


@pytest.mark.parametrize("kwargs, message", [
    ({"frame_samples": 1}, r"frame_samples must be an integer in 2 \.\.\. 512, got 1"),
    ({"frame_samples": 600}, r"frame_samples must be an integer in 2 \.\.\. 512, got 600"),
    ({"frame_samples": 20.5}, r"frame_samples must be an integer in 2 \.\.\. 512, got 20\.5"),
    ({"shift_samples": 0}, r"shift_samples must be an integer in 1 \.\.\. 20, got 0"),
    ({"shift_samples": True}, r"shift_samples must be an integer in 1 \.\.\. 20, got True"),
    ({"threshold_db": "3"}, r"threshold_db must be a finite number, got '3'"),
])
def test_bad_frame_arguments_are_named_with_their_value(kwargs, message):
    with pytest.raises(ValueError, match=message):
        fsd_intensity(np.ones(100), **kwargs)


def test_integral_float_frame_sizes_are_accepted():
    a = 1.0 + 0.01 * np.random.default_rng(0).standard_normal(500)
    np.testing.assert_array_equal(fsd_intensity(a, frame_samples=20.0, shift_samples=19.0).t_db,
                                  fsd_intensity(a).t_db)
