"""Per-trial time series: ``series/<trial id>.csv`` beside ``summary.csv``.

``summary.csv`` holds one number per trial x segment x method; this module
writes the samples those numbers were computed from, so that a user can
analyse further and a reader can check. Everything comes from one
:class:`gaitwatch_lib.validation.trial.TrialValidation` (the result of
:func:`gaitwatch_lib.validation.trial.validate_trial`), nothing is recomputed
but the ``standing`` flag. Angles are pitch in degrees in the project's
convention (:mod:`gaitwatch_lib.conventions`: a leg segment's inclination
from the vertical in the sagittal plane, 0 deg upright, positive when the
distal end is forward of the proximal end),
as in the trial reports and the manual's chapter 5.

One row per GaitWatch sample of the trial, on the GaitWatch clock; the
columns (``<segment>`` is ``left_thigh``, ``left_shank``, ``right_thigh`` or
``right_shank``, ``<method>`` every method the trial was validated with, e.g.
``kf`` or ``lab-kf``)::

    column                        unit   meaning
    time_s                        s      GaitWatch clock, from the recording's first sample
    standing                      bool   quiet standing: every validated leg unit's pitch rate has a
                                         moving RMS below 15 deg/s over a centred 0.5 s window
    <segment>_qualisys_pitch_deg  deg    marker pitch resampled onto the GaitWatch clock (the
                                         reference of summary.csv); empty (NaN) in long marker gaps
                                         and outside the Qualisys capture
    <segment>_<method>_pitch_deg  deg    the method's pitch after the static alignment
    <segment>_gap                 bool   no marker pitch at this sample although it lies inside the
                                         Qualisys capture
    <segment>_saturated           bool   the unit's accelerometer saturated at this sample

A segment that was skipped (markers missing) has no columns. A trial whose
synchronisation failed (``sync`` is None, no segments) has no file: its
reason is in ``summary.csv``'s neighbour ``paper/table_sync`` and the
console's ``flagged:`` lines. Floats are written with ``%.4f`` (the same bytes
on every run), NaN as an empty field, flags as ``True`` / ``False``; pandas
(``pd.read_csv``) and spreadsheets read the file as it is. The meaning of the
columns (this table) is also written once to ``series/README.txt``; the provenance (inputs
and their SHA-256, library version) is the reports' and ``summary.json``'s:
the series are rewritten exactly when ``summary.csv`` is.

The ``standing`` flag is a threshold on a moving RMS, not an algorithm of the
validation stage, so it lives here (:func:`standing_flag`); it follows the
rule of :func:`gaitwatch_lib.validation.metrics.quiet_period` (which finds only
the first quiet interval, for the static alignment) with a longer window.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gaitwatch_lib.atomic import write_text_atomic

SERIES_DIR = "series"  #: folder beside summary.csv
FLOAT_FORMAT = "%.4f"  #: every float column
STANDING_THRESHOLD_DPS = 15.0  #: moving-RMS limit of the standing flag (deg/s)
STANDING_WINDOW_S = 0.5  #: its centred window (s)


def readme_text() -> str:
    """The text of ``series/README.txt``: what the files are and the table of the module docstring.

    The table has one copy, the docstring; under ``python -OO`` (no
    docstrings) the text points to this module instead.
    """
    table = "    (the table of the columns: the docstring of gaitwatch_lib/reports/series.py)\n"
    if __doc__ is not None:
        table = __doc__.split("columns (``<segment>``", 1)[1].split("::\n\n", 1)[1].split("\n\n", 1)[0] + "\n"
    return f"""\
GaitWatch validation time series: one CSV per trial (<trial id>.csv), one row per GaitWatch sample.
Written by gaitwatch_lib/reports/series.py with summary.csv; a trial whose synchronisation failed has
no file. Floats with {FLOAT_FORMAT}, NaN as an empty field, flags True/False. Pitch in degrees in the
convention of gaitwatch_lib/conventions.py. <segment> is left_thigh, left_shank, right_thigh or
right_shank (a skipped segment has no columns); <method> every method of summary.csv's rows that the
trial was validated with.

