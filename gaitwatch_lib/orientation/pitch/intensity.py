"""The lab's motion-intensity detectors FSD and LTSD (docs/lab-orientation.md, "Motion-intensity detectors FSD and LTSD").

They mark the samples where the accelerometer is disturbed by motion, so that
a gated filter (:func:`gaitwatch_lib.orientation.pitch.kalman.gated_kalman_pitch`) can
trust it less there. The input is an acceleration magnitude in g: for a leg
unit ``sqrt(a_x^2 + a_z^2)`` (threshold 3 dB), for the Wagyromag ``|a|``
(threshold 6 dB); see :mod:`gaitwatch_lib.conventions` for the axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import math

import numba
import numpy as np

from gaitwatch_lib import _checks

#: FFT length and number of bins used (the first half).
FFT_POINTS = 512
FFT_BINS = 256
#: Forgetting factor of the noise-spectrum update on calm frames.
NOISE_FORGETTING = 0.98
#: Frames over which the LTSD takes its per-bin maximum.
LTSD_FRAMES = 8


@dataclass(frozen=True)
class IntensityResult:
    """Decision of an intensity detector, per sample and per frame.

    Attributes
    ----------
    mask : ndarray of bool, shape (n,)
        True where motion is intense (a sample is intense if a frame that
        contains it is; samples after the last full frame take its decision).
    t_db : ndarray, shape (n_frames,)
        The frame statistic ``T`` in dB (``-inf`` for an all-zero frame).
    frame_start : ndarray of int, shape (n_frames,)
        Index of each frame's first sample.
    frame_intense : ndarray of bool, shape (n_frames,)
        ``t_db > threshold_db``.
    threshold_db : float
        The threshold used.
    """

    mask: np.ndarray
    t_db: np.ndarray
    frame_start: np.ndarray
    frame_intense: np.ndarray
    threshold_db: float


#: Frames whose spectra are held in memory at once (bounds the working memory).
CHUNK_FRAMES = 4096


@numba.njit(cache=True)
def _noise_loop(sp, ne, thr, t_db, hot, offset):
    """Sequential part: T per frame, decision, noise update on calm frames (in place)."""
    tiny = 2.2250738585072014e-308
    nb = sp.shape[1]
    for i in range(sp.shape[0]):
        acc = 0.0
        for f in range(nb):
            d = ne[f] * ne[f]
            acc += sp[i, f] * sp[i, f] / (d if d > tiny else tiny)
        m = acc / nb
        t = 10.0 * math.log10(m) if m > 0.0 else -math.inf
        t_db[offset + i] = t
        h = t > thr
        hot[offset + i] = h
        if not h:
            for f in range(nb):
                ne[f] = NOISE_FORGETTING * ne[f] + (1.0 - NOISE_FORGETTING) * sp[i, f]


def _spectra(x, starts, frame_samples, window):
    idx = starts[:, None] + np.arange(frame_samples)[None, :]
    return np.abs(np.fft.rfft(x[idx] * window[None, :], n=FFT_POINTS, axis=1))[:, :FFT_BINS]


def _detect(signal, threshold_db, frame_samples, shift_samples, ltsd):
    x = _checks.array_1d("signal", signal)
    fs_ = _checks.integer("frame_samples", frame_samples, 2, FFT_POINTS)
    sh_ = _checks.integer("shift_samples", shift_samples, 1, fs_)  # at most frame_samples
    thr = _checks.finite("threshold_db", threshold_db)
    if x.size < fs_:
        raise ValueError(f"signal has {x.size} samples; the detector needs at least one frame "
                         f"of frame_samples = {fs_}")
    if not np.all(np.isfinite(x)):
        i = int(np.flatnonzero(~np.isfinite(x))[0])
        raise ValueError(f"signal[{i}] is not finite ({x[i]}); interpolate dropouts first")
    n_frames = 1 + (x.size - fs_) // sh_
    starts = np.arange(n_frames) * sh_
    window = np.hamming(fs_)
    t_db = np.empty(n_frames)
    hot = np.empty(n_frames, dtype=np.bool_)
    lag = LTSD_FRAMES - 1 if ltsd else 0
    # noise spectrum: the first frame's (for the LTSD the envelope of the
    # first LTSD_FRAMES frames, so that noise is compared with like)
    head = _spectra(x, starts[:min(lag + 1, n_frames)], fs_, window)
    ne = np.ascontiguousarray(head.max(axis=0))
    # spectra of CHUNK_FRAMES frames at a time, vectorised over the frames
    for c0 in range(0, n_frames, CHUNK_FRAMES):
        c1 = min(c0 + CHUNK_FRAMES, n_frames)
        lo = max(c0 - lag, 0)
        sp = _spectra(x, starts[lo:c1], fs_, window)
        if ltsd:
            # per-bin maximum over the current and the previous LTSD_FRAMES - 1
            # frames (frames before the first repeat the first)
            padded = np.concatenate([np.repeat(sp[:1], lag - (c0 - lo), axis=0), sp])
            env = padded[lag:].copy()
            for d in range(1, LTSD_FRAMES):
                np.maximum(env, padded[lag - d:padded.shape[0] - d], out=env)
            sp = env
        _noise_loop(np.ascontiguousarray(sp), ne, thr, t_db, hot, c0)
    # a sample is intense if any frame containing it is: +1 at each intense
    # frame's start, -1 after its end, running sum > 0
    edges = np.zeros(x.size + 1, dtype=np.int64)
    np.add.at(edges, starts[hot], 1)
    np.add.at(edges, starts[hot] + fs_, -1)
    mask = np.cumsum(edges[:-1]) > 0
    last_end = starts[-1] + fs_
    mask[last_end:] = hot[-1]
    return IntensityResult(mask=mask, t_db=t_db, frame_start=starts, frame_intense=hot,
                           threshold_db=thr)


def fsd_intensity(signal, threshold_db=3.0, frame_samples=20, shift_samples=19) -> IntensityResult:
    """The lab's FSD motion-intensity detector (frame spectral distance).

    Parameters
    ----------
    signal : array_like, shape (n,)
        Acceleration magnitude in g (legs ``sqrt(a_x^2 + a_z^2)``, Wagyromag
        ``|a|``), finite.
    threshold_db : float, default 3.0
        A frame is intense when its ``T`` exceeds this (the lab: 3 dB for the
        legs, 6 dB for the Wagyromag).
    frame_samples : int, default 20
        Frame length (samples).
    shift_samples : int, default 19
        Shift between frames (samples): consecutive frames share one sample.

    Returns
    -------
    IntensityResult
        ``mask`` per sample and ``t_db`` per frame.

    Raises
    ------
    ValueError
        Signal not 1-D, non-finite or shorter than one frame; bad frame
        sizes; non-finite threshold.

    Notes
    -----
    For frame i, :math:`SP_i` is the magnitude of the 512-point FFT of the
    Hamming-windowed frame, first 256 bins. The noise spectrum starts as
    :math:`NE = SP_0` and is updated as :math:`NE \\leftarrow 0.98 NE + 0.02 SP_i`
    after every calm frame. The statistic is

    .. math:: T_i = 10 \\log_{10} \\operatorname{mean}_f (SP_i(f)^2 / NE(f)^2)

    and the frame is intense when :math:`T_i >` ``threshold_db``. Since the
    noise spectrum starts from a single frame, broadband sensor noise well
    above the Hamming window's side lobes of the gravity level (a few mg per
    sample for |a| ~ 1 g) makes ``T`` itself noisy and may raise false alarms
    in the first frames, as in the lab's detector. The spectra
    of all frames are computed in one vectorised FFT; only the noise update
    is sequential (compiled with numba). Frames are processed in chunks of
    :data:`CHUNK_FRAMES`, so the working memory does not grow with the
    recording.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.orientation.pitch.intensity import fsd_intensity
    >>> rng = np.random.default_rng(0)
    >>> a = 1.0 + 0.01 * rng.standard_normal(2000)
    >>> a[1000:1200] += 0.5 * np.sin(np.arange(200))      # a burst of motion
    >>> res = fsd_intensity(a, threshold_db=6.0)
    >>> print(bool(res.mask[:900].any()), bool(res.mask[1050:1150].all()))
    False True
    """
    return _detect(signal, threshold_db, frame_samples, shift_samples, ltsd=False)


def ltsd_intensity(signal, threshold_db=3.0, frame_samples=20, shift_samples=19) -> IntensityResult:
    """The LTSD variant of :func:`fsd_intensity`: per-bin maximum over the last 8 frames.

    Parameters and result as :func:`fsd_intensity`.

    Notes
    -----
    :math:`SP_i(f)` is replaced by :math:`\\max_{j=i-7..i} SP_j(f)` (frames
    before the first repeat the first), a long-term spectral envelope that
    keeps a frame marked for up to 8 frames after a burst. The noise
    spectrum starts as the envelope of frames 0-7 (the maximum of 8 noise
    spectra is compared with a maximum of 8, not with a single one).

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.orientation.pitch.intensity import ltsd_intensity
    >>> a = np.ones(1000); a[500:520] += 0.5
    >>> res = ltsd_intensity(a, threshold_db=6.0)
    >>> print(bool(res.mask[:480].any()), bool(res.mask[500:600].all()))
    False True
    """
    return _detect(signal, threshold_db, frame_samples, shift_samples, ltsd=True)
