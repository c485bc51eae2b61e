"""``gaitwatch bench speed [--samples N] [--repeats R]``: throughput and memory of every estimator.

All estimators run in one process on the same seeded synthetic 6-axis
recording (default 10^6 samples at 100 Hz: a pitch swing about Y with gyro
bias and noise, gravity-positive accelerometer with motion noise; see
:func:`synthetic_recording`) and print one JSON line each::

    {"method": "kf", "samples_per_s": 8.1e7, "bytes_per_sample": 48.0,
     "x_vqf_batch": 30.2, "n_samples": 1000000}

- ``samples_per_s``: best of ``--repeats`` (default 3) wall-clock runs, after
  one warm-up run that compiles the numba kernels (compilation is not timed);
  the repeats go round-robin over the estimators, so that a change of load
  on the machine affects all of them alike.
- ``bytes_per_sample``: peak of :mod:`tracemalloc` during one separate run,
  divided by the number of samples. tracemalloc sees every allocation made
  through Python and numpy, which includes the arrays numba-compiled code
  allocates or fills (they are numpy arrays); it does not see memory C++
  extensions allocate on their own heap (vqf's internal state, a few KB),
  nor the input arrays, which exist before the run. It counts allocated
  bytes: the smoother allocates its covariance store in full but touches it
  only outside steady-state stretches.
- ``x_vqf_batch``: ``samples_per_s`` divided by that of ``vqf-batch``
  (``vqf.VQF(Ts).updateBatch(gyr, acc)``, vqf's batch 6-axis filter, run in
  the same process): compare ratios, not absolute figures, across machines.

The estimators are those of the method registry
(:mod:`gaitwatch_lib.orientation.methods`): every rig method (``needs="rig"``:
the 2-state filters, the lever-arm smoother, vqf on the rig, the lab's
filters), on the recording's pitch rate and accelerometer angle, with the
parameters the library ships (``gaitwatch_lib/params/wagyromag.toml``; the
lab's own values for the lab's filters), and every quaternion filter of the
triaxial family as ``quat-NAME``. Peers in the same run: ``vqf-batch`` and
``vqf-offline`` (vqf itself, called directly: the reference of the ratios),
``python-loop-kf``, a plain Python float loop of the same 2-state filter as
``kf``, and ``gated-smoother`` (the gated filter with the smoother). The gated
filters use the FSD mask of the recording (computed once, untimed;
``fsd-intensity`` times the detector itself). An estimator too slow for the
whole recording within ``--budget-s`` runs on a prefix; ``n_samples`` says how
many samples each line used.
"""

from __future__ import annotations

import time
import tracemalloc

import numpy as np

from gaitwatch_lib.benchmarks import emit
from gaitwatch_lib.conventions import STANDARD_GRAVITY_MS2, leg_pitch_from_acc_deg, specific_force_from_gravity_positive
from gaitwatch_lib.orientation.methods import REGISTRY, RIG, TRIAXIAL
from gaitwatch_lib.orientation.pitch.intensity import fsd_intensity
from gaitwatch_lib.orientation.pitch.kalman import gated_kalman_pitch
from gaitwatch_lib.orientation.rig_methods import FROZEN_PARAMS
from gaitwatch_lib.orientation.rig_pitch import RigSignals
from gaitwatch_lib.tuning.rig import LAB_START

FS_HZ = 100.0


