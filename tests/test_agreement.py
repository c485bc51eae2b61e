"""Agreement statistics (gaitwatch_lib/validation/agreement.py) against published worked examples and identities."""

import numpy as np
import pytest
import scipy.stats

from gaitwatch_lib.validation.agreement import (bland_altman, cmc, icc, proportional_bias,
                                                 repeated_measures_loa)

# Bland & Altman (1986), Lancet 327:307, table 1: peak expiratory flow rate (l/min), first readings of the
# Wright and the mini Wright meter of 17 subjects. The paper prints: mean difference -2.1, SD 38.8, limits
# -2.1 - 2 x 38.8 = -79.7 and -2.1 + 2 x 38.8 = 75.5 (from the rounded numbers, with 2 SD).
WRIGHT = [494, 395, 516, 434, 476, 557, 413, 442, 650, 433, 417, 656, 267, 478, 178, 423, 427]
MINI_WRIGHT = [512, 430, 520, 428, 500, 600, 364, 380, 658, 445, 432, 626, 260, 477, 259, 350, 451]

# Shrout & Fleiss (1979), Psychol Bull 86:420, table 2: 6 targets rated by 4 judges. They print
# ICC(2,1) = 0.29, ICC(3,1) = 0.71, ICC(2,4) = 0.62, ICC(3,4) = 0.91; McGraw & Wong's (1996) A,1, C,1,
# A,k and C,k are these. (Their confidence intervals of this table are not checked against print here:
# the printed interval digits were not available to us; the intervals are checked against pingouin below.)
SHROUT_FLEISS = [[9, 2, 5, 8], [6, 1, 3, 2], [8, 4, 6, 8], [7, 1, 2, 6], [10, 5, 6, 9], [6, 2, 4, 7]]

# Bland & Altman (2007), J Biopharm Stat 17:571, table 1 (the study of Bland & Altman 1999, Stat Methods Med Res
# 8:135, table 4, whose printed values are said to differ slightly from these): cardiac ejection fraction by
# radionuclide ventriculography (RV) and impedance cardiography (IC), 12 subjects, 60 pairs (3-6 per subject). For "the true value varies" the paper prints: mean difference 0.6021667,
# residual (within-subject) mean square 0.170714026, subjects' mean square 4.2090856, divisor 4.9818182, total
# variance 0.98133606, SD 0.99062408, limits (1.96 SD) -1.3394565 to 2.5437899.
CO_COUNTS = [5, 4, 6, 5, 6, 4, 4, 6, 3, 5, 6, 6]
CO_RV = [7.83, 7.42, 7.89, 7.12, 7.88, 6.16, 7.26, 6.71, 6.54, 4.75, 5.24, 4.86, 4.78, 6.05, 5.42, 4.21, 3.61, 3.72,
         3.87, 3.92, 3.13, 2.98, 2.85, 3.17, 3.09, 3.12, 5.92, 6.42, 5.92, 6.27, 7.13, 6.62, 6.58, 6.93, 4.54, 4.81,
         5.11, 5.29, 5.39, 5.57, 4.48, 4.92, 3.97, 4.22, 4.65, 4.74, 4.44, 4.5, 6.78, 6.07, 6.52, 6.42, 6.41, 5.76,
         5.06, 4.72, 4.9, 4.8, 4.9, 5.1]
CO_IC = [6.57, 5.62, 6.9, 6.57, 6.35, 4.06, 4.29, 4.26, 4.09, 4.71, 5.5, 5.08, 5.02, 6.01, 5.67, 4.14, 4.2, 4.61,
         4.68, 5.04, 3.03, 2.86, 2.77, 2.46, 2.32, 2.43, 5.9, 5.81, 5.7, 5.76, 5.09, 4.63, 4.61, 5.09, 4.72, 4.61,
         4.36, 4.2, 4.36, 4.2, 3.17, 3.12, 2.96, 4.35, 4.62, 3.16, 3.53, 3.53, 7.2, 6.09, 7, 7.1, 7.4, 6.8, 4.5,
         4.2, 3.8, 3.8, 4.2, 4.5]


