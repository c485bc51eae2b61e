"""The nine-parameter ellipsoid fit after Camps et al. (2009) (manual eq. 3.2-3.6), with standard errors.

:func:`fit_ellipsoid`: ``v = S m + b`` with ``S`` symmetric, solved by
Levenberg-Marquardt from an algebraic initial guess
(:func:`algebraic_ellipsoid`, :func:`algebraic_sphere`); for a unit turned
by hand the rigid-body acceleration is modelled too
(:func:`rigid_body_matrices`). Every fit reports the standard errors of its
offsets. The calibrations of the trunk's sensors that use it are in
:mod:`gaitwatch_lib.calibration.trunk`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.optimize

from gaitwatch_lib import _checks
from gaitwatch_lib.conventions import STANDARD_GRAVITY_MS2
from gaitwatch_lib.device.profile import EllipsoidCal
from gaitwatch_lib.errors import CalibrationError

#: Parameters of the ellipsoid model: 3 scales, 3 non-orthogonality terms, 3 offsets.
ELLIPSOID_N_PARAMS = 9


@dataclass(frozen=True, eq=False)
class EllipsoidFit:
    """Result of :func:`fit_ellipsoid`.

    Attributes
    ----------
    S : ndarray, shape (3, 3)
        Symmetric scale / non-orthogonality matrix, counts per reference
        unit (eq. 3.2).
    b : ndarray, shape (3,)
        Offset (centre of the ellipsoid), counts.
    radius : float
        Reference magnitude ``|m|`` (1 g, or the local field in Gauss).
    S0, b0 : ndarray
        The algebraic initial guess.
    residual_rms : float
        RMS of ``|S^-1 (v - b)| - radius`` over the points, reference units.
    residual_max : float
        Largest absolute value of the same.
    n_points : int
    nfev : int
    success : bool
    message : str
    b_se : ndarray, shape (3,)
        Standard error of ``b`` (counts) from the Jacobian at the solution
        (see :func:`fit_ellipsoid`, ``se_lags``): how well the points
        determine the centre (large when the orientations leave out a
        hemisphere, or when the noise is slow).
    lever_arm_m : ndarray, shape (3,), or None
        Fitted position of the sensor relative to the centre of rotation
        (metres, in the axes of ``S^-1 (v - b)``) when the fit modelled the
        rigid-body acceleration (``rigid_body``); None otherwise.
    lever_arm_se_m : ndarray, shape (3,), or None
        Its standard error, metres.
    """

    S: np.ndarray
    b: np.ndarray
    radius: float
    S0: np.ndarray
    b0: np.ndarray
    residual_rms: float
    residual_max: float
    n_points: int
    nfev: int
    success: bool
    message: str
    b_se: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    lever_arm_m: np.ndarray | None = None
    lever_arm_se_m: np.ndarray | None = None

    def as_cal(self) -> EllipsoidCal:
        """The profile's :class:`~gaitwatch_lib.device.profile.EllipsoidCal`."""
        return EllipsoidCal(tuple(tuple(float(v) for v in row) for row in self.S), tuple(float(v) for v in self.b))


def _sym(p6) -> np.ndarray:
    sxx, syy, szz, sxy, sxz, syz = p6
    return np.array([[sxx, sxy, sxz], [sxy, syy, syz], [sxz, syz, szz]])


