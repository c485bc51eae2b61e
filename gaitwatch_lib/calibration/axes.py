"""Automatic identification of the sensors' axes (manual section 2.1).

From the identification recordings of chapter 2 the channel map is found
without a person reading plots:

- **Accelerometer** (2.1.1, figures 2.3-2.6): the unit is held with the
  desired axis pointing **down**, then **up**. The channel with the largest
  change between the two static positions is that axis; its orientation is
  correct (+1) when the first (down) position reads more counts than the
  second (the gravity-positive convention of :mod:`gaitwatch_lib.conventions`:
  an axis pointing down reads +1 g), otherwise the compensation is -1.
- **Gyroscope** (2.1.2, figures 2.7-2.8): the axis points forwards and the
  unit is turned to the right, then to the left, a few times. The channel
  that moves most away from its resting level is the axis; its sense is
  correct (+1) when the first turn is positive (the signal first increases).
- **Magnetometer** (2.1.3, figure 2.9): the desired axis is held vertical
  and the unit turned through more than 360 degrees; the de-multiplexed
  series of channel 23 that varies least is that axis.

:func:`identify_axes` puts the findings together into a channel map (a list
of :class:`~gaitwatch_lib.device.profile.ChannelSpec` and a profile via
``with_channels``) and compares it with tables 2.1-2.3 (the shipped default
profile), flagging every difference.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Iterable, Mapping, Sequence

import numpy as np

from gaitwatch_lib.calibration.common import AUTO_CAP_G, resolve_tolerance
from gaitwatch_lib.calibration.quasi_static import detect_quasi_static, positions_from_ranges
from gaitwatch_lib.device.profile import ChannelSpec, DeviceProfile, default_profile
from gaitwatch_lib.errors import CalibrationError
from gaitwatch_lib.io.recording import GaitWatchRecording, MAG_CHANNEL, demultiplex_magnetometer

#: The de-multiplexed series of channel 23, by offset (docs/recording-format.md, "Channel 23: the multiplexed magnetometer").
MAG_SERIES_OFFSETS = (-20000, 0, 20000)


@dataclass(frozen=True)
class IdentificationTrial:
    """One identification recording and what it identifies.

    Attributes
    ----------
    recording : GaitWatchRecording
    unit : str
        e.g. ``"trunk"``, ``"left_arm"``.
    sensor : str
        ``"acc"``, ``"gyro"`` or ``"mag"``.
    axis : str
        The desired body axis (``"x"``, ``"y"``, ``"z"``) the manoeuvre
        points down (acc), forwards (gyro) or vertical (mag); for an
        accelerometer trial that shows several axes one after the other,
        all of them in that order (``"zx"``: a leg unit's Z down and up,
        then X down and up).
    name : str
        For the record (e.g. the manoeuvre's name).
    """

    recording: GaitWatchRecording
    unit: str
    sensor: str
    axis: str
    name: str = ""


@dataclass(frozen=True)
class AxisEvidence:
    """What was measured to identify one axis.

    Attributes
    ----------
    unit, sensor, axis : str
    channel : int
        The identified channel (23 for the magnetometer).
    sense : int
        Orientation (acc) or sense (gyro) compensation, +1 or -1; +1 for the
        magnetometer.
    per_channel : mapping int -> float
        Acc: change between the down and the up position, counts (signed,
        down minus up). Gyro: largest excursion from the resting level,
        counts (signed by the first turn). Mag: standard deviation of each
        series, keyed by the series' offset (-20000, 0, 20000), counts.
    contrast : float
        How clearly the winner stands out: its absolute value over the
        runner-up's (mag: runner-up over winner). Below 3 is flagged.
    reference_channel : int or None
        The channel tables 2.1-2.3 give (mag: the offset).
    reference_sense : int or None
    series_offset : int or None
        Mag only: the offset of the identified series.
    name : str
        The trial's name.
    """

    unit: str
    sensor: str
    axis: str
    channel: int
    sense: int
    per_channel: Mapping[int, float]
    contrast: float
    reference_channel: int | None = None
    reference_sense: int | None = None
    series_offset: int | None = None
    name: str = ""

    @property
    def matches_reference(self) -> bool:
        if self.sensor == "mag":
            return self.series_offset == self.reference_channel
        return self.channel == self.reference_channel and self.sense == self.reference_sense


@dataclass(frozen=True)
class AxisIdentification:
    """The identified channel map and its comparison with tables 2.1-2.3.

    Attributes
    ----------
    channels : tuple of ChannelSpec
        The identified map (the magnetometer as one channel-23 spec).
    mag_offsets_counts : tuple of int or None
        Offsets of the x, y, z magnetometer series, when identified.
    evidence : tuple of AxisEvidence
    differences : tuple of str
        One line per disagreement with the reference (empty: equal).
    flags : tuple of str
        Weak evidence (low contrast) and axes without a trial.
    profile : DeviceProfile
        The reference profile with the identified channel map
        (``with_channels``) and magnetometer offsets.
    """

    channels: tuple[ChannelSpec, ...]
    mag_offsets_counts: tuple[int, int, int] | None
    evidence: tuple[AxisEvidence, ...]
    differences: tuple[str, ...]
    flags: tuple[str, ...]
    profile: DeviceProfile = field(compare=False)

    @property
    def matches_reference(self) -> bool:
        """True when every identified axis equals tables 2.1-2.3."""
        return not self.differences

    def table(self) -> list[dict]:
        """One row per identified axis (unit, sensor, axis, channel, sense, reference, match)."""
        return [{"unit": e.unit, "sensor": e.sensor, "axis": e.axis, "channel": e.channel,
                 "sense": e.sense, "series_offset": e.series_offset,
                 "reference_channel": e.reference_channel, "reference_sense": e.reference_sense,
                 "contrast": round(float(e.contrast), 2), "match": e.matches_reference, "trial": e.name}
                for e in self.evidence]


def accelerometer_candidates(reference=None) -> tuple[list[int], list[float]]:
    """The profile's accelerometer channels and the cap of each one's automatic detector tolerance.

    Parameters
    ----------
    reference : DeviceProfile, optional
        Default: the shipped profile.

    Returns
    -------
    channels : list of int
        Every accelerometer channel of the profile, ascending.
    caps_counts : list of float
        :data:`~gaitwatch_lib.calibration.common.AUTO_CAP_G` in counts by the
        profile's scale (600 counts when it has no calibration for the axis).
    """
    ref = reference or default_profile()
    channels = sorted(c.channel for c in ref.channels if c.sensor == "acc")
    caps = []
    for c in channels:
        sp = ref.spec(c)
        if sp.unit == "trunk":
            i = "xyz".index(sp.axis)
            caps.append(AUTO_CAP_G * abs(ref.trunk_acc.S_array[i][i]))
        else:
            lc = ref.acc.get(sp.unit, {}).get(sp.axis)
            caps.append(AUTO_CAP_G / abs(lc.k) if lc is not None else 600.0)
    return channels, caps


def identification_positions(rec, reference=None, *, tolerance_counts="auto", min_duration_s: float = 1.0):
    """The static positions :func:`identify_axes` detects in an accelerometer identification trial.

    Parameters
    ----------
    rec : GaitWatchRecording
    reference : DeviceProfile, optional
        The identification's reference (default: the shipped profile).
    tolerance_counts : float or "auto", default "auto"
    min_duration_s : float, default 1.0

    Returns
    -------
    channels : list of int
        The candidate channels (:func:`accelerometer_candidates`).
    positions : QuasiStaticPositions or None
        Modes over every candidate channel; None when no channel moves.
    """
    channels, caps = accelerometer_candidates(reference)
    x = np.stack([rec.channel(c) for c in channels], axis=1).astype(float)
    return channels, _positions_for_ident(x, rec.fs_hz, tolerance_counts, min_duration_s, caps)


def _positions_for_ident(x, fs_hz, tolerance, min_duration_s, cap=None, active_factor: float = 3.0):
    """Static positions of the channels that move; statistics of every channel over them.

    Channels that lie still (range within ``active_factor`` tolerances) only
    add chances for noise to break an interval, so the detector runs on the
    others; the positions' modes are then taken on all channels.
    """
    tol = resolve_tolerance(tolerance, x, fs_hz, cap=cap)
    rng = np.nanpercentile(x, 99.5, axis=0) - np.nanpercentile(x, 0.5, axis=0)
    active = rng > active_factor * tol
    if not np.any(active):
        return None
    pos = detect_quasi_static(x[:, active], fs_hz, tolerance=tol[active], min_duration_s=min_duration_s)
    return positions_from_ranges(x, pos.intervals) if pos.n_positions else pos


def _contrast(values) -> float:
    a = np.sort(np.abs(np.asarray(list(values), dtype=float)))[::-1]
    if a.size < 2:
        return float("inf")
    return float(a[0] / a[1]) if a[1] > 0 else float("inf")


def _best_pair(modes, first: int, exclude: set, cols, near_max: float = 0.75):
    """The earliest consecutive pair (i, i + 1), i >= first, whose single-channel change is near the largest.

    A flip from down to up changes one channel by 2 g; the moves from and to
    the resting pose change channels by about 1 g, half as much.
    """
    best = []
    for i in range(first, modes.shape[0] - 1):
        d = modes[i] - modes[i + 1]
        d = np.where([c in exclude for c in cols], 0.0, d)
        c = int(np.argmax(np.abs(d)))
        best.append((abs(d[c]), i, i + 1, c))
    if not best:
        return None
    top = max(b[0] for b in best)
    return min((b for b in best if b[0] >= near_max * top), key=lambda b: b[1])


def identify_accelerometer_axis(rec: GaitWatchRecording, candidates: Sequence[int], axes: str = "z", *,
                                tolerance_counts="auto", min_duration_s: float = 1.0, cap_counts=None):
    """Channel and orientation of each accelerometer axis a down-then-up recording shows.

    Parameters
    ----------
    rec : GaitWatchRecording
        For each axis in turn: the axis pointing down (parallel to gravity),
        held still, then pointing up (figures 2.3-2.6).
    candidates : sequence of int
        Channels that may hold them (e.g. every accelerometer channel).
    axes : str, default "z"
        The axes in the order the recording shows them (``"zx"`` for a leg
        unit's Z then X).
    tolerance_counts : float or "auto", default "auto"
        Quasi-static detector tolerance, counts; ``"auto"`` per channel from
        its noise (:func:`~gaitwatch_lib.calibration.common.resolve_tolerance`).
    min_duration_s : float, default 1.0
        Shortest static position, seconds.
    cap_counts : float or array_like, optional
        Largest automatic tolerance per channel, counts.

    Returns
    -------
    list of (channel, sense, per_channel, contrast), one per axis
        ``sense`` is +1 when the down position reads more than the up
        position; ``per_channel`` maps each candidate to its change (down
        minus up, counts); ``contrast`` is the winner's change over the
        runner-up's.

    Raises
    ------
    CalibrationError
        Fewer distinct static positions than two per axis.

    Notes
    -----
    Static positions ``P_0 .. P_k`` are detected on the candidate channels
    that move. For each axis the earliest consecutive pair ``(P_i, P_i+1)``
    whose largest single-channel change is at least 75 % of the largest
    such change (a 2 g flip, not a 1 g move from or to the resting pose)
    gives the channel ``c = argmax |mode(P_i) - mode(P_i+1)|`` and the
    compensation ``sign(mode_c(P_i) - mode_c(P_i+1))``. The next axis is
    sought after ``P_i+1`` among the remaining channels.
    """
    cand = [int(c) for c in candidates]
    x = np.stack([rec.channel(c) for c in cand], axis=1).astype(float)
    pos = _positions_for_ident(x, rec.fs_hz, tolerance_counts, min_duration_s, cap_counts)
    need = 2 * len(axes)
    if pos is None:
        raise CalibrationError(f"{rec.path or 'recording'}: none of channels {cand} changes beyond its noise; "
                               f"identifying accelerometer axes {axes!r} needs each pointed down, then up")
    if pos.n_positions < need:
        raise CalibrationError(
            f"{rec.path or 'recording'}: found {pos.n_positions} distinct static position(s) on channels "
            f"{cand}; identifying accelerometer axes {axes!r} needs {need} (each pointing down, then up)")
    out, used, first = [], set(), 0
    for ax in axes:
        pick = _best_pair(pos.modes, first, used, cand)
        if pick is None:
            raise CalibrationError(f"{rec.path or 'recording'}: no down/up pair of positions left for axis {ax!r}")
        _, i, j, c = pick
        change = pos.modes[i] - pos.modes[j]
        others = np.abs(np.where([cc in used for cc in cand], 0.0, change))
        out.append((cand[c], 1 if change[c] > 0 else -1, {cc: float(v) for cc, v in zip(cand, change)},
                    _contrast(others)))
        used.add(cand[c])
        first = j
    return out


@dataclass(frozen=True)
class GyroFirstTurn:
    """A gyroscope identification channel's resting level and first turn (:func:`gyro_first_turn`).

    Attributes
    ----------
    rest : float
        Resting level, counts.
    excursion : float
        Largest excursion from it, ``max |u - rest|``, counts (0 for an
        empty or constant channel).
    threshold : float
        ``threshold_fraction * excursion``, counts.
    first_turn : (int, int) or None
        Sample range (stop exclusive) of the first run of samples beyond
        the threshold; None when no sample is.
    sense : int
        +1 when the first sample beyond the threshold is above the resting
        level (the signal first increases) or there is none, else -1.
    """

    rest: float
    excursion: float
    threshold: float
    first_turn: tuple[int, int] | None
    sense: int


def gyro_first_turn(u, fs_hz: float, *, tolerance_counts="auto", min_duration_s: float = 0.5,
                    threshold_fraction: float = 0.3) -> GyroFirstTurn:
    """Resting level, largest excursion and first turn of one channel of a gyroscope identification recording.

    What :func:`identify_gyro_axis` measures on each candidate channel (and
    the axes report draws, figure 2.8): the resting level, the largest
    excursion from it, and the first run of samples beyond
    ``threshold_fraction`` of that excursion, whose sign is the sense
    (manual section 2.1.2: correct, +1, when the first turn is positive).

    Parameters
    ----------
    u : array_like, shape (n,)
        Raw counts of the channel.
    fs_hz : float
        Sampling rate, Hz.
    tolerance_counts : float or "auto", default "auto"
        Tolerance of the detector that finds the resting level, counts
        (``"auto"``: from the channel's noise, at most 600 counts).
    min_duration_s : float, default 0.5
        Shortest rest, seconds.
    threshold_fraction : float, default 0.3
        The first turn is the first run of samples beyond this fraction of
        the largest excursion.

    Returns
    -------
    GyroFirstTurn

    Notes
    -----
    Resting level = mode of the longest quasi-static interval
    (:func:`~gaitwatch_lib.calibration.quasi_static.detect_quasi_static`),
    the median of ``u`` when there is none; excursion
    ``m = max |u - rest|``; threshold ``threshold_fraction * m``.

    Examples
    --------
    >>> import numpy as np
    >>> u = np.full(1000, 11000.0)
    >>> u[300:400] -= 900 * np.sin(np.linspace(0, np.pi, 100))  # turned one way first ...
    >>> u[600:700] += 1000 * np.sin(np.linspace(0, np.pi, 100))  # ... then the other
    >>> t = gyro_first_turn(u, 100.0)
    >>> print(t.rest, round(t.excursion), t.sense, t.first_turn)  # the first turn is negative: sense -1
    11000.0 1000 -1 (311, 389)
    """
    u = np.asarray(u, dtype=float)
    pos = detect_quasi_static(u, fs_hz, tolerance=resolve_tolerance(tolerance_counts, u, fs_hz),
                              min_duration_s=min_duration_s, min_separation=0)
    rest = float(pos.modes[int(np.argmax(pos.lengths)), 0]) if pos.n_positions else float(np.median(u))
    d = u - rest
    m = float(np.max(np.abs(d))) if d.size else 0.0
    thr = threshold_fraction * m
    idx = np.flatnonzero(np.abs(d) > thr) if m > 0 else np.zeros(0, int)
    if idx.size == 0:
        return GyroFirstTurn(rest, m, thr, None, 1)
    a = int(idx[0])
    gaps = np.flatnonzero(np.diff(idx) > 1)
    b = int(idx[gaps[0]]) + 1 if gaps.size else int(idx[-1]) + 1
    return GyroFirstTurn(rest, m, thr, (a, b), 1 if d[a] > 0 else -1)


def identify_gyro_axis(rec: GaitWatchRecording, candidates: Sequence[int], *,
                       tolerance_counts="auto", min_duration_s: float = 0.5,
                       threshold_fraction: float = 0.3):
    """Channel and sense of the gyroscope axis a right-then-left turning recording shows.

    Parameters
    ----------
    rec : GaitWatchRecording
        The axis pointing forwards, the unit turned right then left a few
        times (figure 2.7).
    candidates : sequence of int
        Channels that may hold it (e.g. every gyroscope channel).
    tolerance_counts : float or "auto", default "auto"
        Tolerance of the detector that finds each channel's resting level,
        counts (``"auto"``: from the channel's noise, at most 600 counts).
    min_duration_s : float, default 0.5
        Shortest rest, seconds.
    threshold_fraction : float, default 0.3
        The first turn is the first sample beyond this fraction of the
        channel's largest excursion.

    Returns
    -------
    channel : int
    sense : int
        +1 when the first turn is positive (the signal first increases).
    per_channel : dict int -> float
        Largest excursion from the resting level, counts, signed by the
        first turn's direction.
    contrast : float

    Notes
    -----
    Resting level, excursion and first turn of each channel are
    :func:`gyro_first_turn`'s: resting level = mode of the channel's longest
    quasi-static interval (its median when it has none); excursion =
    ``max |raw - rest|``.
    """
    cand = [int(c) for c in candidates]
    exc = []
    first_sign = []
    for c in cand:
        turn = gyro_first_turn(rec.channel(c), rec.fs_hz, tolerance_counts=tolerance_counts,
                               min_duration_s=min_duration_s, threshold_fraction=threshold_fraction)
        exc.append(turn.excursion * turn.sense)
        first_sign.append(turn.sense)
    i = int(np.argmax(np.abs(exc)))
    return cand[i], first_sign[i], {c: float(v) for c, v in zip(cand, exc)}, _contrast(exc)


def identify_magnetometer_axis(rec: GaitWatchRecording, *, trim_s: float = 0.5):
    """Which de-multiplexed channel-23 series is the axis held vertical while turning.

    Parameters
    ----------
    rec : GaitWatchRecording
        The desired axis vertical, the unit turned through more than 360
        degrees (figure 2.9).
    trim_s : float, default 0.5
        Seconds left out at each end (spline edges).

    Returns
    -------
    series_offset : int
        Offset of the least varying series (-20000, 0 or 20000).
    per_series : dict int -> float
        Standard deviation of each series, counts, keyed by offset.
    contrast : float
        Runner-up's standard deviation over the winner's.
    """
    m = demultiplex_magnetometer(rec.channel(MAG_CHANNEL))
    k = int(trim_s * rec.fs_hz)
    if m.shape[0] > 4 * k:
        m = m[k:-k or None]
    sd = np.nanstd(m, axis=0)
    if not np.all(np.isfinite(sd)):
        raise CalibrationError(f"{rec.path or 'recording'}: channel 23 lacks samples of some axis "
                               f"(standard deviations {sd.tolist()})")
    i = int(np.argmin(sd))
    s = np.sort(sd)
    return MAG_SERIES_OFFSETS[i], {o: float(v) for o, v in zip(MAG_SERIES_OFFSETS, sd)}, (
        float(s[1] / s[0]) if s[0] > 0 else float("inf"))


def identify_axes(trials: Iterable[IdentificationTrial], reference: DeviceProfile | None = None, *,
                  min_contrast: float = 3.0, **kwargs) -> AxisIdentification:
    """Identify every axis the trials show and compare with tables 2.1-2.3.

    Parameters
    ----------
    trials : iterable of IdentificationTrial
        One per axis (acc: pointed down then up; gyro: pointed forward and
        turned right then left; mag: held vertical and turned).
    reference : DeviceProfile, optional
        Tables 2.1-2.3 (default: the shipped profile). Its channel map also
        says which channels are accelerometers and which gyroscopes: the
        candidates of each identification.
    min_contrast : float, default 3
        Evidence whose winner is less than this many times the runner-up is
        flagged.
    **kwargs
        Detector parameters passed to the single-axis functions
        (``tolerance_counts``, ``min_duration_s``).

    Returns
    -------
    AxisIdentification

    Examples
    --------
    ``tests/test_axes.py`` builds identification trials from synthetic signals and from the
    simulated manoeuvres (:func:`gaitwatch_lib.simulate.manoeuvres.simulate_manoeuvre`).
    """
    ref = reference or default_profile()
    # the reference's scale bounds the automatic tolerance (AUTO_CAP_G)
    acc_ch, acc_cap = accelerometer_candidates(ref)
    gyro_ch = sorted(c.channel for c in ref.channels if c.sensor == "gyro")
    evidence, flags = [], []
    mag_axes = {}
    for t in trials:
        def _add(ax, ch, sense, per, con, t=t):
            try:
                rs = ref.channel_of(t.unit, t.sensor, ax)
                rsense = ref.spec(rs).sense
            except KeyError:
                rs, rsense = None, None
            evidence.append(AxisEvidence(t.unit, t.sensor, ax, ch, sense, per, con, rs, rsense, None, t.name))
            if con < min_contrast:
                flags.append(f"{t.unit} {t.sensor} {ax}: weak evidence (contrast {con:.2f} < {min_contrast:g})")

        if t.sensor == "acc":
            found = identify_accelerometer_axis(
                t.recording, acc_ch, t.axis, cap_counts=acc_cap,
                **{k: v for k, v in kwargs.items() if k in ("tolerance_counts", "min_duration_s")})
            for ax, (ch, sense, per, con) in zip(t.axis, found):
                _add(ax, ch, sense, per, con)
            continue
        elif t.sensor == "gyro":
            ch, sense, per, con = identify_gyro_axis(
                t.recording, gyro_ch, **{k: v for k, v in kwargs.items() if k in ("tolerance_counts",)})
        elif t.sensor == "mag":
            off, per, con = identify_magnetometer_axis(t.recording)
            ref_off = ref.mag_offsets_counts["xyz".index(t.axis)]
            evidence.append(AxisEvidence(t.unit, "mag", t.axis, MAG_CHANNEL, 1, per, con, ref_off, 1, off, t.name))
            mag_axes[t.axis] = off
            if con < min_contrast:
                flags.append(f"mag {t.axis}: weak evidence (contrast {con:.2f} < {min_contrast:g})")
            continue
        else:
            raise ValueError(f"trial {t.name!r}: sensor {t.sensor!r} is not 'acc', 'gyro' or 'mag'")
        _add(t.axis, ch, sense, per, con)

    # the map: identified axes replace the reference's rows for the same channel / axis
    ident = {(e.unit, e.sensor, e.axis): e for e in evidence if e.sensor != "mag"}
    taken = {e.channel for e in ident.values()}
    rows = [ChannelSpec(e.channel, e.unit, e.sensor, e.axis, e.sense) for e in ident.values()]
    for c in ref.channels:
        if (c.unit, c.sensor, c.axis) in ident or c.channel in taken:
            continue
        rows.append(c)
        if c.sensor != "mag":
            flags.append(f"{c.unit} {c.sensor} {c.axis} (channel {c.channel}): no identification trial; "
                         "kept from the reference")
    rows.sort(key=lambda c: c.channel)
    diffs = []
    for e in evidence:
        if e.matches_reference:
            continue
        if e.sensor == "mag":
            diffs.append(f"magnetometer {e.axis}: series with offset {e.series_offset}, table 2.3 says "
                         f"{e.reference_channel}")
        elif e.channel != e.reference_channel:
            diffs.append(f"{e.unit} {e.sensor} {e.axis}: channel {e.channel}, table says {e.reference_channel}")
        else:
            diffs.append(f"{e.unit} {e.sensor} {e.axis} (channel {e.channel}): sense {e.sense:+d}, table says "
                         f"{e.reference_sense:+d}")
    seen = {}
    for r in rows:
        if r.channel in seen:
            diffs.append(f"channel {r.channel} identified for both {seen[r.channel]} and {r.unit} {r.sensor} {r.axis}")
        seen[r.channel] = f"{r.unit} {r.sensor} {r.axis}"
    offsets = None
    prof = ref.with_channels(rows)
    if len(mag_axes) == 3:
        offsets = tuple(mag_axes[a] for a in "xyz")
        if len(set(offsets)) < 3:
            diffs.append(f"magnetometer: axes x, y, z identified as series {offsets}; one series for two axes")
        prof = replace(prof, mag_offsets_counts=offsets)
    elif mag_axes:
        flags.append(f"magnetometer: only axes {sorted(mag_axes)} identified; offsets kept from the reference")
    return AxisIdentification(channels=tuple(rows), mag_offsets_counts=offsets, evidence=tuple(evidence),
                              differences=tuple(diffs), flags=tuple(flags), profile=prof)