def test_repeated_measures_bland_altman_2007_cardiac_output_example():
    subject = np.repeat(np.arange(12), CO_COUNTS)
    m = np.asarray(CO_COUNTS)
    lam = (m.sum() ** 2 - np.sum(m ** 2)) / (11 * m.sum())
    assert (m.sum(), np.sum(m ** 2), round(lam, 7)) == (60, 312, 4.9818182)
    z = 1.96  # the paper's multiplier: coverage 2 Phi(1.96) - 1
    rm = repeated_measures_loa(CO_RV, CO_IC, subject, coverage=2 * scipy.stats.norm.cdf(z) - 1)
    assert (rm.n, rm.n_subjects) == (60, 12)
    ms_within = rm.sd_within ** 2
    ms_subjects = lam * rm.sd_between ** 2 + ms_within
    # equal to the printed digits, up to one unit in the last (the paper computes from rounded intermediates:
    # its own SD from its printed mean squares is 0.99062406, against the 0.99062408 it prints)
    assert round(rm.bias, 7) == 0.6021667
    assert ms_within == pytest.approx(0.170714026, abs=5e-8)
    assert ms_subjects == pytest.approx(4.2090856, abs=5e-7)
    assert rm.sd ** 2 == pytest.approx(0.98133606, abs=1e-7)
    assert rm.sd == pytest.approx(0.99062408, abs=5e-8)
    assert (rm.loa_low, rm.loa_high) == pytest.approx((-1.3394565, 2.5437899), abs=1e-7)


def test_bland_altman_1986_peak_flow_example():
    ba = bland_altman(WRIGHT, MINI_WRIGHT)
    assert (round(ba.bias, 1), round(ba.sd, 1)) == (-2.1, 38.8)
    assert round(round(ba.bias, 1) - 2 * round(ba.sd, 1), 1) == -79.7
    assert round(round(ba.bias, 1) + 2 * round(ba.sd, 1), 1) == 75.5
    # the 95 % limits (z = 1.96) and the intervals of Bland & Altman (1999): SE(bias) = s / sqrt(n),
    # SE(limit) = s sqrt(3 / n), t with 16 degrees of freedom
    t = 2.1199052992210112
    assert ba.loa_low == pytest.approx(ba.bias - 1.959963984540054 * ba.sd)
    assert ba.bias_ci == pytest.approx((ba.bias - t * ba.sd / np.sqrt(17), ba.bias + t * ba.sd / np.sqrt(17)))
    assert ba.loa_high_ci[1] - ba.loa_high_ci[0] == pytest.approx(2 * t * ba.sd * np.sqrt(3 / 17))


@pytest.mark.parametrize("form, printed", [("A,1", 0.29), ("C,1", 0.71), ("A,k", 0.62), ("C,k", 0.91)])
def test_icc_shrout_fleiss_1979_example(form, printed):
    r = icc(SHROUT_FLEISS, form)
    assert round(r.value, 2) == printed and r.form == form and (r.n_subjects, r.k_raters) == (6, 4)


def test_icc_absolute_agreement_is_lowered_by_an_offset_consistency_is_not():
    rng = np.random.default_rng(1)
    truth = rng.normal(0, 10, 200)
    x = np.column_stack([truth + rng.normal(0, 1, 200), truth + 5.0 + rng.normal(0, 1, 200)])
    assert icc(x, "C,1").value > 0.98 > icc(x, "A,1").value
    assert icc(x[:, [0, 0]], "A,1").value == pytest.approx(1.0)


def test_repeated_measures_reduce_to_bland_altman_with_one_pair_per_subject():
    ba = bland_altman(WRIGHT, MINI_WRIGHT)
    rm = repeated_measures_loa(WRIGHT, MINI_WRIGHT, subject=np.arange(17))
    assert rm.sd == pytest.approx(ba.sd) and rm.bias == pytest.approx(ba.bias) and rm.n_subjects == 17