def algebraic_ellipsoid(points) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Linear least-squares ellipsoid through 3-D points (the initial guess).

    Parameters
    ----------
    points : array_like, shape (n, 3), n >= 9

    Returns
    -------
    M : ndarray (3, 3)
        Symmetric positive definite shape matrix, ``(v - c)^T M (v - c) = 1``.
    c : ndarray (3,)
        Centre.
    singular_values : ndarray (9,)
        Of the (normalised) design matrix; a small last one means the points
        do not determine an ellipsoid (too few distinct orientations, or all
        in one plane).

    Raises
    ------
    CalibrationError
        If the quadric through the points is not an ellipsoid.

    Notes
    -----
    With the points centred on their mean and scaled by their spread, solve
    ``[x^2, y^2, z^2, 2xy, 2xz, 2yz, 2x, 2y, 2z] p = 1`` in the least-squares
    sense; then ``A = [[p0, p3, p4], [p3, p1, p5], [p4, p5, p2]]``,
    ``c = -A^-1 p[6:9]`` and ``M = A / (1 + c^T A c)``.
    """
    v = np.asarray(points, dtype=float)
    mu = v.mean(axis=0)
    sc = float(np.sqrt(np.mean(np.sum((v - mu) ** 2, axis=1)))) or 1.0
    w = (v - mu) / sc
    x, y, z = w.T
    D = np.stack([x * x, y * y, z * z, 2 * x * y, 2 * x * z, 2 * y * z, 2 * x, 2 * y, 2 * z], axis=1)
    sv = np.linalg.svd(D, compute_uv=False)
    p, *_ = np.linalg.lstsq(D, np.ones(len(w)), rcond=None)
    A = _sym([p[0], p[1], p[2], p[3], p[4], p[5]])
    try:
        c = -np.linalg.solve(A, p[6:9])
    except np.linalg.LinAlgError:
        raise CalibrationError("the points do not determine an ellipsoid (singular quadric)") from None
    den = 1.0 + c @ A @ c
    M = A / den
    ev = np.linalg.eigvalsh(M)
    if not np.all(ev > 0):
        raise CalibrationError(
            f"the quadric through the points is not an ellipsoid (eigenvalues {np.round(ev, 4).tolist()}); "
            "the positions do not cover enough orientations")
    # back to the original units
    return M / sc ** 2, mu + sc * c, sv / sv[0]


def algebraic_sphere(points) -> tuple[np.ndarray, float]:
    """Linear least-squares sphere through 3-D points: centre (3,) and radius.

    Notes
    -----
    Solves ``|v|^2 = 2 c . v + (r^2 - |c|^2)`` for ``c`` and the constant.
    """
    v = np.asarray(points, dtype=float)
    mu = v.mean(axis=0)
    w = v - mu
    A = np.c_[2 * w, np.ones(len(w))]
    sol, *_ = np.linalg.lstsq(A, np.sum(w * w, axis=1), rcond=None)
    c = sol[:3]
    r2 = sol[3] + c @ c
    if not r2 > 0:
        raise CalibrationError("the points do not determine a sphere (too few distinct orientations)")
    return mu + c, float(np.sqrt(r2))


def _sqrt_spd(M) -> np.ndarray:
    ev, V = np.linalg.eigh(M)
    return (V * np.sqrt(ev)) @ V.T


def skew_matrices(w) -> np.ndarray:
    """Cross-product matrices: ``skew_matrices(w)[i] @ r == np.cross(w[i], r)``.

    Parameters
    ----------
    w : array_like, shape (n, 3)

    Returns
    -------
    ndarray, shape (n, 3, 3)
    """
    w = _checks.array_n3("w", w)
    out = np.zeros((w.shape[0], 3, 3))
    out[:, 0, 1], out[:, 0, 2], out[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    out[:, 1, 0], out[:, 2, 0], out[:, 2, 1] = w[:, 2], -w[:, 1], w[:, 0]
    return out


#: Sign of the rigid-body acceleration in an accelerometer's reading, by
#: convention: this project's gravity-positive reading is ``g - acc``, a
#: specific-force reading (most sensors' data sheets; BROAD) ``acc - g``.
READING_SIGNS = {"gravity-positive": -1.0, "specific-force": 1.0}


def rigid_body_matrices(gyro_rps, fs_hz: float, intervals, *, reading: str = "gravity-positive",
                        unit_ms2: float = STANDARD_GRAVITY_MS2) -> np.ndarray:
    """Per-position matrices of the rigid-body acceleration, for a hand-held calibration.

    A unit turned by hand rotates about a centre (the wrist) a lever arm
    ``r`` away from its accelerometer, which then reads the rigid-body
    acceleration ``dw/dt x r + w x (w x r)`` besides gravity. Never
    averaging out (the centripetal part always points at the centre), it
    shifts an ellipsoid fit's offset along ``r``. This function gives
    ``K_i`` with ``K_i @ r`` that acceleration, averaged over position
    ``i``, in the reading's sign and units; :func:`fit_ellipsoid` with
    ``rigid_body=K`` fits ``r`` beside ``S`` and ``b``.

    Parameters
    ----------
    gyro_rps : array_like, shape (n, 3)
        Angular rate, rad/s, sample for sample with the accelerometer and in
        the **same right-handed axes** as its calibrated reading
        ``S^-1 (v - b)`` (e.g. the body axes of
        :mod:`gaitwatch_lib.conventions`). NaN samples are ignored.
    fs_hz : float
        Sampling rate, Hz (for ``dw/dt``, central differences).
    intervals : sequence of (int, int)
        The positions' sample ranges ``[start, stop)`` (e.g.
        ``QuasiStaticPositions.intervals``).
    reading : {"gravity-positive", "specific-force"}, default "gravity-positive"
        The accelerometer's sign convention: this project's gravity-positive
        reading ``g - acc`` (an axis pointing down reads +1 g), or the
        specific force ``acc - g`` (an axis pointing up reads +1 g).
    unit_ms2 : float, default 9.80665
        m/s^2 per unit of the reference magnitude of the fit (9.80665 when
        ``radius`` is in g; 1 when it is in m/s^2).

    Returns
    -------
    ndarray, shape (len(intervals), 3, 3)
        ``K_i``, reference units per metre of lever arm.

    Notes
    -----
    With :math:`[w]_\\times` the cross-product matrix,

    .. math:: K_i = \\frac{s}{u} \\operatorname{mean}_{t \\in i}
              \\left([w_t]_\\times^2 + [\\dot w_t]_\\times\\right)

    with ``s`` = -1 (gravity-positive) or +1 (specific force) and ``u`` =
    ``unit_ms2``. The centre's own acceleration is not modelled: a hand's
    translation is noise that averages over many positions.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.calibration.ellipsoid_fit import rigid_body_matrices
    >>> w = np.tile([0.0, 0.0, 2.0], (50, 1))        # 2 rad/s about z
    >>> K = rigid_body_matrices(w, 100.0, [(0, 50)], reading="specific-force", unit_ms2=1.0)
    >>> print(K[0] @ [0.1, 0.0, 0.0])                 # centripetal, towards the centre
    [-0.4  0.   0. ]
    """
    w = _checks.array_n3("gyro_rps", gyro_rps)
    _checks.sampling_rate("fs_hz", fs_hz)
    if reading not in READING_SIGNS:
        raise ValueError(f"reading={reading!r}: expected one of {sorted(READING_SIGNS)}")
    _checks.positive("unit_ms2", unit_ms2)
    if w.shape[0] >= 2:
        dw = np.gradient(w, 1.0 / fs_hz, axis=0)
    else:
        dw = np.zeros_like(w)
    W = skew_matrices(w)
    per_sample = W @ W + skew_matrices(dw)
    out = np.empty((len(intervals), 3, 3))
    for k, (a, b) in enumerate(intervals):
        if not 0 <= a < b <= w.shape[0]:
            raise ValueError(f"intervals[{k}] = {(a, b)}: outside the {w.shape[0]} gyro samples")
        seg = per_sample[a:b]
        ok = np.all(np.isfinite(seg), axis=(1, 2))
        if not ok.any():
            raise ValueError(f"intervals[{k}] = {(a, b)}: no finite gyro sample")
        out[k] = seg[ok].mean(axis=0)
    return out * (READING_SIGNS[reading] / unit_ms2)


def fit_ellipsoid(points, radius: float = 1.0, *, weights=None, initial=None,
                  min_points: int = ELLIPSOID_N_PARAMS, what: str = "points",
                  max_axis_ratio: float = 4.0, rigid_body=None, se_lags: int = 0) -> EllipsoidFit:
    """Nine-parameter ellipsoid fit after Camps et al. (manual eq. 3.2-3.6).

    Parameters
    ----------
    points : array_like, shape (n, 3)
        Raw sensor vectors ``v`` of a field of constant magnitude: counts, or any
        unit (e.g. m/s^2 of an already calibrated sensor; ``S`` and ``b`` are
        then in that unit per reference unit and in that unit).
    radius : float, default 1.0
        Reference magnitude ``|m|``: 1 (g) for an accelerometer, the local
        field (e.g. 0.482352 Gauss in Munich) for a magnetometer.
    weights : array_like, shape (n,), optional
        Non-negative weight of each point's residual.
    initial : (S0, b0), optional
        Initial guess; default from :func:`algebraic_ellipsoid`.
    min_points : int, default 9
        Fewest points accepted (the model has 9 parameters).
    what : str, default "points"
        Name of the points in error messages (e.g. "distinct positions").
    max_axis_ratio : float, default 4
        Largest accepted ratio of the longest to the shortest semi-axis; a
        larger one means the points did not determine the ellipsoid.
    rigid_body : array_like, shape (n, 3, 3), optional
        Per-point matrices ``K_i`` of the rigid-body acceleration (reference
        units per metre, :func:`rigid_body_matrices`) of a unit turned by
        hand: the model becomes ``S^-1 (v - b) - K_i r = m`` and the lever
        arm ``r`` (3 more unknowns, metres) is fitted too
        (``EllipsoidFit.lever_arm_m``).
    se_lags : int, default 0
        Neighbouring points (in the given order) over which the residuals
        are correlated, for the standard errors (``b_se``): 0 for
        independent points (one per quasi-static position), more for a
        dense time series (Newey-West estimate, see Notes).

    Returns
    -------
    EllipsoidFit

    Raises
    ------
    CalibrationError
        Fewer than ``min_points`` points (the message says how many were
        found and how many are needed), points that do not span an
        ellipsoid, a fit that does not converge, a degenerate result
        (semi-axes differing by more than ``max_axis_ratio``) or a centre
        outside the points' range (they cover only a cap).
    ValueError
        ``points`` not of shape (n, 3), ``rigid_body`` not of shape (n, 3, 3)
        or ``radius`` not a finite positive number (:mod:`gaitwatch_lib._checks`).

    Notes
    -----
    Model (eq. 3.2): ``v = S m + b`` with ``S`` symmetric (3 scales, 3
    non-orthogonality terms) and offset ``b``. Camps' residual
    ``e = |m|^2 - (v - b)^T S^{-2} (v - b)`` (eq. 3.5; the manual's eq. 3.6
    inverts ``S`` element-wise, and the lab's expansion of ``S^{-2}`` was not
    symmetric; neither is copied) is replaced by the equivalent, better
    conditioned

    .. math:: r = \\frac{\\lVert S^{-1}(v - b)\\rVert}{|m|} - 1

    (same zero set, ``e \\approx -2 |m|^2 r`` near the solution), minimised
    by Levenberg-Marquardt (:func:`scipy.optimize.least_squares`,
    ``method="lm"``). The initial ``S0 = M^{-1/2} / |m|`` and ``b0 = c`` come
    from the algebraic fit ``(v - c)^T M (v - c) = 1``. With ``rigid_body``
    the norm is taken of ``S^{-1}(v_i - b) - K_i r`` (starting from
    ``r = 0``).

    Standard errors come from the Jacobian ``J`` at the solution:
    ``sqrt(diag((J^T J)^-1) |r|^2 / (n - p))`` for independent points; with
    ``se_lags = L`` the Newey-West estimate ``(J^T J)^-1 B (J^T J)^-1``,
    ``B = sum_{|k| <= L} (1 - |k| / (L + 1)) sum_i g_i g_{i+k}^T``,
    ``g_i = J_i^T r_i``, which stays honest when slow noise correlates
    neighbouring samples.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.calibration.ellipsoid_fit import fit_ellipsoid
    >>> rng = np.random.default_rng(1)
    >>> m = rng.normal(size=(40, 3)); m /= np.linalg.norm(m, axis=1, keepdims=True)
    >>> S = np.array([[256.7, 1.0, 0.0], [1.0, 262.7, 0.5], [0.0, 0.5, 263.0]])
    >>> v = m @ S.T + [-23.7, -7.0, 22.9]
    >>> fit = fit_ellipsoid(v, radius=1.0)
    >>> print(np.round(fit.b, 2), round(fit.S[0, 0], 2))
    [-23.7  -7.   22.9] 256.7
    """
    v = _checks.array_n3("points", points)
    finite = np.all(np.isfinite(v), axis=1)
    K = None
    if rigid_body is not None:
        K = _checks.array_shape("rigid_body", rigid_body, (v.shape[0], 3, 3))  # one matrix per point
        finite &= np.all(np.isfinite(K), axis=(1, 2))
        K = K[finite]
    v = v[finite]
    _checks.positive("radius", radius)
    n = v.shape[0]
    n_params = ELLIPSOID_N_PARAMS + (3 if K is not None else 0)
    min_points = max(int(min_points), n_params)
    if n < min_points:
        raise CalibrationError(
            f"found {n} {what}; the {n_params}-parameter ellipsoid fit needs at least {min_points} "
            "(put the unit in more, different orientations)")
    if initial is None:
        try:
            M, c, sv = algebraic_ellipsoid(v)
        except CalibrationError:
            # e.g. points on a cap with noise: start from the best sphere instead
            c, r0 = algebraic_sphere(v)
            S0, b0 = (r0 / radius) * np.eye(3), c
        else:
            if sv[-1] < 1e-6:
                raise CalibrationError(
                    f"the {n} {what} do not determine an ellipsoid (they lie on a lower-dimensional set: "
                    f"relative singular value {sv[-1]:.1e}); cover more orientations")
            S0 = _sqrt_spd(np.linalg.inv(M)) / radius  # (v - b)^T S^-2 (v - b) = |m|^2
            b0 = c
    else:
        S0, b0 = (np.asarray(a, dtype=float) for a in initial)
    w = None if weights is None else np.sqrt(np.asarray(weights, dtype=float).reshape(-1))
    if w is not None and w.shape[0] != np.asarray(points).shape[0]:
        raise ValueError(f"weights: {w.shape[0]} values for {np.asarray(points).shape[0]} points")
    if w is not None:
        w = w[finite]

    # scale the unknowns: S relative to S0's size, b in units of the mean scale,
    # the lever arm in metres relative to the reference magnitude
    s_ref = float(np.mean(np.diag(S0)))

    def unpack(q):
        return _sym(q[:6] * s_ref), q[6:9] * s_ref, (q[9:12] * radius if K is not None else None)

    def calibrated(S, b, r):
        m = np.linalg.solve(S, (v - b).T).T
        return m - np.einsum("nij,j->ni", K, r) if r is not None else m

    def resid(q):
        try:
            m = calibrated(*unpack(q))
        except np.linalg.LinAlgError:
            return np.full(n, 1e6)
        r = np.linalg.norm(m, axis=1) / radius - 1.0
        return r * w if w is not None else r

    q0 = np.r_[S0[0, 0], S0[1, 1], S0[2, 2], S0[0, 1], S0[0, 2], S0[1, 2], b0] / s_ref
    if K is not None:
        q0 = np.r_[q0, 0.0, 0.0, 0.0]
    sol = scipy.optimize.least_squares(resid, q0, method="lm", xtol=1e-12, ftol=1e-12, gtol=1e-12)
    S, b, lever = unpack(sol.x)
    if not sol.success or not np.all(np.isfinite(sol.x)) or not np.all(np.linalg.eigvalsh(S) > 0):
        raise CalibrationError(f"the ellipsoid fit did not converge on the {n} {what}: {sol.message}")
    ev = np.linalg.eigvalsh(S)
    if ev[-1] / ev[0] > max_axis_ratio:
        raise CalibrationError(
            f"the ellipsoid fit on the {n} {what} is degenerate: its semi-axes differ by a factor "
            f"{ev[-1] / ev[0]:.3g} (> {max_axis_ratio:g}); the points do not cover enough orientations")
    lo, hi = v.min(axis=0), v.max(axis=0)
    if np.any(b < lo) or np.any(b > hi):
        raise CalibrationError(
            f"the ellipsoid fit on the {n} {what} puts the centre {np.round(b, 3).tolist()} outside the "
            f"points' range {np.round(lo, 3).tolist()} .. {np.round(hi, 3).tolist()}: the points cover "
            "only a cap of the sphere; turn the unit through more orientations")
    r = np.linalg.norm(calibrated(S, b, lever), axis=1) - radius
    se = _standard_errors(sol.jac, sol.fun, n_params, lags=int(se_lags))
    return EllipsoidFit(S=S, b=b, radius=float(radius), S0=S0, b0=b0,
                        residual_rms=float(np.sqrt(np.mean(r ** 2))), residual_max=float(np.max(np.abs(r))),
                        n_points=n, nfev=int(sol.nfev), success=bool(sol.success), message=str(sol.message),
                        b_se=se[6:9] * s_ref, lever_arm_m=lever,
                        lever_arm_se_m=se[9:12] * radius if K is not None else None)


def _standard_errors(jac, resid, n_params: int, lags: int = 0) -> np.ndarray:
    """Standard errors of least-squares unknowns.

    ``lags = 0``: independent residuals, ``sqrt(diag((J^T J)^+) s^2)`` with
    ``s^2 = |r|^2 / (n - p)``. ``lags > 0``: residuals correlated over that
    many neighbours (in the points' order), the Newey-West estimate
    ``(J^T J)^+ B (J^T J)^+`` with ``B = sum_k w_k (G_k + G_k^T)``,
    ``G_k = sum_i g_{i+k} g_i^T``, ``g_i = J_i r_i`` and Bartlett weights
    ``w_k = 1 - k / (lags + 1)`` (``w_0 = 1/2``), scaled by ``n / (n - p)``.
    A parameter in a direction the data do not constrain (a null
    eigenvector of ``J^T J``) gets ``inf``: undetermined, not exact.
    """
    n = resid.shape[0]
    if n <= n_params:
        return np.full(n_params, np.nan)
    JtJ = jac.T @ jac
    ev, V = np.linalg.eigh(JtJ)
    # directions the data do not constrain: their parameters are undetermined (infinite error), not exact
    null = ev <= 1e-12 * max(float(ev[-1]), np.finfo(float).tiny)
    undetermined = np.any(np.abs(V[:, null]) > 1e-6, axis=1) if null.any() else np.zeros(n_params, dtype=bool)
    A = np.linalg.pinv(JtJ)
    if lags <= 0:
        s2 = float(resid @ resid) / (n - n_params)
        se = np.sqrt(np.clip(np.diag(A), 0.0, None) * s2)
        se[undetermined] = np.inf
        return se
    g = jac * resid[:, None]
    B = g.T @ g
    for k in range(1, min(int(lags), n - 1) + 1):
        G = g[k:].T @ g[:-k]
        B += (1.0 - k / (lags + 1.0)) * (G + G.T)
    cov = A @ B @ A * (n / (n - n_params))
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    se[undetermined] = np.inf
    return se
