"""Agreement metrics, quiet period, cycles."""

import numpy as np
import pytest

from gaitwatch_lib.validation.metrics import (agreement, detect_cycles, per_cycle, quiet_period, rmse_deg,
    static_offset_deg)


def test_agreement_numbers():
    ref = np.array([0.0, 10.0, 20.0, 10.0, np.nan])
    est = np.array([1.0, 11.0, 21.0, 13.0, 5.0])
    m = agreement(est, ref)
    assert m.n == 4 and m.excluded_fraction == pytest.approx(0.2)
    d = np.array([1.0, 1.0, 1.0, 3.0])
    assert m.rmse_deg == pytest.approx(np.sqrt(np.mean(d ** 2)))
    assert m.bias_deg == pytest.approx(1.5)
    assert m.sd_deg == pytest.approx(np.std(d, ddof=1))
    assert m.loa_high_deg == pytest.approx(1.5 + 1.96 * np.std(d, ddof=1))
    assert m.max_abs_deg == 3.0


def test_agreement_input_errors():
    with pytest.raises(ValueError, match="equal length"):
        agreement(np.zeros(3), np.zeros(4))
    assert np.isnan(agreement(np.full(3, np.nan), np.zeros(3)).rmse_deg)


def test_quiet_period_and_static_offset():
    fs = 100.0
    t = np.arange(1000) / fs
    rate = np.where(t < 3.0, 0.5, 80 * np.sin(2 * np.pi * t))
    q = quiet_period([rate, rate], fs, min_s=1.0)
    assert q.start == 0 and q.stop <= 300
    est, ref = np.full(1000, 5.0), np.full(1000, 2.0)
    assert static_offset_deg(est, ref, q) == pytest.approx(3.0)
    with pytest.raises(ValueError, match="quiet"):
        quiet_period([80 * np.sin(2 * np.pi * t)], fs)


def test_cycles():
    fs = 100.0
    t = np.arange(2000) / fs
    rate = 200 * np.sin(2 * np.pi * 1.0 * t)
    cyc = detect_cycles(rate, fs)
    assert len(cyc) in (18, 19)
    assert all(abs((b - a) - 100) <= 1 for a, b in cyc)
    rows = per_cycle(rate + 1.0, rate, cyc)
    assert rows[0]["bias_deg"] == pytest.approx(1.0)


def test_rmse_is_the_one_implementation_of_every_variant():
    est = np.array([3.0, 3.0, 5.0, np.nan, 7.0])
    ref = np.zeros(5)
    d = est - ref
    # NaN skipped (the default), NaN kept (the lab's scoring: NaN propagates)
    assert rmse_deg(est, ref) == float(np.sqrt(np.mean(d[np.isfinite(d)] ** 2)))
    assert np.isnan(rmse_deg(est, ref, finite_only=False))
    # a selection (slice or mask) and a static offset over other samples, in that order
    assert rmse_deg(est, ref, select=slice(2, 3), offset_from=slice(0, 2)) == 2.0
    mask = np.array([False, False, True, True, True])
    assert rmse_deg(est, ref, select=mask, offset_from=slice(0, 2), return_n=True) == (np.sqrt(10.0), 2)  # (5 - 3, 7 - 3)
    # no valid offset sample: nothing removed
    assert rmse_deg(est, ref, select=slice(0, 1), offset_from=slice(3, 4)) == 3.0
    # agreement's RMSE is this one
    ok = np.isfinite(est)
    assert agreement(est, ref).rmse_deg == rmse_deg(est[ok], ref[ok], finite_only=False)
    with pytest.raises(ValueError, match="no sample"):
        rmse_deg(est, ref, select=slice(3, 4))
    with pytest.raises(ValueError, match="same shape"):
        rmse_deg(est, ref[:4])
    with pytest.raises(ValueError, match="select"):
        rmse_deg(est, ref, select=mask[:3])