def test_repeated_measures_recover_the_total_sd_of_correlated_samples():
    # 8 subjects x 500 samples: a subject offset (SD 2) and a within-subject error (SD 1): total SD sqrt(5)
    rng = np.random.default_rng(7)
    subj = np.repeat(np.arange(8), 500)
    offset = rng.normal(0, 2.0, 8)[subj]
    b = rng.normal(0, 10, subj.size)
    a = b + 0.5 + offset + rng.normal(0, 1.0, subj.size)
    rm = repeated_measures_loa(a, b, subj)
    assert rm.sd == pytest.approx(np.sqrt(np.var(offset[::500], ddof=1) + 1.0), rel=0.05)
    naive = bland_altman(a, b)
    # pooling the samples as independent makes the bias interval far too narrow
    assert (rm.bias_ci[1] - rm.bias_ci[0]) > 10 * (naive.bias_ci[1] - naive.bias_ci[0])


def test_proportional_bias_finds_a_scale_error_and_not_an_offset():
    truth = np.linspace(-30, 30, 121)
    assert proportional_bias(0.9 * truth, truth).slope == pytest.approx(-0.1 / 0.95)
    off = proportional_bias(truth + 2.0, truth)
    assert off.slope == pytest.approx(0.0, abs=1e-12) and off.intercept == pytest.approx(2.0)


# Bland & Altman (1999), Stat Methods Med Res 8:135, section 3.2 "A regression approach for nonuniform
# differences", table 3 (p. 146): fat content of human milk (g/100 ml), 45 samples, by enzymic hydrolysis of
# triglycerides (Trig) and by the standard Gerber method (Lucas et al. 1987, J Dairy Res 54:487). The values are
# those of the `milk` data set of the MethComp R package (B. Carstensen), which gives that table as its source.
# The paper regresses D = Trig - Gerber on A = (Trig + Gerber) / 2, finds the absolute residuals unrelated to A
# and draws limits parallel to the line (figure 8, p. 148) from the residual SD, which it prints as
# s_d = 0.08033 (p. 148). That printed number is quoted from E. Huizinga's ba1999demo.m (MATLAB package
# Bland-Altman-Analysis), which reproduces the paper section by section: the paper's own text and its printed
# coefficients b0, b1 were not available to us, so only s_d is checked against print. Huizinga's SD of the
# residuals on n - 1 degrees of freedom gives 0.07941 ("less than 1.2 %" off, as his script notes); the
# printed 0.08033 is the residual SD on n - 2, the ``residual_sd`` here.
MILK_TRIG = [0.96, 1.16, 0.97, 1.01, 1.25, 1.22, 1.46, 1.66, 1.75, 1.72, 1.67, 1.67, 1.93, 1.99, 2.01, 2.28, 2.15,
             2.29, 2.45, 2.4, 2.79, 2.77, 2.64, 2.73, 2.67, 2.61, 3.01, 2.93, 3.18, 3.18, 3.19, 3.12, 3.33, 3.51,
             3.66, 3.95, 4.2, 4.05, 4.3, 4.74, 4.71, 4.71, 4.74, 5.23, 6.21]
MILK_GERBER = [0.85, 1, 1, 1, 1.2, 1.2, 1.38, 1.65, 1.68, 1.7, 1.7, 1.7, 1.88, 2, 2.05, 2.17, 2.2, 2.28, 2.43, 2.55,
               2.6, 2.65, 2.67, 2.7, 2.7, 2.7, 3, 3.02, 3.03, 3.11, 3.15, 3.15, 3.4, 3.42, 3.62, 3.95, 4.27, 4.3,
               4.35, 4.75, 4.79, 4.8, 4.8, 5.42, 6.2]


def test_proportional_bias_bland_altman_1999_milk_fat_example():
    pb = proportional_bias(MILK_TRIG, MILK_GERBER)
    assert (pb.n, pb.n_dropped) == (45, 0)
    assert round(pb.residual_sd, 5) == 0.08033  # printed s_d, to its 5 decimals
    # the same fit by numpy (independent implementation), every field to 1e-9
    a, b = np.asarray(MILK_TRIG), np.asarray(MILK_GERBER)
    (slope, intercept), rss = np.polyfit((a + b) / 2, a - b, 1, full=True)[:2]
    assert abs(pb.slope - slope) < 1e-9 and abs(pb.intercept - intercept) < 1e-9
    assert abs(pb.residual_sd - np.sqrt(rss[0] / 43)) < 1e-9
    # computed here, not printed: the slope is clearly non-zero (-0.028, p = 0.005), hence a sloped line
    assert pb.slope_ci[1] < 0 and pb.p_value < 0.01


