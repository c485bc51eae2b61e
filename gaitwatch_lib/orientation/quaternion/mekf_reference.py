"""Readable reference of the velocity-aided MEKF (:mod:`~gaitwatch_lib.orientation.quaternion.mekf`).

:func:`mekf_orientation_reference` has the API of
:func:`~gaitwatch_lib.orientation.quaternion.mekf.mekf_orientation` and its
result; plain NumPy, one sample at a time. The filter is not the manual's,
but it is an EKF of manual section 4.2.3: the comments name the equations
(eq. 4.73-4.77) each step instantiates. Quaternions follow
:mod:`gaitwatch_lib.conventions`.
"""

from __future__ import annotations

import numpy as np

from gaitwatch_lib.orientation.quaternion._mekf_kernels import G0
from gaitwatch_lib.orientation.quaternion._reference_math import (CONJ, box_minus, box_plus, qmul, rotmat, skew,
                                                                   step_quat)
from gaitwatch_lib.orientation.quaternion.mekf import MekfParams, mekf_inputs

__all__ = ["mekf_orientation_reference"]


def mekf_orientation_reference(gyro_rps, acc_g, fs_hz, offline=False, saturated=None, *,
                               params: MekfParams = MekfParams()):
    """Slow, readable :func:`~gaitwatch_lib.orientation.quaternion.mekf.mekf_orientation` (same API).

    The same API and result (the tests hold the two equal to 1e-6 deg),
    written with plain NumPy matrices in a Python loop, one sample at a time,
    as the specification of the numba kernel: the block transition is the
    product of the per-sample ``F_k`` (not the kernel's closed form), the
    measurement updates are joint vector updates with ``np.linalg.inv``, the
    smoother uses ``np.linalg.solve``. About 10^4 samples/s: for short
    recordings only. See ``mekf_orientation`` for the arguments (``params``
    a :class:`~gaitwatch_lib.orientation.quaternion.mekf.MekfParams`) and the
    equations, and :mod:`gaitwatch_lib.conventions` for frames and signs.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.conventions import quat_pitch_deg
    >>> acc = np.tile([-0.5, 0.0, np.sqrt(0.75)], (100, 1))
    >>> q = mekf_orientation_reference(np.zeros((100, 3)), acc, 100.0)
    >>> print(round(float(quat_pitch_deg(q[-1])), 4))
    30.0
    """
    gyr, gyr_ok, acc, acc_ok, acc_int, acc_int_ok, q, cf = mekf_inputs(
        gyro_rps, acc_g, fs_hz, saturated, params)
    dt, block, g = cf.dt, cf.block, G0
    n = gyr.shape[0]
    I3, ez = np.eye(3), np.array([0.0, 0.0, 1.0])
    b, v, u = np.zeros(3), np.zeros(3), np.zeros(2)
    # error state [dtheta (3), db (3), dv (3), du (2)]
    P = np.diag([cf.var_att0] * 3 + [cf.var_bias0] * 3 + [cf.var_vel0] * 3
                + [cf.var_mean0] * 2)
    out = np.empty((n, 4))
    out[0] = q
    # filtered block states, and the predictions into each block end
    hist = [dict(k=0, q=q.copy(), b=b.copy(), v=v.copy(), u=u.copy(), P=P.copy())]
    gyro_lp, acc_lp, rest_time, still_time = gyr[0].copy(), acc[0].copy(), 0.0, 0.0

    def new_block():
        return dict(F=np.eye(11), m=0, qth=0.0, qv=0.0, gsum=np.zeros(3), rest=True)

    def cols(*idx):
        H = np.zeros((len(idx), 11))
        for r, c in enumerate(idx):
            H[r, c] = 1.0
        return H

    blk = new_block()
    for k in range(1, n):
        # ---- nominal attitude: q_k = q_{k-1} * exp((w_k - b) dt / 2), eq. 4.37 integrated
        # exactly over the sample (a NaN rate: zero)
        omega = gyr[k] - b if gyr_ok[k] else np.zeros(3)
        dq = step_quat(omega, dt)
        q = qmul(q, dq)
        q = q / np.linalg.norm(q)
        R_new = rotmat(q)
        # the error-state transition of the sample, A_k of eq. 4.64 (F_k in mekf_orientation)
        F_k = np.eye(11)
        F_k[0:3, 0:3] = rotmat(dq).T
        F_k[0:3, 3:6] = -dt * I3
        if acc_int_ok[k]:
            # the attitude at the time of the sample; dv_k = g dt R_k [a x] dtheta_k with
            # dtheta_k = dR^T dtheta_{k-1} - dt db; a clipped sample adds its own noise
            a_k = acc_int[k]
            v = v + g * dt * (ez - R_new @ a_k)  # kinematic acceleration g (e_z - R a)
            F_k[6:9, 0:3] = g * dt * R_new @ skew(a_k) @ F_k[0:3, 0:3]
            F_k[6:9, 3:6] = -g * dt * dt * R_new @ skew(a_k)
            blk["qv"] += cf.qv + (0.0 if acc_ok[k] else cf.qv_clip)
        else:
            blk["qv"] += cf.qv + cf.qv_unknown
        blk["F"] = F_k @ blk["F"]
        blk["qth"] += cf.qth if gyr_ok[k] else cf.qth * 1e4
        blk["m"] += 1
        # ---- rest and stance detection (vqf-like: deviations from first-order low-passes)
        if gyr_ok[k] and acc_ok[k]:
            blk["gsum"] += gyr[k]
            gyro_lp = gyro_lp + cf.rest_alpha * (gyr[k] - gyro_lp)
            acc_lp = acc_lp + cf.rest_alpha * (acc[k] - acc_lp)
            moving = (np.sum((gyr[k] - gyro_lp) ** 2) >= cf.rest_th_gyr ** 2
                      or np.sum((acc[k] - acc_lp) ** 2) >= cf.rest_th_acc ** 2
                      or np.max(np.abs(gyro_lp)) > cf.rest_th_gyr)
            rest_time = 0.0 if moving else rest_time + dt
            th = cf.still_th_acc
            lo2 = (1.0 - th) ** 2 if th < 1.0 else -1.0
            still = (np.sum((gyr[k] - b) ** 2) < cf.still_th_gyr ** 2
                     and lo2 < np.sum(acc[k] ** 2) < (1.0 + th) ** 2)  # | |a| - 1 | < th
            still_time = still_time + dt if still else 0.0
        else:
            rest_time = 0.0
            still_time = 0.0
        if not gyr_ok[k] or rest_time < cf.rest_min_s:
            blk["rest"] = False
        if blk["m"] < block and k < n - 1:
            out[k] = q
            continue
        m = blk["m"]
        F = blk["F"]
        # ---- block end: P^- = A P A^T + W Q W^T over the block (eq. 4.74)
        Q = np.diag([blk["qth"]] * 3 + [m * cf.qb] * 3 + [blk["qv"]] * 3 + [m * cf.qu] * 2)
        P = F @ P @ F.T + Q
        pred = dict(q=q.copy(), v=v.copy(), F=F, P=P.copy())
        dx = np.zeros(11)

        def update(H, y, r):
            """Measurement ``y = H dx + noise(r I)`` of the error state."""
            nonlocal dx, P
            K = P @ H.T @ np.linalg.inv(H @ P @ H.T + r * np.eye(H.shape[0]))  # eq. 4.75
            dx = dx + K @ (y - H @ dx)  # eq. 4.76
            P = P - K @ H @ P  # eq. 4.77

        if blk["rest"]:
            # at rest the gyroscope measures its bias
            update(cols(3, 4, 5), blk["gsum"] / m - b, cf.var_rest / m)
        innov = -v - dx[6:9]
        if blk["rest"] or (still_time >= cf.still_min_s and np.all(
                innov ** 2 <= cf.gate2 * (np.diag(P)[6:9] + cf.var_zupt))):
            # zero-velocity update: the sensor is at rest, or the foot in stance unless the
            # inertial velocity is known to be non-zero (an innovation beyond the gate)
            update(cols(6, 7, 8), -v, cf.var_zupt)
        # the velocity is its horizontal mean plus zero-mean movement: v - [u, 0] = 0
        H = cols(6, 7, 8)
        H[0, 9] = H[1, 10] = -1.0
        update(H, np.array([u[0] - v[0], u[1] - v[1], -v[2]]), cf.var_vel / m)
        P = 0.5 * (P + P.T)
        # the error state into the nominal one: q_true = q * exp(dtheta / 2)
        q = box_plus(q, dx[0:3])
        b = b + dx[3:6]
        v = v + dx[6:9]
        u = u + dx[9:11]
        out[k] = q
        hist.append(dict(k=k, q=q.copy(), b=b.copy(), v=v.copy(), u=u.copy(), P=P.copy(), pred=pred))
        blk = new_block()
    if not offline:
        return out
    # ---- Rauch-Tung-Striebel smoother over the block states:
    # dx_j = P_j F^T P_{j+1|j}^-1 (x_{j+1}^s - x_{j+1|j})
    smoothed = [None] * len(hist)
    smoothed[-1] = dict(q=hist[-1]["q"], b=hist[-1]["b"], v=hist[-1]["v"], u=hist[-1]["u"])
    for j in range(len(hist) - 2, -1, -1):
        nxt, pred = smoothed[j + 1], hist[j + 1]["pred"]
        e = np.concatenate([box_minus(nxt["q"], pred["q"]), nxt["b"] - hist[j]["b"],
                            nxt["v"] - pred["v"], nxt["u"] - hist[j]["u"]])
        d = hist[j]["P"] @ pred["F"].T @ np.linalg.solve(pred["P"], e)
        smoothed[j] = dict(q=box_plus(hist[j]["q"], d[0:3]), b=hist[j]["b"] + d[3:6],
                           v=hist[j]["v"] + d[6:9], u=hist[j]["u"] + d[9:11])

    def nav_half_error(q_a, q_b):
        """Half the navigation-frame rotation vector from q_b to q_a (q_a = exp * q_b)."""
        d = qmul(q_a, q_b * CONJ)
        return (1.0 if d[0] >= 0 else -1.0) * d[1:]

    # between block ends: the forward attitude corrected by the smoothing correction
    # (navigation frame), interpolated linearly from one block end to the next
    out[0] = smoothed[0]["q"]
    for j in range(len(hist) - 1):
        k0, k1 = hist[j]["k"], hist[j + 1]["k"]
        c0 = nav_half_error(smoothed[j]["q"], hist[j]["q"])
        c1 = nav_half_error(smoothed[j + 1]["q"], hist[j + 1]["pred"]["q"])
        for k in range(k0 + 1, k1):
            c = c0 + (k - k0) / (k1 - k0) * (c1 - c0)
            q = qmul(np.concatenate([[1.0], c]), out[k])  # out[k]: forward nominal
            out[k] = q / np.linalg.norm(q)
        out[k1] = smoothed[j + 1]["q"]
    return out