{table}"""


def standing_flag(rates_dps, fs_hz: float, threshold_dps: float = STANDING_THRESHOLD_DPS,
                  window_s: float = STANDING_WINDOW_S) -> np.ndarray:
    r"""Quiet standing per sample: every angular rate's centred moving RMS below ``threshold_dps``.

    Parameters
    ----------
    rates_dps : sequence of array_like, each shape (n,)
        Angular rates (deg/s) that must all be quiet, e.g. the leg units'
        pitch rates (gyroscope y, :mod:`gaitwatch_lib.conventions`).
    fs_hz : float
        Sampling rate (Hz), > 0.
    threshold_dps : float, default 15.0
        Moving RMS limit (deg/s), > 0.
    window_s : float, default 0.5
        Length of the centred window (s), > 0; it spans
        ``2 round(window_s fs_hz / 2) + 1`` samples.

    Returns
    -------
    numpy.ndarray of bool, shape (n,)
        True where every rate is quiet. A window holding a NaN rate is not quiet.

    Raises
    ------
    ValueError
        No rate, rates of different lengths, or a parameter not positive and finite.

    Notes
    -----
    For each rate :math:`\omega_u` and the window :math:`W_k` of the
    :math:`m_k` samples around sample :math:`k` (fewer at the ends),

    .. math:: \mathrm{standing}_k = \max_u \sqrt{\tfrac{1}{m_k} \textstyle\sum_{j \in W_k} \omega_{u,j}^2}
              < \mathrm{threshold}

    as in :func:`gaitwatch_lib.validation.metrics.quiet_period`, but per sample.

    Examples
    --------
    Two seconds at rest, then one second of 100 deg/s, at 100 Hz:

    >>> w = np.r_[np.zeros(200), np.full(100, 100.0)]
    >>> print(int(standing_flag([w], 100.0).sum()))  # up to 25 samples before the motion's start
    176
    """
    for name, v in (("fs_hz", fs_hz), ("threshold_dps", threshold_dps), ("window_s", window_s)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"standing_flag: {name}={v!r}; must be positive and finite")
    rates = [np.asarray(r, dtype=float) for r in rates_dps]
    if not rates or any(r.ndim != 1 or r.shape != rates[0].shape for r in rates):
        raise ValueError(f"standing_flag: rates_dps has shapes {[r.shape for r in rates]}; "
                         "expected one or more 1-D arrays of the same length")
    half = int(round(window_s * fs_hz / 2))
    kernel = np.ones(2 * half + 1)
    count = np.convolve(np.ones(rates[0].size), kernel, mode="same")
    quiet = np.ones(rates[0].size, dtype=bool)
    for r in rates:
        bad = ~np.isfinite(r)
        mean_sq = np.convolve(np.where(bad, 0.0, r * r), kernel, mode="same") / count
        quiet &= (np.sqrt(mean_sq) < threshold_dps) & (np.convolve(bad, kernel, mode="same") == 0)
    return quiet


def _inside_capture(tv) -> np.ndarray:
    """GaitWatch samples inside the Qualisys capture: from its first frame to the last marker pitch."""
    t = np.asarray(tv.time_s, dtype=float)
    last = [t[np.flatnonzero(np.isfinite(sv.reference_deg))[-1]] for sv in tv.segments.values()
            if np.isfinite(sv.reference_deg).any()]
    return (t >= tv.sync.offset_s) & (t <= (max(last) if last else t[-1]))


def _column(tv, seg: str, field: str, value, dtype):
    a = np.asarray(value, dtype=dtype) if value is not None else None
    if a is None or a.shape != tv.time_s.shape:
        raise ValueError(f"trial {tv.trial_id!r}: segments[{seg!r}].{field} has shape "
                         f"{None if a is None else a.shape}; expected {tv.time_s.shape} (one value a sample)")
    return a


def series_frame(tv):
    r"""The time series of one validated trial as a DataFrame (columns: the module docstring's table).

    Parameters
    ----------
    tv : gaitwatch_lib.validation.trial.TrialValidation
        A trial with at least one validated segment (``sync`` not None);
        its ``time_s`` (s, shape (n,)), ``fs_hz``, ``sync.offset_s`` and per
        segment ``reference_deg``, ``estimates_deg``, ``gyro_y_dps`` and
        ``acc_saturated`` (each shape (n,)) are used.

    Returns
    -------
    pandas.DataFrame
        n rows; ``time_s``, ``standing``, then per segment (in ``tv.segments``'
        order) ``<segment>_qualisys_pitch_deg``, ``<segment>_<method>_pitch_deg``
        for every method, ``<segment>_gap`` and ``<segment>_saturated``.

    Raises
    ------
    ValueError
        The trial has no segment (synchronisation failed or every segment
        skipped), or a segment's array is not one value per sample.

    Notes
    -----
    The Qualisys capture spans, on the GaitWatch clock, from its first frame
    (``sync.offset_s``) to the last sample with a marker pitch in any segment
    (the capture's end is not stored; a gap at its very end in every segment
    counts as outside). ``<segment>_gap`` is
    :math:`\mathrm{inside}_k \wedge \lnot\mathrm{isfinite}(\mathrm{ref}_k)`;
    its mean over the inside samples is the segment's ``gap_fraction``.
    ``standing`` is :func:`standing_flag` of the validated segments' ``gyro_y_dps``.

    Examples
    --------
    A 4 s trial at 100 Hz (a stand-in with the fields used): the capture
    starts at 0.5 s, a 0.2 s marker gap at 2 s:

    >>> from types import SimpleNamespace as NS
    >>> t = np.arange(400) / 100.0
    >>> ref = np.where(t < 0.5, np.nan, 10.0)
    >>> ref[200:220] = np.nan
    >>> sv = NS(reference_deg=ref, estimates_deg={"kf": ref + 0.5}, gyro_y_dps=np.zeros(400),
    ...         acc_saturated=np.zeros(400, bool))
    >>> tv = NS(trial_id="demo", fs_hz=100.0, time_s=t, sync=NS(offset_s=0.5),
    ...         segments={"left_thigh": sv}, problems=[])
    >>> df = series_frame(tv)
    >>> print(len(df), list(df.columns[2:4]), int(df["left_thigh_gap"].sum()))
    400 ['left_thigh_qualisys_pitch_deg', 'left_thigh_kf_pitch_deg'] 20
    """
    import pandas as pd

    if not tv.segments or tv.sync is None:
        raise ValueError(f"trial {tv.trial_id!r} has no validated segment (synchronisation "
                         f"{'failed' if tv.sync is None else 'found'}; problems: {'; '.join(tv.problems) or 'none'})")
    inside = _inside_capture(tv)
    cols = {"time_s": np.asarray(tv.time_s, dtype=float),
            "standing": standing_flag([_column(tv, s, "gyro_y_dps", sv.gyro_y_dps, float)
                                       for s, sv in tv.segments.items()], tv.fs_hz)}
    for seg, sv in tv.segments.items():
        ref = _column(tv, seg, "reference_deg", sv.reference_deg, float)
        cols[f"{seg}_qualisys_pitch_deg"] = ref
        for method, est in sv.estimates_deg.items():
            cols[f"{seg}_{method}_pitch_deg"] = _column(tv, seg, f"estimates_deg[{method!r}]", est, float)
        cols[f"{seg}_gap"] = inside & ~np.isfinite(ref)
        cols[f"{seg}_saturated"] = _column(tv, seg, "acc_saturated", sv.acc_saturated, bool)
    return pd.DataFrame(cols)


def series_path(out_dir, trial_id: str) -> Path:
    """``<out_dir>/series/<trial_id>.csv``; ``trial_id`` must be a plain file name."""
    if not trial_id or Path(trial_id).name != trial_id or trial_id.startswith("."):
        raise ValueError(f"trial id {trial_id!r}: not usable as a file name (must be non-empty, "
                         "without '/' and not start with '.')")
    return Path(out_dir) / SERIES_DIR / f"{trial_id}.csv"


def _write_readme(series_dir: Path, overwrite: bool) -> None:
    readme = series_dir / "README.txt"
    text = readme_text()
    if not (readme.exists() and readme.read_text(encoding="utf-8") == text):
        write_text_atomic(readme, text, overwrite=overwrite)


def frame_to_csv(frame) -> str:
    """``frame.to_csv(index=False, float_format=FLOAT_FORMAT, lineterminator="\\n")``, the same text, 2x faster.

    Floats are written with :data:`FLOAT_FORMAT` (NaN as an empty field),
    booleans as ``True`` / ``False``; a frame with other columns, or names
    that would need quoting, goes to pandas itself.

    Examples
    --------
    >>> import pandas as pd
    >>> f = pd.DataFrame({"t_s": [0.0, 0.01], "pitch_deg": [np.nan, -1e-9], "gap": [True, False]})
    >>> frame_to_csv(f) == f.to_csv(index=False, float_format=FLOAT_FORMAT, lineterminator="\\n")
    True
    >>> print(frame_to_csv(f), end="")
    t_s,pitch_deg,gap
    0.0000,,True
    0.0100,-0.0000,False
    """
    names = [str(c) for c in frame.columns]
    simple = all(not any(ch in n for ch in ',"\n\r') for n in names)
    cols = []
    for name in frame.columns:
        v = frame[name].to_numpy()
        if v.dtype == bool:
            cols.append(np.where(v, "True", "False").astype(object))
        elif v.dtype == np.float64:
            text = np.array([FLOAT_FORMAT % x for x in v.tolist()], dtype=object)
            text[np.isnan(v)] = ""
            cols.append(text)
        else:
            simple = False
            break
    if not simple or not cols:
        return frame.to_csv(index=False, float_format=FLOAT_FORMAT, lineterminator="\n")
    rows = np.stack(cols, axis=1).tolist()
    return "\n".join([",".join(names)] + [",".join(r) for r in rows]) + "\n"


def write_series(tv, out_dir, overwrite: bool = False) -> Path | None:
    """Write ``<out_dir>/series/<trial id>.csv`` (atomically) and, if absent, ``series/README.txt``.

    Parameters
    ----------
    tv : gaitwatch_lib.validation.trial.TrialValidation
        One validated trial (see :func:`series_frame`).
    out_dir : str or pathlib.Path
        The study's output folder, the one holding ``summary.csv``.
    overwrite : bool, default False
        Replace an existing file (``series/README.txt`` too, when its text differs).

    Returns
    -------
    pathlib.Path or None
        The file written; None (nothing written) for a trial without
        segments (synchronisation failed or every segment skipped).

    Raises
    ------
    FileExistsError
        The file exists and ``overwrite`` is false.

    Examples
    --------
    >>> import tempfile
    >>> from types import SimpleNamespace as NS
    >>> sv = NS(reference_deg=np.full(300, 5.0), estimates_deg={"kf": np.full(300, 5.25)},
    ...         gyro_y_dps=np.zeros(300), acc_saturated=np.zeros(300, bool))
    >>> tv = NS(trial_id="demo", fs_hz=100.0, time_s=np.arange(300) / 100.0, sync=NS(offset_s=0.0),
    ...         segments={"left_shank": sv}, problems=[])
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = write_series(tv, d)
    ...     print(p.name, p.read_text().splitlines()[2])
    demo.csv 0.0100,True,5.0000,5.2500,False,False
    """
    if not tv.segments:
        return None
    path = series_path(out_dir, tv.trial_id)
    text = frame_to_csv(series_frame(tv))
    write_text_atomic(path, text, overwrite=overwrite)
    _write_readme(path.parent, overwrite)
    return path


def write_study_series(validations, out_dir) -> tuple[list[Path], list[Path]]:
    """The series of every trial with segments, replacing the old ones, as ``summary.csv`` is replaced.

    Parameters
    ----------
    validations : sequence of TrialValidation
        Every trial of the study (those without segments get no file).
    out_dir : str or pathlib.Path
        The study's output folder.

    Returns
    -------
    written, removed : list of pathlib.Path
        The files written, and the stale ``series/*.csv`` removed: those of
        trials that now have no segments or are no longer in the study (a
        stale file never stays behind looking current).
    """
    written = [p for p in (write_series(tv, out_dir, overwrite=True) for tv in validations) if p is not None]
    return written, remove_stale_series(written, out_dir)


def remove_stale_series(written, out_dir) -> list[Path]:
    """Write ``series/README.txt`` and remove every ``series/*.csv`` not in ``written``; return those removed."""
    series_dir = Path(out_dir) / SERIES_DIR
    written = {Path(p) for p in written}
    _write_readme(series_dir, overwrite=True)
    removed = sorted(p for p in series_dir.glob("*.csv") if p not in written)
    for p in removed:
        p.unlink()
    return removed