def test_cmc_is_one_for_identical_waveforms_and_falls_with_differences():
    f = np.linspace(0, 2 * np.pi, 101)
    base = 30 * np.sin(f)
    same = np.stack([np.stack([base, base])] * 5)
    assert cmc(same) == pytest.approx(1.0)
    rng = np.random.default_rng(3)
    noisy = same + rng.normal(0, 3.0, same.shape)
    shifted = same + np.array([0.0, 10.0])[None, :, None]
    assert 0.9 < cmc(noisy) < 1.0
    assert cmc(shifted) < cmc(noisy)
    assert np.isnan(cmc(np.stack([np.stack([base, -base])])))  # opposite waveforms: undefined


@pytest.mark.parametrize("call, match", [
    (lambda: bland_altman([1.0, np.inf, 2.0, 3.0], [1, 2, 3, 4]), "a: 1 value\\(s\\) are infinite"),
    (lambda: bland_altman([1.0, 2.0], [1.0, 2.0]), "at least 3"),
    (lambda: bland_altman([1.0, np.nan, 2.0, 3.0], [1, 2, 3, np.nan]), "2 pair\\(s\\) without NaN \\(2 dropped\\)"),
    (lambda: repeated_measures_loa([1, 2, 3], [1, 2, 4], subject=[0, 0]), "subject: 2 labels for 3 pairs"),
    (lambda: icc(SHROUT_FLEISS, "A,1", confidence=1.0), "confidence=1.0"),
    (lambda: icc([[1.0, np.nan], [2.0, 3.0]]), "ratings: 1 row\\(s\\) without NaN \\(1 dropped\\)"),
    (lambda: bland_altman([1, 2, 3], [1, 2, 3], confidence=95), "confidence=95"),
    (lambda: repeated_measures_loa([1, 2, 3], [1, 2, 4], subject=[0, 0, 0]), "at least 2 are needed"),
    (lambda: icc(SHROUT_FLEISS, "ICC(2,1)"), "form='ICC\\(2,1\\)'"),
    (lambda: icc([1, 2, 3]), "ratings: shape"),
    (lambda: icc([[1.0, np.inf], [2.0, 3.0]]), "ratings: 1 value\\(s\\) are infinite"),
    (lambda: cmc(np.zeros((3, 1, 10))), "curves: shape"),
])
def test_bad_input_is_refused_naming_the_argument(call, match):
    with pytest.raises(ValueError, match=match):
        call()


# --------------------------------------------------------------------------------------------------------
# Independent implementation. pingouin 0.7.0 (intraclass_corr) is the reference implementation of these ICCs
# and their intervals, but it is not a dependency of the project: it pulls scikit-learn, joblib,
# threadpoolctl, statsmodels, patsy, formulaic, interface-meta, narwhals, wrapt, seaborn, xarray,
# pandas-flavor and tabulate (13 packages, none used by the library) for one test. Its numbers on the
# Shrout & Fleiss table were computed once with pingouin 0.7.0 (numpy 2.4.6, scipy 1.17.1, pandas 3.1.2),
# unrounded (pingouin.config._no_rounding), and are frozen here. pingouin's rows and McGraw & Wong's forms
# coincide by definition: "ICC(A,1)" = A,1, "ICC(C,1)" = C,1, "ICC(A,k)" = A,k, "ICC(C,k)" = C,k (pingouin's
# A,k interval is the Spearman-Brown transform of its A,1 interval, algebraically McGraw & Wong's A,k row).
# --------------------------------------------------------------------------------------------------------
PINGOUIN_SHROUT_FLEISS = {
    "A,1": (0.28976377952755916, (0.018786513374712058, 0.7610843696489527)),
    "C,1": (0.7148407148407154, (0.34246476503392614, 0.9458582599553597)),
    "A,k": (0.6200505475989893, (0.07113681530250353, 0.9272320401677219)),
    "C,k": (0.9093155423770697, (0.6756747138163055, 0.9858916781690623)),
}
PINGOUIN_F, PINGOUIN_P = 11.027247956403299, 0.000134566516484335  # its F (ICC(A,1) row) and pval


