r"""Agreement statistics between two measurement systems (IMU against optical), plain functions over arrays.

What an IMU-versus-optical validation paper reports beside the RMSE:

- :func:`bland_altman`: bias and 95 % limits of agreement with their
  confidence intervals (Bland & Altman 1986, Lancet 327:307; 1999, Stat
  Methods Med Res 8:135);
- :func:`repeated_measures_loa`: the limits for several observations per
  subject, where the true value varies (Bland & Altman 2007, J Biopharm Stat
  17:571), so that thousands of correlated samples of a few subjects are not
  treated as independent;
- :func:`proportional_bias`: the regression of the difference on the mean;
- :func:`icc`: intraclass correlation, the four two-way forms of McGraw &
  Wong (1996, Psychol Methods 1:30), named in the result (``"A,1"``: absolute
  agreement, single measure);
- :func:`cmc`: the coefficient of multiple correlation between the waveforms
  of several systems (Ferrari, Cutti & Cappello 2010, Gait Posture 31:540).

Angles in degrees where they are angles; every function works in the input's
units. NaN is handled explicitly: a pair (or an ICC row) with a NaN on either
side is dropped and the number dropped is a field of the result
(``n_dropped``); infinite values are refused. :func:`cmc` refuses NaN (a
waveform with a gap is not a waveform of the cycle).

Examples
--------
The peak expiratory flow rates of Bland & Altman (1986), Wright against mini
Wright meter (l/min), first measurements of 17 subjects:

>>> import numpy as np
>>> from gaitwatch_lib.validation.agreement import bland_altman
>>> wright = [494, 395, 516, 434, 476, 557, 413, 442, 650, 433, 417, 656, 267, 478, 178, 423, 427]
>>> mini = [512, 430, 520, 428, 500, 600, 364, 380, 658, 445, 432, 626, 260, 477, 259, 350, 451]
>>> ba = bland_altman(wright, mini)
>>> print(round(ba.bias, 1), round(ba.sd, 1))
-2.1 38.8
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.stats

from gaitwatch_lib import _checks


def _paired(a, b, name_a: str = "a", name_b: str = "b", *extra):
    """Flat float arrays of the pairs both measured: NaN pairs dropped (their count returned), inf refused."""
    a = np.asarray(a, dtype=float).ravel()
    b = np.asarray(b, dtype=float).ravel()
    _checks.same_length(**{name_a: a, name_b: b})
    for name, v in ((name_a, a), (name_b, b)):
        if np.any(np.isinf(v)):
            raise ValueError(f"{name}: {int(np.sum(np.isinf(v)))} value(s) are infinite; only finite values "
                             "or NaN (a pair not measured, dropped) are allowed")
    keep = ~(np.isnan(a) | np.isnan(b))
    dropped = int(a.size - keep.sum())
    a, b = a[keep], b[keep]
    if a.size < 3:
        raise ValueError(f"{name_a}, {name_b}: {a.size} pair(s) without NaN ({dropped} dropped); "
                         "at least 3 are needed")
    return a, b, dropped, keep


def _confidence(confidence: float) -> float:
    c = float(confidence)
    if not 0.0 < c < 1.0:
        raise ValueError(f"confidence={confidence!r}: must be between 0 and 1 (e.g. 0.95)")
    return c


@dataclass(frozen=True)
class BlandAltman:
    """Bias and limits of agreement of ``a - b`` with their confidence intervals (units of the input)."""

    n: int  #: pairs used (repeated measures: observations, all subjects)
    bias: float  #: mean difference a - b
    sd: float  #: SD of the differences (repeated measures: the total SD, between + within subjects)
    loa_low: float  #: bias - z sd
    loa_high: float  #: bias + z sd
    bias_ci: tuple  #: (low, high) at ``confidence``
    loa_low_ci: tuple  #: (low, high)
    loa_high_ci: tuple  #: (low, high)
    method: str  #: "independent pairs" or "repeated measures (Bland & Altman 2007)"
    n_subjects: int = 0  #: independent pairs: n; repeated measures: subjects
    n_dropped: int = 0  #: pairs dropped because a or b was NaN
    ci_method: str = ""  #: how the intervals were made
    sd_between: float = float("nan")  #: repeated measures: SD of the subjects' true mean differences
    sd_within: float = float("nan")  #: repeated measures: SD of a difference about its subject's mean
    confidence: float = 0.95  #: level of the intervals
    coverage: float = 0.95  #: share of differences the limits are to contain

    def as_dict(self) -> dict:
        return {"n": self.n, "n_subjects": self.n_subjects, "n_dropped": self.n_dropped, "bias": self.bias,
                "sd": self.sd, "loa_low": self.loa_low, "loa_high": self.loa_high,
                "bias_ci_low": self.bias_ci[0], "bias_ci_high": self.bias_ci[1],
                "loa_low_ci_low": self.loa_low_ci[0], "loa_low_ci_high": self.loa_low_ci[1],
                "loa_high_ci_low": self.loa_high_ci[0], "loa_high_ci_high": self.loa_high_ci[1],
                "sd_between": self.sd_between, "sd_within": self.sd_within, "confidence": self.confidence,
                "coverage": self.coverage, "method": self.method, "ci_method": self.ci_method}


def bland_altman(a, b, confidence: float = 0.95, coverage: float = 0.95) -> BlandAltman:
    r"""Bias and limits of agreement of two systems measuring the same quantity on independent pairs.

    Parameters
    ----------
    a, b : array_like, shape (n,)
        Paired measurements in one unit (e.g. GaitWatch and Qualisys pitch,
        deg). A pair with NaN on either side is dropped (counted in
        ``n_dropped``); infinite values are refused; at least 3 pairs remain.
    confidence : float, default 0.95
        Level of the confidence intervals, in (0, 1).
    coverage : float, default 0.95
        Share of differences the limits of agreement should contain, in
        (0, 1) (z = 1.96 for 0.95).

    Returns
    -------
    BlandAltman
        ``method`` "independent pairs"; ``n_subjects`` equals ``n``.

    Notes
    -----
    With :math:`d_i = a_i - b_i`, :math:`\bar d` and :math:`s` their mean and SD,
    :math:`z` the normal quantile of ``coverage`` and :math:`t` Student's of
    ``confidence`` with :math:`n - 1` degrees of freedom (Bland & Altman 1986,
    1999 section 2.2):

    .. math:: \mathrm{LoA} = \bar d \pm z s, \quad
              \mathrm{SE}(\bar d) = s/\sqrt n, \quad
              \mathrm{SE}(\mathrm{LoA}) \approx s \sqrt{3/n}

    and each interval is the estimate :math:`\pm t\,\mathrm{SE}` (Bland &
    Altman's approximation; ``ci_method`` says so). Samples of a time series
    are not independent: use :func:`repeated_measures_loa` with one
    "subject" per trial or subject, or thin the samples.

    Examples
    --------
    >>> ba = bland_altman([1.0, 2.0, 3.0, 4.0], [1.5, 2.0, 3.5, 4.0])
    >>> print(ba.bias, round(ba.loa_high, 3), ba.n)
    -0.25 0.316 4
    """
    a, b, dropped, _ = _paired(a, b)
    c, z = _confidence(confidence), scipy.stats.norm.ppf(0.5 + 0.5 * _confidence(coverage))
    d = a - b
    n = d.size
    bias, sd = float(d.mean()), float(d.std(ddof=1))
    t = scipy.stats.t.ppf(0.5 + 0.5 * c, n - 1)
    se_b, se_l = sd / np.sqrt(n), sd * np.sqrt(3.0 / n)
    lo, hi = bias - z * sd, bias + z * sd
    return BlandAltman(n, bias, sd, lo, hi, (bias - t * se_b, bias + t * se_b), (lo - t * se_l, lo + t * se_l),
                       (hi - t * se_l, hi + t * se_l), "independent pairs", n, dropped,
                       "t intervals, SE(bias) = s/sqrt(n), SE(limit) = s sqrt(3/n) (Bland & Altman 1999, 2.2)",
                       confidence=c, coverage=float(coverage))


def repeated_measures_loa(a, b, subject, confidence: float = 0.95, coverage: float = 0.95) -> BlandAltman:
    r"""Limits of agreement with several observations per subject whose true value varies (Bland & Altman 2007).

    Parameters
    ----------
    a, b : array_like, shape (n,)
        Paired measurements in one unit (e.g. peak knee flexion of each
        stride, deg). A pair with NaN on either side is dropped (counted in
        ``n_dropped``); infinite values are refused.
    subject : array_like, shape (n,)
        Subject (or trial) label of each pair, any sortable type; at least 2
        subjects remain after the NaN pairs are dropped.
    confidence : float, default 0.95
        Level of the confidence intervals, in (0, 1).
    coverage : float, default 0.95
        Share of differences the limits should contain, in (0, 1).

    Returns
    -------
    BlandAltman
        ``sd`` the total SD of one difference, ``sd_between`` and
        ``sd_within`` its two components, ``n_subjects`` the subjects,
        ``method`` "repeated measures (Bland & Altman 2007)".

    Notes
    -----
    A one-way analysis of variance of the differences :math:`d_{ij}` by
    subject (:math:`m_i` observations of subject :math:`i`, :math:`N = \sum m_i`,
    :math:`k` subjects) gives the between- and within-subject mean squares
    :math:`MS_b` (:math:`k - 1` degrees of freedom) and :math:`MS_w`
    (:math:`N - k`). With

    .. math:: \lambda = \frac{N^2 - \sum m_i^2}{(k - 1) N}, \quad
              \sigma^2_b = \max\left(0, \frac{MS_b - MS_w}{\lambda}\right), \quad
              \sigma^2_d = \sigma^2_b + MS_w

    the limits are :math:`\bar d \pm z\,\sigma_d`, :math:`\bar d` the mean of
    all differences (Bland & Altman 2007, section 3). With one observation per
    subject this is :func:`bland_altman`'s SD.

    Intervals (``ci_method``): the bias :math:`\bar d \pm t_{k-1}\,\mathrm{SE}`
    with :math:`\mathrm{SE}^2 = \sigma^2_b \sum m_i^2 / N^2 + MS_w / N` (the
    variance of the weighted mean under the one-way random-effects model).
    :math:`\sigma^2_d = MS_b/\lambda + (1 - 1/\lambda) MS_w` is a sum of two
    scaled chi-square mean squares; its interval is the MOVER of Zou (2013,
    Stat Methods Med Res 22:630), with :math:`c_1 = 1/\lambda`,
    :math:`c_2 = 1 - 1/\lambda`, :math:`\nu_1 = k - 1`, :math:`\nu_2 = N - k`:

    .. math:: L = \hat\sigma^2_d - \sqrt{\textstyle\sum_j c_j^2 MS_j^2 (1 - \nu_j/\chi^2_{1-\alpha/2,\nu_j})^2},
              \quad
              U = \hat\sigma^2_d + \sqrt{\textstyle\sum_j c_j^2 MS_j^2 (\nu_j/\chi^2_{\alpha/2,\nu_j} - 1)^2}

    (when :math:`MS_b < MS_w`, :math:`\sigma^2_b` is 0 and the interval is
    the chi-square one of :math:`MS_w`). The limits' intervals combine those
    of :math:`\mu` (:math:`l_\mu, u_\mu`) and :math:`\sigma_d`
    (:math:`l_\sigma = \sqrt L, u_\sigma = \sqrt U`) by MOVER again: for the
    upper limit :math:`\hat\mu + z\hat\sigma_d`,

    .. math:: \left(\mathrm{LoA} - \sqrt{(\hat\mu - l_\mu)^2 + z^2(\hat\sigma_d - l_\sigma)^2},\;
              \mathrm{LoA} + \sqrt{(u_\mu - \hat\mu)^2 + z^2(u_\sigma - \hat\sigma_d)^2}\right)

    and for the lower one the :math:`\sigma` terms exchanged. They are
    approximate (about the nominal coverage in simulation; see the tests).

    Examples
    --------
    >>> a = [1.0, 1.2, 0.9, 2.0, 2.3, 2.1, 0.1, 0.0, 0.3]
    >>> rm = repeated_measures_loa(a, [0.0] * 9, subject=[1, 1, 1, 2, 2, 2, 3, 3, 3])
    >>> print(round(rm.bias, 3), round(rm.sd, 3), rm.n_subjects)
    1.1 1.009 3
    """
    s = np.asarray(subject).ravel()
    n_in = np.asarray(a).size
    if s.size != n_in:
        raise ValueError(f"subject: {s.size} labels for {n_in} pairs; one label per pair is needed")
    a, b, dropped, keep = _paired(a, b)
    s = s[keep]
    c, zc = _confidence(confidence), _confidence(coverage)
    z = scipy.stats.norm.ppf(0.5 + 0.5 * zc)
    d = a - b
    labels, idx, m = np.unique(s, return_inverse=True, return_counts=True)
    k, n = labels.size, d.size
    if k < 2:
        raise ValueError(f"subject: {k} subject(s); at least 2 are needed (else use bland_altman)")
    means = np.bincount(idx, weights=d) / m
    grand = float(d.mean())
    ss_b = float(np.sum(m * (means - grand) ** 2))
    ss_w = float(np.sum((d - means[idx]) ** 2))
    ms_b = ss_b / (k - 1)
    ms_w = ss_w / (n - k) if n > k else 0.0
    lam = float((n ** 2 - np.sum(m ** 2)) / ((k - 1) * n))
    var_b = max(0.0, (ms_b - ms_w) / lam)
    var_d = var_b + ms_w
    sd = float(np.sqrt(var_d))
    alpha = 1.0 - c
    t = scipy.stats.t.ppf(1.0 - alpha / 2, k - 1)
    se_b = float(np.sqrt(var_b * np.sum(m.astype(float) ** 2) / n ** 2 + ms_w / n))
    chi2 = scipy.stats.chi2.ppf
    if var_b > 0:
        terms = [(1.0 / lam, ms_b, k - 1), (1.0 - 1.0 / lam, ms_w, n - k)]
    else:
        terms = [(1.0, ms_w, n - k)]
    lo2 = sum((cj * msj * (1.0 - nu / chi2(1.0 - alpha / 2, nu))) ** 2 for cj, msj, nu in terms if nu > 0)
    hi2 = sum((cj * msj * (nu / chi2(alpha / 2, nu) - 1.0)) ** 2 for cj, msj, nu in terms if nu > 0)
    l_sd, u_sd = np.sqrt(max(0.0, var_d - np.sqrt(lo2))), np.sqrt(var_d + np.sqrt(hi2))
    l_mu, u_mu = grand - t * se_b, grand + t * se_b
    lo, hi = grand - z * sd, grand + z * sd
    lo_ci = (lo - np.hypot(grand - l_mu, z * (u_sd - sd)), lo + np.hypot(u_mu - grand, z * (sd - l_sd)))
    hi_ci = (hi - np.hypot(grand - l_mu, z * (sd - l_sd)), hi + np.hypot(u_mu - grand, z * (u_sd - sd)))
    return BlandAltman(n, grand, sd, lo, hi, (l_mu, u_mu), tuple(map(float, lo_ci)), tuple(map(float, hi_ci)),
                       "repeated measures (Bland & Altman 2007)", k, dropped,
                       "bias: t with k-1 df on the random-effects SE; SD and limits: MOVER (Zou 2013)",
                       float(np.sqrt(var_b)), float(np.sqrt(ms_w)), c, zc)


@dataclass(frozen=True)
class ProportionalBias:
    """The least-squares line ``d = intercept + slope * mean`` of the differences on the means."""

    slope: float  #: change of the difference per unit of the mean (dimensionless)
    intercept: float  #: difference at mean 0 (unit of the input)
    slope_ci: tuple  #: (low, high) at ``confidence``
    p_value: float  #: of slope = 0 (two-sided t test; independent pairs assumed)
    intercept_ci: tuple = (float("nan"), float("nan"))  #: (low, high)
    n: int = 0  #: pairs used
    n_dropped: int = 0  #: pairs dropped because a or b was NaN
    residual_sd: float = float("nan")  #: SD of the differences about the line (n - 2 degrees of freedom)


def proportional_bias(a, b, confidence: float = 0.95) -> ProportionalBias:
    r"""Does the difference ``a - b`` grow with the size of the measurement? (Bland & Altman 1999, section 3.2)

    Parameters
    ----------
    a, b : array_like, shape (n,)
        Paired measurements in one unit; NaN pairs dropped (``n_dropped``),
        infinite values refused; at least 3 pairs.
    confidence : float, default 0.95
        Level of the slope's and intercept's intervals, in (0, 1).

    Returns
    -------
    ProportionalBias

    Notes
    -----
    Ordinary least squares of :math:`d_i = a_i - b_i` on :math:`x_i = (a_i + b_i)/2`:

    .. math:: \hat\beta = \frac{\sum (x_i - \bar x)(d_i - \bar d)}{\sum (x_i - \bar x)^2}, \quad
              \mathrm{SE}(\hat\beta) = \frac{s_r}{\sqrt{\sum (x_i - \bar x)^2}}, \quad
              s_r^2 = \frac{\sum (d_i - \hat\alpha - \hat\beta x_i)^2}{n - 2}

    intervals :math:`\pm t_{n-2}\,\mathrm{SE}`, the p value of
    :math:`\hat\beta/\mathrm{SE}` on :math:`n - 2` degrees of freedom. A slope
    different from zero is proportional bias (e.g. an IMU that underestimates
    large angles); Bland & Altman (1999) then model the limits as lines too.
    Like :func:`bland_altman`, it assumes independent pairs.

    Examples
    --------
    >>> from gaitwatch_lib.validation.agreement import proportional_bias
    >>> truth = np.linspace(-30.0, 30.0, 61)
    >>> print(round(proportional_bias(0.9 * truth, truth).slope, 4))  # 10 % too small
    -0.1053
    """
    a, b, dropped, _ = _paired(a, b)
    c = _confidence(confidence)
    x, d = 0.5 * (a + b), a - b
    res = scipy.stats.linregress(x, d)
    n = a.size
    t = scipy.stats.t.ppf(0.5 + 0.5 * c, n - 2)
    resid = d - res.intercept - res.slope * x
    return ProportionalBias(float(res.slope), float(res.intercept),
                            (float(res.slope - t * res.stderr), float(res.slope + t * res.stderr)),
                            float(res.pvalue),
                            (float(res.intercept - t * res.intercept_stderr),
                             float(res.intercept + t * res.intercept_stderr)),
                            n, dropped, float(np.sqrt(np.sum(resid ** 2) / (n - 2))))


@dataclass(frozen=True)
class ICC:
    """An intraclass correlation of McGraw & Wong (1996), its form named, with its F-based interval."""

    value: float
    form: str  #: "A,1", "C,1", "A,k" or "C,k"
    description: str  #: e.g. "two-way, absolute agreement, single measure"
    n_subjects: int  #: rows used
    k_raters: int  #: columns
    ci: tuple = (float("nan"), float("nan"))  #: (low, high) at ``confidence`` (McGraw & Wong 1996, table 7)
    confidence: float = 0.95
    f_value: float = float("nan")  #: MS_R / MS_E, the test of ICC = 0
    df1: float = float("nan")  #: n - 1
    df2: float = float("nan")  #: (n - 1)(k - 1)
    p_value: float = float("nan")  #: of ICC = 0 (one-sided F test)
    n_dropped: int = 0  #: rows dropped because one of their ratings was NaN


_ICC_FORMS = {"A,1": "two-way, absolute agreement, single measure",
              "C,1": "two-way, consistency, single measure",
              "A,k": "two-way, absolute agreement, mean of k measures",
              "C,k": "two-way, consistency, mean of k measures"}


def icc(ratings, form: str = "A,1", confidence: float = 0.95) -> ICC:
    r"""Intraclass correlation of a subjects x raters table (e.g. trials x systems), McGraw & Wong (1996).

    Parameters
    ----------
    ratings : array_like, shape (n, k)
        One row per subject (or sample, cycle), one column per rater
        (system), in one unit. A row with a NaN is dropped (``n_dropped``);
        infinite values are refused; n >= 2 rows remain, k >= 2.
    form : {"A,1", "C,1", "A,k", "C,k"}, default "A,1"
        ``A``: absolute agreement (a constant offset between systems lowers
        it), ``C``: consistency (it does not); ``1``: single measures, ``k``:
        the mean of the k. ``A,1`` equals Shrout & Fleiss' ICC(2,1), ``C,1``
        their ICC(3,1), ``A,k`` ICC(2,k), ``C,k`` ICC(3,k).
    confidence : float, default 0.95
        Level of the interval, in (0, 1).

    Returns
    -------
    ICC

    Notes
    -----
    From the two-way analysis of variance without replication (mean squares
    of rows :math:`MS_R`, columns :math:`MS_C`, error :math:`MS_E`):

    .. math:: \mathrm{ICC}(A,1) = \frac{MS_R - MS_E}{MS_R + (k-1) MS_E + \frac{k}{n}(MS_C - MS_E)}, \quad
              \mathrm{ICC}(C,1) = \frac{MS_R - MS_E}{MS_R + (k-1) MS_E}

    .. math:: \mathrm{ICC}(A,k) = \frac{MS_R - MS_E}{MS_R + \frac{MS_C - MS_E}{n}}, \quad
              \mathrm{ICC}(C,k) = \frac{MS_R - MS_E}{MS_R}

    Intervals of McGraw & Wong (1996, table 7), :math:`F_{obs} = MS_R/MS_E`,
    :math:`F_{q}(\nu_1, \nu_2)` the :math:`q` quantile of the F
    distribution, :math:`q = 1 - \alpha/2`. Consistency:
    :math:`F_L = F_{obs}/F_q(n-1, (n-1)(k-1))`,
    :math:`F_U = F_{obs}\,F_q((n-1)(k-1), n-1)`, then
    :math:`(F_L - 1)/(F_L + k - 1)`, :math:`(F_U - 1)/(F_U + k - 1)` for
    C,1 and :math:`1 - 1/F_L`, :math:`1 - 1/F_U` for C,k. Absolute
    agreement, with :math:`\hat\rho` = ICC(A,1),
    :math:`a = k\hat\rho/[n(1-\hat\rho)]`,
    :math:`b = 1 + k\hat\rho(n-1)/[n(1-\hat\rho)]` and Satterthwaite's

    .. math:: \nu = \frac{(a\,MS_C + b\,MS_E)^2}{\frac{(a\,MS_C)^2}{k-1} + \frac{(b\,MS_E)^2}{(n-1)(k-1)}},
              \quad F_* = F_q(n-1, \nu), \quad F^* = F_q(\nu, n-1):

    .. math:: A,1:\ \left(\frac{n(MS_R - F_* MS_E)}{F_*[k MS_C + (kn-k-n) MS_E] + n MS_R},\;
                     \frac{n(F^* MS_R - MS_E)}{k MS_C + (kn-k-n) MS_E + n F^* MS_R}\right)

    .. math:: A,k:\ \left(\frac{n(MS_R - F_* MS_E)}{F_*(MS_C - MS_E) + n MS_R},\;
                     \frac{n(F^* MS_R - MS_E)}{MS_C - MS_E + n F^* MS_R}\right)

    Examples
    --------
    >>> r = icc([[9, 2, 5, 8], [6, 1, 3, 2], [8, 4, 6, 8], [7, 1, 2, 6], [10, 5, 6, 9], [6, 2, 4, 7]], "C,1")
    >>> print(round(r.value, 2), r.description)
    0.71 two-way, consistency, single measure
    """
    if form not in _ICC_FORMS:
        raise ValueError(f"form={form!r}: must be one of {list(_ICC_FORMS)}")
    c = _confidence(confidence)
    x = np.asarray(ratings, dtype=float)
    if x.ndim != 2 or x.shape[1] < 2:
        raise ValueError(f"ratings: shape {x.shape}; expected (n subjects, k raters) with n, k >= 2")
    if np.any(np.isinf(x)):
        raise ValueError(f"ratings: {int(np.sum(np.isinf(x)))} value(s) are infinite; only finite values or "
                         "NaN (the row is dropped) are allowed")
    keep = ~np.any(np.isnan(x), axis=1)
    dropped = int(x.shape[0] - keep.sum())
    x = x[keep]
    if x.shape[0] < 2:
        raise ValueError(f"ratings: {x.shape[0]} row(s) without NaN ({dropped} dropped); at least 2 are needed")
    n, k = x.shape
    g = x.mean()
    ms_r = k * np.sum((x.mean(axis=1) - g) ** 2) / (n - 1)
    ms_c = n * np.sum((x.mean(axis=0) - g) ** 2) / (k - 1)
    ss_e = np.sum((x - x.mean(axis=1, keepdims=True) - x.mean(axis=0, keepdims=True) + g) ** 2)
    df1, df2 = n - 1, (n - 1) * (k - 1)
    ms_e = ss_e / df2
    rho_a1 = (ms_r - ms_e) / (ms_r + (k - 1) * ms_e + k / n * (ms_c - ms_e))
    if form == "A,1":
        v = rho_a1
    elif form == "C,1":
        v = (ms_r - ms_e) / (ms_r + (k - 1) * ms_e)
    elif form == "A,k":
        v = (ms_r - ms_e) / (ms_r + (ms_c - ms_e) / n)
    else:
        v = (ms_r - ms_e) / ms_r
    q = 0.5 + 0.5 * c
    fq = scipy.stats.f.ppf
    with np.errstate(divide="ignore", invalid="ignore"):
        f_obs = ms_r / ms_e
        if form[0] == "C":
            f_l, f_u = f_obs / fq(q, df1, df2), f_obs * fq(q, df2, df1)
            ci = ((f_l - 1) / (f_l + k - 1), (f_u - 1) / (f_u + k - 1)) if form == "C,1" else \
                (1 - 1 / f_l, 1 - 1 / f_u)
        else:
            a_ = k * rho_a1 / (n * (1 - rho_a1))
            b_ = 1 + k * rho_a1 * (n - 1) / (n * (1 - rho_a1))
            nu = (a_ * ms_c + b_ * ms_e) ** 2 / ((a_ * ms_c) ** 2 / (k - 1) + (b_ * ms_e) ** 2 / df2)
            f_lo, f_hi = fq(q, df1, nu), fq(q, nu, df1)
            if form == "A,1":
                w = k * ms_c + (k * n - k - n) * ms_e
                ci = (n * (ms_r - f_lo * ms_e) / (f_lo * w + n * ms_r), n * (f_hi * ms_r - ms_e) / (w + n * f_hi * ms_r))
            else:
                w = ms_c - ms_e
                ci = (n * (ms_r - f_lo * ms_e) / (f_lo * w + n * ms_r), n * (f_hi * ms_r - ms_e) / (w + n * f_hi * ms_r))
        p = scipy.stats.f.sf(f_obs, df1, df2)
    return ICC(float(v), form, _ICC_FORMS[form], n, k, (float(ci[0]), float(ci[1])), c, float(f_obs), df1, df2,
               float(p), dropped)


def cmc(curves) -> float:
    r"""Coefficient of multiple correlation between the waveforms of several systems (Ferrari et al. 2010).

    Parameters
    ----------
    curves : array_like, shape (G, P, F)
        G gait cycles (or trials), P systems (protocols), F frames (e.g. 101
        points of the cycle normalised to 0-100 %); finite; P >= 2, F >= 2.

    Returns
    -------
    float
        CMC in [0, 1]: 1 for identical waveforms; NaN when the systems
        disagree more than the waveforms vary (Ferrari et al. call it
        undefined: the square root of a negative number).

    Notes
    -----
    With :math:`\bar Y_{gf}` the mean over systems at frame :math:`f` of
    cycle :math:`g` and :math:`\bar Y_g` the mean of cycle :math:`g`:

    .. math:: \mathrm{CMC} = \sqrt{1 - \frac{\sum_g\sum_p\sum_f (Y_{gpf} - \bar Y_{gf})^2 / [G F (P - 1)]}
                                          {\sum_g\sum_p\sum_f (Y_{gpf} - \bar Y_g)^2 / [G (P F - 1)]}}

    An offset between the systems lowers the CMC (it enters the numerator):
    remove it first when only the waveform's shape is compared.

    Examples
    --------
    >>> from gaitwatch_lib.validation.agreement import cmc
    >>> f = np.linspace(0, 2 * np.pi, 101)
    >>> one = np.stack([30 * np.sin(f), 30 * np.sin(f)])[None]      # two identical systems
    >>> print(cmc(one))
    1.0
    """
    y = np.asarray(curves, dtype=float)
    if y.ndim != 3 or y.shape[1] < 2 or y.shape[2] < 2:
        raise ValueError(f"curves: shape {y.shape}; expected (G cycles, P >= 2 systems, F >= 2 frames)")
    if not np.all(np.isfinite(y)):
        raise ValueError(f"curves: {int(np.sum(~np.isfinite(y)))} value(s) are NaN or infinite")
    G, P, F = y.shape
    num = np.sum((y - y.mean(axis=1, keepdims=True)) ** 2) / (G * F * (P - 1))
    den = np.sum((y - y.mean(axis=(1, 2), keepdims=True)) ** 2) / (G * (P * F - 1))
    if den == 0:
        return 1.0 if num == 0 else float("nan")
    r = 1.0 - num / den
    return float(np.sqrt(r)) if r >= 0 else float("nan")
