"""The numba kernels of the velocity-aided MEKF (:mod:`~gaitwatch_lib.orientation.quaternion.mekf`).

- :class:`MekfCoefficients`: the kernel's coefficients (SI, per sample or per
  step), computed from the physical
  :class:`~gaitwatch_lib.orientation.quaternion.mekf.MekfParams`;
- :func:`vmekf_kernel`: the forward filter and, offline, the Rauch-Tung-Striebel
  smoother over the block states;
- the scalar measurement updates, the closed-form block transition and
  covariance propagation, and the packed Cholesky solve it uses.

The equations are those of :func:`~gaitwatch_lib.orientation.quaternion.mekf.mekf_orientation`
(Notes); :mod:`~gaitwatch_lib.orientation.quaternion.mekf_reference` writes them
with NumPy matrices. Quaternions follow :mod:`gaitwatch_lib.conventions`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from gaitwatch_lib.conventions import STANDARD_GRAVITY_MS2
from gaitwatch_lib.orientation.quaternion._kernel_math import exp_half, normalized, qmul, rotmat

G0 = STANDARD_GRAVITY_MS2
#: error-state size of the MEKF: attitude (3), gyro bias (3), velocity (3), horizontal mean velocity (2)
NS = 11
NTRI = NS * (NS + 1) // 2
#: width of a row of the smoother's store: q, b, v, u (12), P_pred packed (NTRI), the
#: transition blocks (36), predicted q and v (7), process noise (2)
STORE_WIDTH = 57 + NTRI


class MekfCoefficients(NamedTuple):
    """What :func:`vmekf_kernel` needs, in SI units, per sample or per step ``dt``."""

    dt: float  #: sampling interval (s)
    block: int  #: samples per covariance propagation and measurement update
    var_att0: float  #: initial attitude variance (rad^2)
    var_bias0: float  #: initial bias variance ((rad/s)^2)
    var_vel0: float  #: initial velocity variance ((m/s)^2)
    var_mean0: float  #: initial mean-velocity variance ((m/s)^2)
    qth: float  #: angle random walk per step (rad^2)
    qb: float  #: bias random walk per step ((rad/s)^2)
    qv: float  #: velocity random walk per step ((m/s)^2)
    qv_unknown: float  #: extra velocity noise of an unusable acc sample ((m/s)^2)
    qv_clip: float  #: extra velocity noise of a clipped acc sample ((m/s)^2)
    qu: float  #: mean-velocity random walk per step ((m/s)^2)
    var_vel: float  #: per-sample variance of the pseudo-measurement v - [u, 0] = 0 ((m/s)^2)
    var_rest: float  #: per-sample gyro noise variance ((rad/s)^2)
    var_zupt: float  #: variance of a zero-velocity update ((m/s)^2)
    gate2: float  #: squared gate of a stance zero-velocity update (sigma^2)
    rest_th_gyr: float  #: rest detection: rate threshold (rad/s)
    rest_th_acc: float  #: rest detection: accelerometer threshold (g)
    rest_min_s: float  #: rest detection: minimum duration (s)
    rest_alpha: float  #: rest detection: low-pass coefficient per sample
    still_th_gyr: float  #: stance detection: bias-corrected rate threshold (rad/s)
    still_th_acc: float  #: stance detection: | |a| - 1 g | threshold (g)
    still_min_s: float  #: stance detection: minimum duration (s)


@numba.njit(cache=True)
def _col_update(P, dx, col, y, r, ph):
    """Scalar measurement ``y = dx[col] + noise(r)``: update ``dx`` and ``P`` (n x n) in place."""
    ns = NS
    for i in range(ns):
        ph[i] = P[i, col]
    inv = 1.0 / (ph[col] + r)
    innov = y - dx[col]
    for i in range(ns):
        dx[i] += ph[i] * inv * innov
    for i in range(ns):
        ki = ph[i] * inv
        for j in range(i, ns):
            v = P[i, j] - ki * ph[j]
            P[i, j] = v
            P[j, i] = v


@numba.njit(cache=True)
def _pack_lower(P, dst):
    """Row-major lower triangle of the symmetric P (n x n) into dst (n (n + 1) / 2)."""
    c = 0
    for i in range(P.shape[0]):
        for j in range(i + 1):
            dst[c] = P[i, j]
            c += 1


@numba.njit(cache=True)
def _diff_update(P, dx, c1, c2, y, r, ph):
    """Scalar measurement ``y = dx[c1] - dx[c2] + noise(r)``: update ``dx`` and ``P`` in place."""
    ns = NS
    for i in range(ns):
        ph[i] = P[i, c1] - P[i, c2]
    inv = 1.0 / (ph[c1] - ph[c2] + r)
    innov = y - dx[c1] + dx[c2]
    for i in range(ns):
        dx[i] += ph[i] * inv * innov
    for i in range(ns):
        ki = ph[i] * inv
        for j in range(i, ns):
            v = P[i, j] - ki * ph[j]
            P[i, j] = v
            P[j, i] = v


@numba.njit(cache=True)
def _propagate_cross(P, F, c0, qu, p0):
    """Columns ``c0:`` (states with an identity transition) of P: ``P[:9, c] <- F9 P[:9, c]``.

    ``F9`` is the 9x9 block transition (:func:`_block_transition`); the states from ``c0`` on
    have an identity transition and no coupling, so their block only gains ``qu`` on the
    diagonal. ``p0`` is scratch space of at least 9 floats.
    """
    ns = NS
    for c in range(c0, ns):
        for i in range(9):
            p0[i] = P[i, c]
        for i in range(3):
            s1 = 0.0
            s3 = p0[6 + i]
            for m in range(3):
                s1 += F[i, m] * p0[m] + F[i, 3 + m] * p0[3 + m]
                s3 += F[6 + i, m] * p0[m] + F[6 + i, 3 + m] * p0[3 + m]
            P[i, c] = s1
            P[6 + i, c] = s3
        for i in range(9):
            P[c, i] = P[i, c]
        P[c, c] += qu


@numba.njit(cache=True)
def _block_transition(Rs, Re, SR, u, Dacc, dt, F):
    """F (9x9) of one block: [[Re^T Rs, -dt Re^T SR, 0], [0, I, 0], [g dt [u x] Rs, -g dt^2 Dacc, I]]."""
    for i in range(9):
        for j in range(9):
            F[i, j] = 0.0
        F[i, i] = 1.0
    for i in range(3):
        for j in range(3):
            a = 0.0
            b = 0.0
            for m in range(3):
                a += Re[m, i] * Rs[m, j]
                b += Re[m, i] * SR[m, j]
            F[i, j] = a
            F[i, 3 + j] = -dt * b
            F[6 + i, 3 + j] = -G0 * dt * dt * Dacc[i, j]
    # [u x] Rs
    for j in range(3):
        F[6, j] = G0 * dt * (-u[2] * Rs[1, j] + u[1] * Rs[2, j])
        F[7, j] = G0 * dt * (u[2] * Rs[0, j] - u[0] * Rs[2, j])
        F[8, j] = G0 * dt * (-u[1] * Rs[0, j] + u[0] * Rs[1, j])


@numba.njit(cache=True)
def _propagate9(P, F, T, qth, qb, qv):
    """P <- F P F^T + diag(qth I, qb I, qv I) for F = [[A, B, 0], [0, I, 0], [C, D, I]].

    Only the blocks A = F[0:3, 0:3], B = F[0:3, 3:6], C = F[6:9, 0:3] and D = F[6:9, 3:6] are
    read; the other blocks are those of the identity (see :func:`_block_transition`).
    """
    # T = F P
    for j in range(9):
        for i in range(3):
            s = 0.0
            for m in range(3):
                s += F[i, m] * P[m, j] + F[i, 3 + m] * P[3 + m, j]
            T[i, j] = s
            T[3 + i, j] = P[3 + i, j]
            s = P[6 + i, j]
            for m in range(3):
                s += F[6 + i, m] * P[m, j] + F[6 + i, 3 + m] * P[3 + m, j]
            T[6 + i, j] = s
    # P = T F^T (symmetric)
    for i in range(9):
        for jj in range(3):
            s = 0.0
            for m in range(3):
                s += T[i, m] * F[jj, m] + T[i, 3 + m] * F[jj, 3 + m]
            P[i, jj] = s
            P[i, 3 + jj] = T[i, 3 + jj]
            s = T[i, 6 + jj]
            for m in range(3):
                s += T[i, m] * F[6 + jj, m] + T[i, 3 + m] * F[6 + jj, 3 + m]
            P[i, 6 + jj] = s
    for i in range(9):
        for j in range(i + 1, 9):
            a = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = a
            P[j, i] = a
    for i in range(3):
        P[i, i] += qth
        P[3 + i, 3 + i] += qb
        P[6 + i, 6 + i] += qv


@numba.njit(cache=True)
def _chol_solve_packed(pp, L, e):
    """Solve ``A x = e`` in place (``e <- x``) for the SPD A (NS x NS) given as the row-major
    packed lower triangle ``pp`` (:func:`_pack_lower`); ``L`` (NS x NS) is scratch space.

    Row-wise Cholesky ``A = L L^T`` fused with the forward substitution ``L y = e``, then
    ``L^T x = y``, read straight from the packed store (no copy into a square matrix). The
    reciprocal of each diagonal element is kept on the diagonal of ``L`` and multiplied by:
    one division per row instead of one per element (the divisions, not the multiply-adds,
    are the critical path of an 11x11 factorization); this differs from dividing by at most
    one rounding per element.
    """
    ns = NS
    c = 0
    for i in range(ns):
        for j in range(i):
            s = pp[c]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s * L[j, j]
            c += 1
        d = pp[c]
        for k in range(i):
            d -= L[i, k] * L[i, k]
        if d <= 0.0:
            d = 1e-300
        r = 1.0 / math.sqrt(d)
        L[i, i] = r
        c += 1
        s = e[i]
        for k in range(i):
            s -= L[i, k] * e[k]
        e[i] = s * r
    for i in range(ns - 1, -1, -1):
        s = e[i]
        for k in range(i + 1, ns):
            s -= L[k, i] * e[k]
        e[i] = s * L[i, i]


@numba.njit(cache=True)
def _smoothed_block(out, s0w, s0x, s0y, s0z, s1w, s1x, s1y, s1z, qf, qp, k0, k1):
    """Per-sample output of one block of the smoother (samples ``k0 + 1 .. k1``).

    The forward nominal attitude (still in ``out`` between block ends) corrected by the
    smoothing correction, expressed in the navigation frame (where an attitude error stays
    constant under gyro propagation) and interpolated linearly from the correction at the
    block start (smoothed ``s0`` vs filtered ``qf``) to the one at the block end (smoothed
    ``s1`` vs predicted ``qp``).
    """
    ew, ex0, ey0, ez0 = qmul(s0w, s0x, s0y, s0z, qf[0], -qf[1], -qf[2], -qf[3])
    if ew < 0.0:
        ex0, ey0, ez0 = -ex0, -ey0, -ez0
    ew, ex1, ey1, ez1 = qmul(s1w, s1x, s1y, s1z, qp[0], -qp[1], -qp[2], -qp[3])
    if ew < 0.0:
        ex1, ey1, ez1 = -ex1, -ey1, -ez1
    span = float(k1 - k0)
    for k in range(k0 + 1, k1):
        al = (k - k0) / span
        cx = ex0 + al * (ex1 - ex0)
        cy = ey0 + al * (ey1 - ey0)
        cz = ez0 + al * (ez1 - ez0)
        out[k, 0], out[k, 1], out[k, 2], out[k, 3] = normalized(
            *qmul(1.0, cx, cy, cz, out[k, 0], out[k, 1], out[k, 2], out[k, 3]))
    out[k1, 0], out[k1, 1], out[k1, 2], out[k1, 3] = s1w, s1x, s1y, s1z


@numba.njit(cache=True)
def vmekf_kernel(gyr, gyr_ok, acc, acc_ok, acc_int, acc_int_ok, q0, c, offline, out, st):
    """The velocity-aided MEKF (:func:`~gaitwatch_lib.orientation.quaternion.mekf.mekf_orientation`).

    ``c`` is a :class:`MekfCoefficients`; ``acc_int``, ``acc_int_ok`` the accelerometer rows the
    velocity integrates (the valid ones, and with ``clipped_excess_g`` the clipped ones);
    ``out`` (n, 4) receives the quaternions; with ``offline`` the smoother's store ``st``
    (blocks + 1, STORE_WIDTH) holds one contiguous row per block end (views below; block
    ``j`` ends at sample ``min(j * block, n - 1)``)."""
    dt = c.dt
    n = gyr.shape[0]
    st_q = st[:, 0:4]
    st_b = st[:, 4:7]
    st_v = st[:, 7:10]
    st_u = st[:, 10:12]
    # the predicted covariance as a packed lower triangle, the transition as its four
    # non-trivial 3x3 blocks and the process noise of the block (attitude, velocity; the bias
    # and mean-velocity noise are m qb and m qu): all the smoother needs (see below)
    st_Pp = st[:, 12:12 + NTRI]
    st_F = st[:, 12 + NTRI:48 + NTRI]
    st_qp = st[:, 48 + NTRI:52 + NTRI]
    st_vp = st[:, 52 + NTRI:55 + NTRI]
    st_qn = st[:, 55 + NTRI:57 + NTRI]
    P = np.zeros((NS, NS))
    for i in range(3):
        P[i, i] = c.var_att0
        P[3 + i, 3 + i] = c.var_bias0
        P[6 + i, 6 + i] = c.var_vel0
    P[9, 9] = c.var_mean0
    P[10, 10] = c.var_mean0
    F = np.empty((9, 9))
    T = np.empty((NS, NS))
    ph = np.empty(NS)
    dx = np.zeros(NS)
    ub = np.zeros(2)
    d = np.empty(NS)
    Rs = np.empty((3, 3))
    Rn = np.empty((3, 3))
    SR = np.zeros((3, 3))
    Dacc = np.zeros((3, 3))
    u = np.zeros(3)
    gsum = np.zeros(3)
    b = np.zeros(3)
    v = np.zeros(3)
    w, x, y, z = q0[0], q0[1], q0[2], q0[3]
    rotmat(w, x, y, z, Rs)
    for i in range(3):
        for j in range(3):
            Rn[i, j] = Rs[i, j]
    out[0, 0], out[0, 1], out[0, 2], out[0, 3] = w, x, y, z
    if offline:
        st_q[0, 0], st_q[0, 1], st_q[0, 2], st_q[0, 3] = w, x, y, z
        for i in range(3):
            st_b[0, i] = 0.0
            st_v[0, i] = 0.0
        st_u[0, 0] = 0.0
        st_u[0, 1] = 0.0
    gl0, gl1, gl2 = gyr[0, 0], gyr[0, 1], gyr[0, 2]
    al0, al1, al2 = acc[0, 0], acc[0, 1], acc[0, 2]
    rest_t = 0.0
    still_t = 0.0
    # | |a| - 1 | < still_th_acc  <=>  (1 - th)^2 < |a|^2 < (1 + th)^2  (th < 1)
    still_lo2 = (1.0 - c.still_th_acc) ** 2 if c.still_th_acc < 1.0 else -1.0
    still_hi2 = (1.0 + c.still_th_acc) ** 2
    m = 0
    rest_all = True
    qth_sum = 0.0
    qv_sum = 0.0
    jb = 0
    for k in range(1, n):
        # ---- nominal attitude with the bias-corrected rate
        if gyr_ok[k]:
            wx, wy, wz = gyr[k, 0] - b[0], gyr[k, 1] - b[1], gyr[k, 2] - b[2]
            qth_sum += c.qth
        else:
            wx, wy, wz = 0.0, 0.0, 0.0
            qth_sum += c.qth * 1e4
            rest_all = False
        sw, sx, sy, sz = exp_half(wx, wy, wz, dt)
        w, x, y, z = normalized(*qmul(w, x, y, z, sw, sx, sy, sz))
        rotmat(w, x, y, z, Rn)
        for i in range(3):
            for j in range(3):
                SR[i, j] += Rn[i, j]
        # ---- nominal velocity: kinematic acceleration g (e_z - R a), with the attitude R at
        # the time of the sample a (after the step: exact for a pure rotation); a saturated
        # (clipped) sample is integrated with the extra noise of what the clipping removed
        if acc_int_ok[k]:
            a0, a1, a2 = acc_int[k, 0], acc_int[k, 1], acc_int[k, 2]
            n0 = Rn[0, 0] * a0 + Rn[0, 1] * a1 + Rn[0, 2] * a2
            n1 = Rn[1, 0] * a0 + Rn[1, 1] * a1 + Rn[1, 2] * a2
            n2 = Rn[2, 0] * a0 + Rn[2, 1] * a1 + Rn[2, 2] * a2
            v[0] -= G0 * dt * n0
            v[1] -= G0 * dt * n1
            v[2] += G0 * dt * (1.0 - n2)
            # Dacc += [n x] SR  (SR = sum of R over the block so far, this step included)
            for j in range(3):
                Dacc[0, j] += -n2 * SR[1, j] + n1 * SR[2, j]
                Dacc[1, j] += n2 * SR[0, j] - n0 * SR[2, j]
                Dacc[2, j] += -n1 * SR[0, j] + n0 * SR[1, j]
            u[0] += n0
            u[1] += n1
            u[2] += n2
            qv_sum += c.qv if acc_ok[k] else c.qv + c.qv_clip
        else:
            qv_sum += c.qv + c.qv_unknown
        m += 1
        # ---- rest detection (vqf-like: deviations from first-order low-passes)
        if gyr_ok[k] and acc_ok[k]:
            g0, g1, g2 = gyr[k, 0], gyr[k, 1], gyr[k, 2]
            gsum[0] += g0
            gsum[1] += g1
            gsum[2] += g2
            gl0 += c.rest_alpha * (g0 - gl0)
            gl1 += c.rest_alpha * (g1 - gl1)
            gl2 += c.rest_alpha * (g2 - gl2)
            al0 += c.rest_alpha * (acc[k, 0] - al0)
            al1 += c.rest_alpha * (acc[k, 1] - al1)
            al2 += c.rest_alpha * (acc[k, 2] - al2)
            dg = (g0 - gl0) ** 2 + (g1 - gl1) ** 2 + (g2 - gl2) ** 2
            da = (acc[k, 0] - al0) ** 2 + (acc[k, 1] - al1) ** 2 + (acc[k, 2] - al2) ** 2
            big = max(abs(gl0), max(abs(gl1), abs(gl2))) > c.rest_th_gyr
            if dg >= c.rest_th_gyr * c.rest_th_gyr or da >= c.rest_th_acc * c.rest_th_acc or big:
                rest_t = 0.0
            else:
                rest_t += dt
            # stance / stillness: small bias-corrected rate and |a| close to 1 g
            wb = (g0 - b[0]) ** 2 + (g1 - b[1]) ** 2 + (g2 - b[2]) ** 2
            an2 = acc[k, 0] ** 2 + acc[k, 1] ** 2 + acc[k, 2] ** 2
            if wb < c.still_th_gyr * c.still_th_gyr and still_lo2 < an2 < still_hi2:
                still_t += dt
            else:
                still_t = 0.0
        else:
            rest_t = 0.0
            still_t = 0.0
        if rest_t < c.rest_min_s:
            rest_all = False
        if m < c.block and k < n - 1:
            out[k, 0], out[k, 1], out[k, 2], out[k, 3] = w, x, y, z
            continue
        # ---- block end: covariance over the block, then the measurements
        _block_transition(Rs, Rn, SR, u, Dacc, dt, F)
        _propagate9(P, F, T, qth_sum, m * c.qb, qv_sum)
        _propagate_cross(P, F, 9, m * c.qu, d)
        jb += 1
        if offline:
            st_qp[jb, 0], st_qp[jb, 1], st_qp[jb, 2], st_qp[jb, 3] = w, x, y, z
            for i in range(3):
                st_vp[jb, i] = v[i]
            for i in range(3):
                for j in range(3):
                    st_F[jb, 3 * i + j] = F[i, j]
                    st_F[jb, 9 + 3 * i + j] = F[i, 3 + j]
                    st_F[jb, 18 + 3 * i + j] = F[6 + i, j]
                    st_F[jb, 27 + 3 * i + j] = F[6 + i, 3 + j]
            st_qn[jb, 0] = qth_sum
            st_qn[jb, 1] = qv_sum
            _pack_lower(P, st_Pp[jb])
        for i in range(NS):
            dx[i] = 0.0
        if rest_all:
            # at rest the gyroscope measures its bias
            for i in range(3):
                _col_update(P, dx, 3 + i, gsum[i] / m - b[i], c.var_rest / m, ph)
        if rest_all or still_t >= c.still_min_s:
            # zero-velocity update: the sensor at rest, or the foot in stance unless the
            # inertial velocity is known to be non-zero (innovation beyond the gate; tested
            # before the mean-velocity pseudo-measurement below, which pulls v towards u)
            ok = True
            for i in range(3 if not rest_all else 0):
                iv = -v[i] - dx[6 + i]
                if iv * iv > c.gate2 * (P[6 + i, 6 + i] + c.var_zupt):
                    ok = False
            if ok:
                for i in range(3):
                    _col_update(P, dx, 6 + i, -v[i], c.var_zupt, ph)
        # the velocity is its horizontal mean plus bounded movement: v - [u, 0] = 0 + noise
        # (density var_vel per sample)
        _diff_update(P, dx, 6, 9, ub[0] - v[0], c.var_vel / m, ph)
        _diff_update(P, dx, 7, 10, ub[1] - v[1], c.var_vel / m, ph)
        _col_update(P, dx, 8, -v[2], c.var_vel / m, ph)
        w, x, y, z = normalized(*qmul(w, x, y, z, 1.0, 0.5 * dx[0], 0.5 * dx[1], 0.5 * dx[2]))
        for i in range(3):
            b[i] += dx[3 + i]
            v[i] += dx[6 + i]
        ub[0] += dx[9]
        ub[1] += dx[10]
        rotmat(w, x, y, z, Rn)
        for i in range(3):
            u[i] = 0.0
            gsum[i] = 0.0
            for j in range(3):
                Rs[i, j] = Rn[i, j]
                SR[i, j] = 0.0
                Dacc[i, j] = 0.0
        m = 0
        rest_all = True
        qth_sum = 0.0
        qv_sum = 0.0
        out[k, 0], out[k, 1], out[k, 2], out[k, 3] = w, x, y, z
        if offline:
            st_q[jb, 0], st_q[jb, 1], st_q[jb, 2], st_q[jb, 3] = w, x, y, z
            for i in range(3):
                st_b[jb, i] = b[i]
                st_v[jb, i] = v[i]
            st_u[jb, 0] = ub[0]
            st_u[jb, 1] = ub[1]
    if not offline:
        return out
    # ---- Rauch-Tung-Striebel smoother over the block states (error-state form):
    # dx_j = P_j F^T P_pred^-1 e with e = x_{j+1}^s - x_{j+1|j}; as P_pred = F P_j F^T + Q,
    # P_j F^T = F^-1 (P_pred - Q) and dx_j = F^-1 (e - Q P_pred^-1 e): neither P_j nor a
    # product with it is needed. F^-1 of F = [[A, B, 0], [0, I, 0], [C, D, I]] (A a rotation,
    # A^-1 = A^T; the identity for u): z_b = y_b, z_a = A^T (y_a - B z_b),
    # z_c = y_c - C z_a - D z_b.
    e = np.empty(NS)
    w_ = np.empty(NS)
    # the smoothed attitude at the end of the block (s1) and at its start (s0); the smoothed
    # bias overwrites the filtered one (st_b[j] is read once, before)
    s1w, s1x, s1y, s1z = st_q[jb, 0], st_q[jb, 1], st_q[jb, 2], st_q[jb, 3]
    sv0, sv1, sv2 = st_v[jb, 0], st_v[jb, 1], st_v[jb, 2]
    su0, su1 = st_u[jb, 0], st_u[jb, 1]
    for j in range(jb - 1, -1, -1):
        k0 = j * c.block
        k1 = min(k0 + c.block, n - 1)
        mb = k1 - k0
        pw, px, py, pz = st_qp[j + 1, 0], st_qp[j + 1, 1], st_qp[j + 1, 2], st_qp[j + 1, 3]
        ew, ex, ey, ez = qmul(pw, -px, -py, -pz, s1w, s1x, s1y, s1z)
        sg = 2.0 if ew >= 0.0 else -2.0
        e[0], e[1], e[2] = sg * ex, sg * ey, sg * ez
        for i in range(3):
            e[3 + i] = st_b[j + 1, i] - st_b[j, i]
        e[6] = sv0 - st_vp[j + 1, 0]
        e[7] = sv1 - st_vp[j + 1, 1]
        e[8] = sv2 - st_vp[j + 1, 2]
        e[9] = su0 - st_u[j, 0]
        e[10] = su1 - st_u[j, 1]
        for i in range(NS):
            w_[i] = e[i]
        _chol_solve_packed(st_Pp[j + 1], T, e)  # e <- P_pred^-1 e
        # w = e - Q P_pred^-1 e
        qa, qbb, qvv, quu = st_qn[j + 1, 0], mb * c.qb, st_qn[j + 1, 1], mb * c.qu
        for i in range(3):
            w_[i] -= qa * e[i]
            w_[3 + i] -= qbb * e[3 + i]
            w_[6 + i] -= qvv * e[6 + i]
        w_[9] -= quu * e[9]
        w_[10] -= quu * e[10]
        # d = F^-1 w
        fj = st_F[j + 1]
        for i in range(3):
            d[3 + i] = w_[3 + i]
        for i in range(3):
            ya = w_[i]
            for r in range(3):
                ya -= fj[9 + 3 * i + r] * d[3 + r]
            e[i] = ya  # y_a - B z_b (e is free now)
        for i in range(3):
            d[i] = fj[i] * e[0] + fj[3 + i] * e[1] + fj[6 + i] * e[2]
        for i in range(3):
            zc = w_[6 + i]
            for r in range(3):
                zc -= fj[18 + 3 * i + r] * d[r] + fj[27 + 3 * i + r] * d[3 + r]
            d[6 + i] = zc
        d[9] = w_[9]
        d[10] = w_[10]
        fw, fx, fy, fz = st_q[j, 0], st_q[j, 1], st_q[j, 2], st_q[j, 3]
        s0w, s0x, s0y, s0z = normalized(
            *qmul(fw, fx, fy, fz, 1.0, 0.5 * d[0], 0.5 * d[1], 0.5 * d[2]))
        for i in range(3):
            st_b[j, i] = st_b[j, i] + d[3 + i]
        sv0, sv1, sv2 = st_v[j, 0] + d[6], st_v[j, 1] + d[7], st_v[j, 2] + d[8]
        su0, su1 = st_u[j, 0] + d[9], st_u[j, 1] + d[10]
        # the samples of block j (here, not in a pass of its own: this work does not depend
        # on the next smoothing step, and fills the time the CPU waits for that chain)
        _smoothed_block(out, s0w, s0x, s0y, s0z, s1w, s1x, s1y, s1z, st_q[j], st_qp[j + 1],
                        k0, k1)
        s1w, s1x, s1y, s1z = s0w, s0x, s0y, s0z
    out[0, 0], out[0, 1], out[0, 2], out[0, 3] = s1w, s1x, s1y, s1z
    return out