@pytest.mark.parametrize("form", ["A,1", "C,1", "A,k", "C,k"])
def test_icc_and_interval_equal_pingouin_0_7_0(form):
    r = icc(SHROUT_FLEISS, form)
    value, (low, high) = PINGOUIN_SHROUT_FLEISS[form]
    assert abs(r.value - value) < 1e-9 and abs(r.ci[0] - low) < 1e-9 and abs(r.ci[1] - high) < 1e-9
    assert abs(r.f_value - PINGOUIN_F) < 1e-9 and abs(r.p_value - PINGOUIN_P) < 1e-12
    assert (r.df1, r.df2, r.confidence) == (5, 15, 0.95)


def _icc_by_least_squares(x, form, confidence=0.95):
    """The ICC and its interval from another route: the mean squares of a least-squares fit of the additive
    two-way model (dummy columns for rows and columns, numpy's lstsq), and for A the Satterthwaite degrees of
    freedom in Shrout & Fleiss' (1979) form, as pingouin writes it (with F_J = MS_C / MS_E)."""
    x = np.asarray(x, float)
    n, k = x.shape
    y = x.ravel()
    rows, cols = np.repeat(np.arange(n), k), np.tile(np.arange(k), n)
    design = np.column_stack([np.ones(n * k)] + [(rows == i) * 1.0 for i in range(1, n)]
                             + [(cols == j) * 1.0 for j in range(1, k)])
    fit = design @ np.linalg.lstsq(design, y, rcond=None)[0]
    rows_only = np.column_stack([np.ones(n * k)] + [(rows == i) * 1.0 for i in range(1, n)])
    cols_only = np.column_stack([np.ones(n * k)] + [(cols == j) * 1.0 for j in range(1, k)])
    sse = np.sum((y - fit) ** 2)
    ss_r = np.sum((y - cols_only @ np.linalg.lstsq(cols_only, y, rcond=None)[0]) ** 2) - sse
    ss_c = np.sum((y - rows_only @ np.linalg.lstsq(rows_only, y, rcond=None)[0]) ** 2) - sse
    msr, msc, mse = ss_r / (n - 1), ss_c / (k - 1), sse / ((n - 1) * (k - 1))
    q = 0.5 + confidence / 2
    f = scipy.stats.f.ppf
    if form.startswith("C"):
        fl, fu = msr / mse / f(q, n - 1, (n - 1) * (k - 1)), msr / mse * f(q, (n - 1) * (k - 1), n - 1)
        one = ((msr - mse) / (msr + (k - 1) * mse), (fl - 1) / (fl + k - 1), (fu - 1) / (fu + k - 1))
        return one if form == "C,1" else ((msr - mse) / msr, 1 - 1 / fl, 1 - 1 / fu)
    r = (msr - mse) / (msr + (k - 1) * mse + k * (msc - mse) / n)
    fj = msc / mse
    v = ((n - 1) * (k - 1) * (k * r * fj + n * (1 + (k - 1) * r) - k * r) ** 2
         / ((n - 1) * k ** 2 * r ** 2 * fj ** 2 + (n * (1 + (k - 1) * r) - k * r) ** 2))
    fu_, fl_ = f(q, n - 1, v), f(q, v, n - 1)
    lo = n * (msr - fu_ * mse) / (fu_ * (k * msc + (k * n - k - n) * mse) + n * msr)
    hi = n * (fl_ * msr - mse) / (k * msc + (k * n - k - n) * mse + n * fl_ * msr)
    if form == "A,1":
        return r, lo, hi
    sb = lambda p: k * p / (1 + (k - 1) * p)  # noqa: E731  Spearman-Brown
    return sb(r), sb(lo), sb(hi)