def synthetic_recording(n_samples: int = 1_000_000, seed: int = 42, fs_hz: float = FS_HZ):
    """Seeded synthetic 6-axis recording for the speed benchmark.

    Parameters
    ----------
    n_samples : int, default 10^6
    seed : int, default 42
    fs_hz : float, default 100

    Returns
    -------
    gyro_dps : ndarray, shape (n, 3)
        Rate in deg/s (pitch about Y: 40 deg amplitude at 0.5 Hz, bias 1 deg/s,
        noise 0.5 deg/s on every axis).
    acc_g : ndarray, shape (n, 3)
        Gravity-positive accelerometer in g (see :mod:`gaitwatch_lib.conventions`),
        noise 0.002 g, plus bursts of motion acceleration (0.3 g at 3 Hz on X
        and Z) during 2 s of every 10 s, which the intensity detector flags.
    pitch_deg : ndarray, shape (n,)
        True pitch.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n_samples) / fs_hz
    w = 2 * np.pi * 0.5
    pitch = 40.0 * np.sin(w * t)
    rate = 40.0 * w * np.cos(w * t)
    gyro = rng.normal(0.0, 0.5, (n_samples, 3))
    gyro[:, 1] += rate + 1.0
    th = np.radians(pitch)
    acc = np.column_stack([-np.sin(th), np.zeros_like(th), np.cos(th)])
    acc += rng.normal(0.0, 0.002, acc.shape)
    burst = (t % 10.0) >= 8.0
    shake = 0.3 * np.sin(2 * np.pi * 3.0 * t) * burst
    acc[:, 0] += shake
    acc[:, 2] += shake
    return gyro, acc, pitch


def python_loop_kf(gyro_dps, acc_pitch_deg, fs_hz, q_angle, q_bias, r):
    """The 2-state filter of :func:`gaitwatch_lib.orientation.pitch.kalman.kalman_pitch` as a plain Python float loop.

    The peer for the speed benchmark (what a straightforward Python port
    costs); returns the angle as a list of floats.
    """
    dt = 1.0 / fs_hz
    th = float(acc_pitch_deg[0])
    b = 0.0
    p00, p01, p11 = r, 0.0, 1.0
    out = [0.0] * len(gyro_dps)
    w = gyro_dps.tolist()
    z = acc_pitch_deg.tolist()
    for k in range(len(w)):
        if k:
            th += (w[k] - b) * dt
            p00 = p00 - 2.0 * dt * p01 + dt * dt * p11 + q_angle
            p01 = p01 - dt * p11
            p11 = p11 + q_bias
        s = p00 + r
        k0 = p00 / s
        k1 = p01 / s
        y = z[k] - th
        th += k0 * y
        b += k1 * y
        p11 -= k1 * p01
        p00 *= 1.0 - k0
        p01 *= 1.0 - k0
        out[k] = th
    return out


def _params(name, m):
    """The parameters a registry method is timed with: the shipped ones (lab's for the lab's filters)."""
    if m.params_class is None:
        return None
    return LAB_START[name] if name in LAB_START else FROZEN_PARAMS[name]


def estimators():
    """The timed estimators: name -> ``f(gyro_dps (n, 3), acc_g (n, 3))``, and the names of the 2-state ones.

    Returns
    -------
    est : dict
        Every rig method of the registry, ``quat-NAME`` for every quaternion
        filter, and the peers (see the module docstring).
    two_state : set of str
        The 2-state filters among them.
    """
    import vqf  # the peer itself, timed bare: the reference of every ratio

    cache = {}

    def prep(gyro, acc) -> RigSignals:
        key = (id(gyro), gyro.shape[0])
        if key not in cache:
            cache.clear()
            z = leg_pitch_from_acc_deg(acc[:, 0], acc[:, 2])
            # the gating mask of the lab's detector, computed once outside the
            # timing (the detector has its own line, fsd-intensity)
            hot = fsd_intensity(np.hypot(acc[:, 0], acc[:, 2]), 3.0).mask
            cache[key] = RigSignals(fs_hz=FS_HZ, pitch_rate_dps=np.ascontiguousarray(gyro[:, 1]), acc_pitch_deg=z,
                                    gyro_dps=gyro, acc_g=acc, gravity_ms2=STANDARD_GRAVITY_MS2, intense=hot)
        return cache[key]

    def vqf_in(gyro, acc):
        gyr = np.ascontiguousarray(np.radians(gyro))
        a = np.ascontiguousarray(specific_force_from_gravity_positive(acc) * STANDARD_GRAVITY_MS2)
        return gyr, a

    est, two_state = {}, set()
    for name, m in REGISTRY[RIG].items():
        p = _params(name, m)
        if p is None:
            est[name] = (lambda m: lambda g, a: m.function(prep(g, a)))(m)
        else:
            est[name] = (lambda m, p: lambda g, a: m.function(prep(g, a), p))(m, p)
        if m.family == "2-state":
            two_state.add(name)
    kf = FROZEN_PARAMS["kf"]
    qa, qb = kf.q_diag(FS_HZ)
    gated = FROZEN_PARAMS["gated-kf"]
    est.update({
        "gated-smoother": lambda g, a: gated_kalman_pitch(prep(g, a).pitch_rate_dps, prep(g, a).acc_pitch_deg, FS_HZ,
                                                          prep(g, a).intense, gated, smooth=True),
        "vqf-batch": lambda g, a: vqf.VQF(1.0 / FS_HZ).updateBatch(*vqf_in(g, a)),
        "vqf-offline": lambda g, a: vqf.offlineVQF(*vqf_in(g, a), None, 1.0 / FS_HZ),
        "python-loop-kf": lambda g, a: python_loop_kf(prep(g, a).pitch_rate_dps, prep(g, a).acc_pitch_deg, FS_HZ,
                                                      qa, qb, kf.acc_noise_deg ** 2),
        "fsd-intensity": lambda g, a: fsd_intensity(np.hypot(a[:, 0], a[:, 2])),
    })
    two_state.add("gated-smoother")
    for name, m in REGISTRY[TRIAXIAL].items():
        if m.family == "quaternion":
            est[f"quat-{name}"] = (lambda fn: lambda g, a: fn(np.radians(g), a, FS_HZ))(m.function)
    return est, two_state


def _time(fn, gyro, acc, repeats):
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(gyro, acc)
        best = min(best, time.perf_counter() - t0)
    return best


def _peak_bytes(fn, gyro, acc):
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        fn(gyro, acc)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return max(peak - base, 0)


def run(samples: int = 1_000_000, repeats: int = 3, seed: int = 42, budget_s: float = 5.0, only=None,
        out=None) -> list[dict]:
    """Time every estimator and print one JSON line each (see the module docstring).

    Parameters
    ----------
    samples : int, default 10^6
        Length of the synthetic recording (:func:`synthetic_recording`).
    repeats : int, default 3
        Timed repeats (round-robin over the estimators), the best kept.
    seed : int, default 42
    budget_s : float, default 5
        Time allowed per repeat; slower estimators run on a prefix.
    only : collection of str, optional
        Subset of the estimators (``vqf-batch`` always runs: the reference).
    out : file, optional
        Where the lines go (default stdout).

    Returns
    -------
    list of dict
        The records printed.

    Raises
    ------
    ValueError
        Unknown names in ``only``.
    """
    gyro, acc, _truth = synthetic_recording(samples, seed)
    est, two_state = estimators()
    if only:
        only = set(only) | {"vqf-batch"}
        unknown = only - set(est)
        if unknown:
            raise ValueError(f"--only: unknown methods {sorted(unknown)}; known: {sorted(est)}")
        est = {k: v for k, v in est.items() if k in only}
    # warm-up (numba compilation, caches; untimed) and the sample count of each
    sizes = {}
    for name, fn in est.items():
        warm = min(2000, samples)
        _time(fn, gyro[:warm], acc[:warm], 1)
        t_small = max(_time(fn, gyro[:warm], acc[:warm], 1), 1e-9)
        n = samples
        if t_small * samples / warm > budget_s:
            n = int(min(samples, max(warm, budget_s * warm / t_small)))
        sizes[name] = n
    views = {n: (gyro[:n], acc[:n]) for n in set(sizes.values())}
    # round-robin repeats, so that a load change on the machine affects every
    # estimator alike; best of the repeats
    best = dict.fromkeys(est, np.inf)
    for _ in range(repeats):
        for name, fn in est.items():
            best[name] = min(best[name], _time(fn, *views[sizes[name]], 1))
    records = []
    for name, fn in est.items():
        n = sizes[name]
        mem = _peak_bytes(fn, *views[n])
        records.append({"method": name, "samples_per_s": n / best[name], "bytes_per_sample": mem / n,
                        "n_samples": n, "two_state": name in two_state})
    ref = next(r["samples_per_s"] for r in records if r["method"] == "vqf-batch")
    for r in records:
        r["x_vqf_batch"] = r["samples_per_s"] / ref
        emit(r, out)
    return records