@pytest.mark.parametrize("form", ["A,1", "C,1", "A,k", "C,k"])
@pytest.mark.parametrize("seed", [0, 1])
def test_icc_equals_a_least_squares_formulation_on_random_tables(form, seed):
    rng = np.random.default_rng(seed)
    x = rng.normal(0, 5, (12, 1)) + rng.normal(0, 1, (1, 3)) + rng.normal(0, 2, (12, 3))
    r = icc(x, form, confidence=0.9)
    ref = _icc_by_least_squares(x, form, confidence=0.9)
    assert max(abs(r.value - ref[0]), abs(r.ci[0] - ref[1]), abs(r.ci[1] - ref[2])) < 1e-9


def test_icc_drops_rows_with_nan_and_says_how_many():
    with_nan = np.vstack([SHROUT_FLEISS, [np.nan, 1.0, 2.0, 3.0]])
    r = icc(with_nan, "A,1")
    assert r.n_dropped == 1 and r.n_subjects == 6 and r.value == icc(SHROUT_FLEISS, "A,1").value


def test_bland_altman_bias_interval_equals_scipy_one_sample_t_interval():
    ba = bland_altman(WRIGHT, MINI_WRIGHT, confidence=0.9)
    ci = scipy.stats.ttest_1samp(np.subtract(WRIGHT, MINI_WRIGHT), 0.0).confidence_interval(0.9)
    assert abs(ba.bias_ci[0] - ci.low) < 1e-9 and abs(ba.bias_ci[1] - ci.high) < 1e-9


def test_bland_altman_drops_nan_pairs_and_says_how_many():
    a, b = WRIGHT + [np.nan, 300.0], MINI_WRIGHT + [310.0, np.nan]
    ba = bland_altman(a, b)
    assert (ba.n, ba.n_dropped) == (17, 2) and ba.bias == bland_altman(WRIGHT, MINI_WRIGHT).bias


def test_proportional_bias_equals_numpy_polyfit_and_pearson_test():
    rng = np.random.default_rng(5)
    truth = rng.uniform(-40, 40, 50)
    a, b = 1.05 * truth + rng.normal(0, 2, 50), truth + rng.normal(0, 2, 50)
    pb = proportional_bias(a, b)
    x, d = (a + b) / 2, a - b
    coef, cov = np.polyfit(x, d, 1, cov=True)  # cov scaled by the residual variance on n - 2 df
    t = scipy.stats.t.ppf(0.975, 48)
    assert abs(pb.slope - coef[0]) < 1e-9 and abs(pb.intercept - coef[1]) < 1e-9
    assert abs(pb.slope_ci[1] - (coef[0] + t * np.sqrt(cov[0, 0]))) < 1e-9
    assert abs(pb.intercept_ci[0] - (coef[1] - t * np.sqrt(cov[1, 1]))) < 1e-9
    assert abs(pb.p_value - scipy.stats.pearsonr(x, d).pvalue) < 1e-9  # the slope test is the r test
    assert pb.n == 50 and pb.n_dropped == 0


def test_repeated_measures_components_equal_scipy_one_way_anova():
    rng = np.random.default_rng(11)
    m = [3, 5, 2, 8, 4, 6]
    subj = np.repeat(np.arange(6), m)
    b = rng.normal(20, 5, subj.size)
    a = b + rng.normal(0, 1.5, 6)[subj] + rng.normal(0.3, 1.0, subj.size)
    rm = repeated_measures_loa(a, b, subj)
    groups = [(a - b)[subj == i] for i in range(6)]
    pooled = sum(np.var(g, ddof=1) * (g.size - 1) for g in groups) / (subj.size - 6)
    n, lam = subj.size, (subj.size ** 2 - np.sum(np.square(m))) / (5 * subj.size)
    f = scipy.stats.f_oneway(*groups).statistic  # MS_b / MS_w, computed by scipy
    assert abs(rm.sd_within ** 2 - pooled) < 1e-9
    assert abs(rm.sd_between ** 2 - (f - 1) * pooled / lam) < 1e-9
    assert abs(rm.sd ** 2 - (rm.sd_between ** 2 + pooled)) < 1e-9 and rm.n == n


def test_repeated_measures_intervals_cover_at_about_the_nominal_rate():
    # MOVER (Zou 2013): 400 simulated studies of 10 subjects x 4 strides, between SD 1, within SD 1, bias 0.5
    rng = np.random.default_rng(2)
    subj = np.repeat(np.arange(10), 4)
    true_hi = 0.5 + 1.959963984540054 * np.sqrt(2.0)
    hits_hi = hits_bias = 0
    for _ in range(400):
        d = 0.5 + rng.normal(0, 1, 10)[subj] + rng.normal(0, 1, 40)
        rm = repeated_measures_loa(d, np.zeros(40), subj)
        hits_hi += rm.loa_high_ci[0] <= true_hi <= rm.loa_high_ci[1]
        hits_bias += rm.bias_ci[0] <= 0.5 <= rm.bias_ci[1]
    assert 0.90 <= hits_hi / 400 <= 0.99 and 0.91 <= hits_bias / 400 <= 0.985


def test_repeated_measures_drop_nan_pairs_with_their_labels():
    rm = repeated_measures_loa([1.0, 2.0, np.nan, 4.0, 5.0, 7.0], [1.0, 1.5, 2.0, 3.0, 4.0, 6.5],
                               subject=["p1", "p1", "p1", "p2", "p2", "p2"])
    assert (rm.n, rm.n_dropped, rm.n_subjects) == (5, 1, 2)
    assert rm.ci_method.startswith("bias: t") and "MOVER (Zou 2013)" in rm.ci_method


def test_cmc_equals_its_definition_through_per_frame_and_per_cycle_variances():
    # Ferrari et al. (2010), eq. for the CMC between protocols: numerator = mean over (cycle, frame) of the
    # sample variance across systems, denominator = mean over cycles of the sample variance of all the
    # cycle's values (the same definition computed another way)
    rng = np.random.default_rng(4)
    f = np.linspace(0, 2 * np.pi, 101)
    y = 20 * np.sin(f)[None, None, :] + rng.normal(0, 2, (6, 3, 101)) + np.array([0, 1, -1])[None, :, None]
    ref = np.sqrt(1 - np.var(y, axis=1, ddof=1).mean() / np.var(y.reshape(6, -1), axis=1, ddof=1).mean())
    assert abs(cmc(y) - ref) < 1e-9


# --------------------------------------------------------------------------------------------------------
# CMC of sine waveforms in closed form. DERIVED here, not printed: Røislien et al. (2012, J Biomech 45:2014)
# study offset, amplitude and phase differences between curves and the CMC's breakdown (a negative radicand)
# by stochastic simulation; their text was not available to us, and Ferrari et al. (2010) print CMCs only of
# their own (untabulated) gait data, so neither gives a number to check. Derivation: F frames over one whole
# period, theta_f = 2 pi f / F (f = 0 .. F-1, no repeated end point), F >= 3, so that sum_f sin(theta_f + c)
# = 0 and sum_f sin^2(theta_f + c) = F / 2 for any c. Numerator N and denominator D as in :func:`cmc`.
# (a) Offsets: cycle g, system p: y = c_g + A_g sin(theta_f) + d_p. Across systems at a frame only d_p
#     varies: N = s^2, the sample variance (ddof 1) of the d_p. Cycle g's mean is c_g + mean(d), so
#     sum_p sum_f (y - mean)^2 = P A_g^2 F / 2 + F (P - 1) s^2, and D = F [P mean_g(A_g^2) / 2 + (P - 1) s^2]
#     / (P F - 1); CMC^2 = 1 - (P F - 1) s^2 / {F [P mean(A^2) / 2 + (P - 1) s^2]}, negative (CMC undefined)
#     once s^2 > P F mean(A^2) / [2 (F - 1)]: for two systems, an offset d beyond A sqrt(2 F / (F - 1))
#     (about ROM / sqrt 2 for large F).
# (b) Gain, y1 = A sin(theta_f), y2 = k y1: each deviates from the frame mean by (1 - k) y1 / 2, so
#     N = (1 - k)^2 A^2 / 4, D = (1 + k^2) A^2 F / [2 (2 F - 1)]:
#     CMC^2 = 1 - (2 F - 1)(1 - k)^2 / [2 F (1 + k^2)] (2k / (1 + k^2) for large F; the same for k and 1/k),
#     negative below the root k* = sqrt((2F - 1)^2 - 1) - (2F - 1) of k^2 + 2 (2F - 1) k + 1 = 0 (just below 0).
# (c) Phase, y2 = A sin(theta_f + phi): y1 - y2 = -2 A sin(phi / 2) cos(theta_f + phi / 2), so
#     N = A^2 sin^2(phi / 2), D = A^2 F / (2 F - 1): CMC^2 = 1 - (2 F - 1) sin^2(phi / 2) / F (cos(phi) for
#     large F), negative beyond phi* = 2 arcsin(sqrt(F / (2 F - 1))) (just above 90 degrees).
# --------------------------------------------------------------------------------------------------------
def _sine_frames(F):
    return 2 * np.pi * np.arange(F) / F


def test_cmc_of_offset_sines_equals_the_closed_form_and_breaks_down_past_it():
    F, amp, base = 60, np.array([20.0, 25.0, 30.0]), np.array([5.0, -3.0, 40.0])  # G = 3 cycles
    m2 = np.mean(amp ** 2)

    def curves(d):  # (G, P, F)
        d = np.asarray(d, float)
        return base[:, None, None] + amp[:, None, None] * np.sin(_sine_frames(F)) + d[None, :, None]

    for d in ([0.0, 4.0], [0.0, 15.0], [-6.0, 2.0, 11.0]):
        P, s2 = len(d), np.var(d, ddof=1)
        exact = np.sqrt(1 - (P * F - 1) * s2 / (F * (P * m2 / 2 + (P - 1) * s2)))
        assert abs(cmc(curves(d)) - exact) < 1e-9
    limit = np.sqrt(2 * F * m2 / (F - 1))  # two systems, offset d: s^2 = d^2 / 2
    assert 0 < cmc(curves([0.0, limit * (1 - 1e-6)])) < 0.01
    assert np.isnan(cmc(curves([0.0, limit * (1 + 1e-6)])))


def test_cmc_of_scaled_sines_equals_the_closed_form_and_breaks_down_past_it():
    F, amp = 40, 20.0
    y1 = amp * np.sin(_sine_frames(F))
    for k in (0.9, 0.5, 2.0, 0.0):
        exact = np.sqrt(1 - (2 * F - 1) * (1 - k) ** 2 / (2 * F * (1 + k ** 2)))
        assert abs(cmc(np.stack([y1, k * y1])[None]) - exact) < 1e-9
    k_star = np.sqrt((2 * F - 1) ** 2 - 1) - (2 * F - 1)
    assert -0.01 < k_star < 0
    assert cmc(np.stack([y1, k_star * (1 - 1e-3) * y1])[None]) > 0
    assert np.isnan(cmc(np.stack([y1, k_star * (1 + 1e-3) * y1])[None]))


def test_cmc_of_phase_shifted_sines_equals_the_closed_form_and_breaks_down_past_it():
    F, amp = 101, 30.0
    theta = _sine_frames(F)
    for phi in np.radians([5.0, 30.0, 60.0, 89.0]):
        exact = np.sqrt(1 - (2 * F - 1) * np.sin(phi / 2) ** 2 / F)
        assert abs(cmc(np.stack([amp * np.sin(theta), amp * np.sin(theta + phi)])[None]) - exact) < 1e-9
    phi_star = 2 * np.arcsin(np.sqrt(F / (2 * F - 1)))
    assert np.pi / 2 < phi_star < np.radians(91)
    for factor, defined in ((1 - 1e-6, True), (1 + 1e-6, False)):
        value = cmc(np.stack([amp * np.sin(theta), amp * np.sin(theta + factor * phi_star)])[None])
        assert (not np.isnan(value)) == defined
