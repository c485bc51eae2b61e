"""The validation protocol of manual chapter 5, one trial at a time.

For one trial (a GaitWatch recording and its Qualisys capture):

1. calibrate the GaitWatch recording with the device profile;
2. compute each leg segment's pitch from the markers named by the trial's
   marker set (:mod:`gaitwatch_lib.io.marker_sets`): the segment's inclination
   in its own sagittal plane, whatever the walking direction (triangle method
   where the third marker is there, two-marker segments otherwise; short gaps
   interpolated, long ones left out; a segment whose markers are missing is
   skipped and flagged, the others go on);
3. synchronise the two clocks from the signals (offset and drift,
   :mod:`gaitwatch_lib.validation.synchronisation`), the search bounded by the
   start times in the two files' headers, and resample the marker pitch onto
   the GaitWatch time axis; a refused synchronisation ends the trial with the
   reason and its evidence (``sync_error``), no segment and no metric;
4. estimate every segment's pitch with every method of :mod:`gaitwatch_lib.orientation.leg_pitch`;
   the trunk unit's rate about the vertical (:func:`trunk_vertical_rate`) goes
   to the methods that remove the turns' leak into a leg unit's rate with it
   (:data:`~gaitwatch_lib.orientation.leg_pitch.TURN_COMPENSATED`); a trial
   whose trunk unit has no data says so and runs them without;
5. remove each estimate's static offset against the reference over the first
   quiet standing inside the capture (the IMU and the marker triangle are not
   mounted parallel), as the lab did;
6. score every method against Qualisys, and, for a simulated trial, against
   the simulation's truth: the difference between the two is what the
   reference itself costs.

Everything is in the project's convention (:mod:`gaitwatch_lib.conventions`).
The truth of a simulated trial is read only in step 6 and only when asked.

:func:`validate_trial` raises for files it cannot read;
:func:`validate_trial_flagged` (what the reports and the summary use) turns
every failure of a trial into a result that says what failed, so that a
trial's report is built whatever happened.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gaitwatch_lib.device.profile import calibrate_recording, LEG_UNITS, load_profile
from gaitwatch_lib.errors import GaitWatchError, SynchronisationError
from gaitwatch_lib.io.marker_sets import LAB_MARKER_SET
from gaitwatch_lib.orientation.leg_pitch import METHODS, TURN_COMPENSATED, leg_pitch
from gaitwatch_lib.validation.metrics import agreement, detect_cycles, per_cycle, quiet_period, static_offset_deg
from gaitwatch_lib.io.markers import MarkerData, MarkerNotFoundError
from gaitwatch_lib.io.qualisys import read_markers
from gaitwatch_lib.validation.marker_pitch import segment_pitch
from gaitwatch_lib.validation.gait_events import (ANKLE_FC_OFFSET_S, ANKLE_IC_OFFSET_S, SideEvents, alternating,
    imu_gait_events, marker_gait_events)
from gaitwatch_lib.io.recording import read_recording
from gaitwatch_lib.validation.synchronisation import estimate_sync
from gaitwatch_lib.io.truth import load_truth, truth_contacts

SEGMENTS = LEG_UNITS  #: left_thigh, left_shank, right_thigh, right_shank

#: What makes each experiment hard (shown in its report).
EXPERIMENT_NOTES = {
    "fast_walking": "fast walking: large accelerations at heel strike and in swing disturb the accelerometer "
                    "angle most at the thigh, which moves fastest",
    "jumping": "jumping: landing impacts of several g saturate the +-3 g leg accelerometers and the "
               "+-500 deg/s gyroscopes; the filter must not trust those samples",
    "leg_swing": "leg swing: one leg swings like a pendulum while the other stands; the swinging unit's "
                 "accelerometer sees a large centripetal and tangential acceleration",
    "freezing": "freezing of gait: normal gait interrupted by 3-8 Hz trembling in place and festinating "
                "steps; small fast oscillations the accelerometer angle cannot follow",
    "normal_gait": "normal gait: the reference case of the lab's treadmill study",
}

#: Cycle kind per experiment (for per-cycle metrics).
CYCLE_KIND = {"fast_walking": "stride", "normal_gait": "stride", "freezing": "stride",
              "jumping": "jump", "leg_swing": "swing"}


@dataclass(frozen=True)
class SegmentValidation:
    """One segment of one trial, on the GaitWatch time axis (degrees)."""

    segment: str
    reference_deg: np.ndarray  #: marker pitch, NaN outside the capture and in long gaps
    estimates_deg: dict  #: method -> pitch after static alignment
    static_offsets_deg: dict  #: method -> offset removed
    truth_deg: np.ndarray | None  #: simulation truth (static-aligned like the reference), or None
    gap_fraction: float  #: marker frames still missing after gap filling
    saturated_fraction: float  #: GaitWatch samples with a saturated sensor
    cycles: list  #: (start, stop) sample indices
    gyro_y_dps: np.ndarray = None  #: the calibrated inputs the methods ran on (for tuning)
    acc_xz_g: np.ndarray = None
    acc_saturated: np.ndarray = None
    #: the trunk's rate about the vertical (deg/s), or None; the same array for each segment of a trial
    vertical_rate_dps: np.ndarray = None


@dataclass(frozen=True)
class TrialValidation:
    """The result of :func:`validate_trial`."""

    trial_id: str
    experiment: str
    fs_hz: float
    time_s: np.ndarray
    sync: object  #: SyncResult or None
    quiet: slice
    segments: dict  #: segment -> SegmentValidation
    skipped: dict  #: segment -> reason
    problems: list = field(default_factory=list)
    truth_sync: dict | None = None  #: true offset_s, drift_ppm of a simulated trial
    subject: str = ""
    sync_error: object = None  #: the SynchronisationError of a refused synchronisation (with ``evidence``)
    marker_notes: dict = field(default_factory=dict)  #: segment -> how its pitch was found (two-marker, ...)
    #: side ('left', 'right') -> {"imu": SideEvents or None, "markers": SideEvents or None (GaitWatch clock),
    #: "markers_note": str, "capture_s": (start, end) of the capture or None, "truth_ic_s",
    #: "truth_fc_s": ndarray or None}, see :func:`trial_events`
    events: dict = field(default_factory=dict)

    @property
    def validated(self) -> bool:
        """True when the trial was synchronised and at least one segment compared."""
        return self.sync is not None and bool(self.segments)

    def status(self) -> str:
        """One line: validated, or what stopped the trial."""
        if self.validated:
            return f"validated: {len(self.segments)} segment(s) compared"
        if self.sync_error is not None:
            return f"not validated: synchronisation refused: {self.sync_error}"
        failed = [p for p in self.problems if p.startswith("failed:")]
        if failed:
            return f"not validated: {failed[0][len('failed: '):]}"
        return "not validated: no segment could be compared" + (f" ({'; '.join(self.problems)})"
                                                                 if self.problems else "")

    def metrics_rows(self, scored=None) -> list[dict]:
        """One row per segment x method x reference ('qualisys', 'truth')."""
        rows = []
        for seg, sv in self.segments.items():
            for method, est in sv.estimates_deg.items():
                refs = [("qualisys", sv.reference_deg)] + ([("truth", sv.truth_deg)] if sv.truth_deg is not None else [])
                for ref_name, ref in refs:
                    m = agreement(est, ref, mask=scored)
                    rows.append({"experiment": self.experiment, "trial": self.trial_id, "segment": seg,
                                 "method": method, "reference": ref_name, **m.as_dict(),
                                 "static_offset_deg": sv.static_offsets_deg[method],
                                 "gap_fraction": sv.gap_fraction, "saturated_fraction": sv.saturated_fraction})
        return rows

    def metrics(self, scored=None):
        """:meth:`metrics_rows` as a pandas DataFrame (with its columns even when there is no row)."""
        import pandas as pd

        rows = self.metrics_rows(scored)
        if rows:
            return pd.DataFrame(rows)
        cols = ["experiment", "trial", "segment", "method", "reference", *agreement([0.0], [0.0]).as_dict(),
                "static_offset_deg", "gap_fraction", "saturated_fraction"]
        return pd.DataFrame(columns=cols)

    def cycle_rows(self, method: str) -> list[dict]:
        """Per-cycle metrics of one method against Qualisys, every segment."""
        out = []
        for seg, sv in self.segments.items():
            for row in per_cycle(sv.estimates_deg[method], sv.reference_deg, sv.cycles):
                out.append({"segment": seg, "method": method, "cycle_kind": CYCLE_KIND.get(self.experiment, "cycle"),
                            **row})
        return out


def _truth(trial):
    if trial.truth is None:
        return None

    return load_truth(trial.truth)


def _header_offset_s(rec, markers):
    """The capture's start minus the GaitWatch start by the two files' own clocks (s), or None."""
    t_gw, t_qs = rec.header.start, markers.timestamp
    if t_gw is None or t_qs is None:
        return None
    return (t_qs - t_gw).total_seconds()


def _flat_units(sig, segments, fs_hz: float) -> dict:
    """Leg units whose gyroscope and accelerometer are constant (a unit without data): segment -> reason."""
    out = {}
    for seg in segments:
        w, a = sig.gyro_dps[seg][:, 1], sig.acc_g[seg][:, [0, 2]]
        if w.size < fs_hz or (np.nanstd(w) < 0.05 and np.all(np.nanstd(a, axis=0) < 1e-4)):
            out[seg] = "no data from the unit (its gyroscope and accelerometer channels are constant)"
    return out


def trunk_vertical_rate(sig) -> tuple:
    """The trunk unit's rate about the vertical (deg/s, shape (n,)) and None, or None and why it has none.

    From the calibrated trunk gyroscope and accelerometer
    (:func:`gaitwatch_lib.orientation.pitch.turn_crosstalk.vertical_rate_dps`);
    a trunk unit whose channels are constant or not finite has none.
    """
    from gaitwatch_lib.orientation.pitch.turn_crosstalk import vertical_rate_dps

    g, a = sig.gyro_dps.get("trunk"), sig.acc_g.get("trunk")
    if g is None or a is None:
        return None, "the profile maps no trunk gyroscope or accelerometer"
    if not np.isfinite(g).any() or np.all(np.nanstd(g, axis=0) < 0.05):
        return None, "the trunk unit's gyroscope channels are constant (no data)"
    try:
        return vertical_rate_dps(g, a, sig.fs_hz), None
    except ValueError as exc:
        return None, f"the trunk unit gives no vertical: {exc}"


#: The end of the quiet standing left out of the static alignment, before the motion starts (s).
_QUIET_MARGIN_S = 0.5


def _capture_quiet(rates, fs_hz: float, inside) -> slice:
    """The first quiet standing inside the capture (for the static alignment), without its last 0.5 s."""
    masked = [np.where(inside, r, np.nan) for r in rates]
    q = quiet_period(masked, fs_hz)
    margin = int(round(_QUIET_MARGIN_S * fs_hz))
    if q.stop - q.start - margin >= fs_hz:  # keep at least 1 s
        q = slice(q.start, q.stop - margin)
    return q


def _find_label(labels, names) -> str | None:
    """The capture's label whose last part (after a ``Subject:`` prefix) is one of ``names`` (any case)."""
    want = {n.lower() for n in names}
    for lab in labels:
        if str(lab).split(":")[-1].lower() in want:
            return lab
    return None


def capture_gait_events(markers: MarkerData, side: str, marker_set, **options) -> SideEvents:
    """One leg's marker events in a capture: heel and toe markers if it has them, else the ankle.

    Parameters
    ----------
    markers : MarkerData
        The capture (lab frame mm, Z up; see :mod:`gaitwatch_lib.conventions`).
    side : {"left", "right"}
    marker_set : MarkerSet
        Names the pelvis markers and the shank's lower (ankle) marker
        (:mod:`gaitwatch_lib.io.marker_sets`).
    **options
        Passed to :func:`~gaitwatch_lib.validation.gait_events.marker_gait_events`.

    Returns
    -------
    SideEvents
        On the capture's own clock (s from its first frame); ``source`` names
        the markers used. With the shank's lower marker as the ankle, the
        events are shifted by :data:`~gaitwatch_lib.validation.gait_events.ANKLE_IC_OFFSET_S` and
        :data:`~gaitwatch_lib.validation.gait_events.ANKLE_FC_OFFSET_S` unless ``options`` set them.

    Raises
    ------
    ValueError
        ``side`` not left or right, or no pelvis pair or ankle marker in the capture.

    Notes
    -----
    Heel and toe markers are found by the usual labels (``LHEE``, ``RTOE``,
    ``left_heel``, with or without a ``Subject:`` prefix); Zeni et al. 2008
    use them. Without them the ankle marker stands for both, a substitute
    whose extremes lag the foot's: the lags are the constants above.
    """
    if side not in ("left", "right"):
        raise ValueError(f"side={side!r}: must be 'left' or 'right'")
    s = side[0].upper()
    heel = _find_label(markers.labels, [f"{s}HEE", f"{s}HEEL", f"{side}_heel"])
    toe = _find_label(markers.labels, [f"{s}TOE", f"{side}_toe"])
    pelvis = getattr(marker_set, "pelvis", None)
    if not pelvis or any(p not in markers.labels for p in pelvis):
        raise ValueError(f"marker_set {getattr(marker_set, 'name', marker_set)!r}: pelvis {pelvis!r} not in the "
                         f"capture's labels; the walking direction needs a left and a right pelvis marker")
    if heel and toe:
        ic, fc, src = markers.marker(heel), markers.marker(toe), f"markers: heel {heel}, toe {toe}"
    else:
        ankle = marker_set.segment(f"{side}_shank").lower
        if ankle not in markers.labels:
            raise ValueError(f"no heel/toe markers and the ankle marker {ankle!r} is not in the capture")
        ic = fc = markers.marker(ankle)
        src = f"markers: ankle {ankle} (no heel/toe markers)"
        options = {"ic_offset_s": ANKLE_IC_OFFSET_S, "fc_offset_s": ANKLE_FC_OFFSET_S, **options}
    t = np.arange(markers.n_frames) / markers.rate_hz
    return marker_gait_events(t, ic, fc, markers.marker(pelvis[0]), markers.marker(pelvis[1]), source=src, **options)


def trial_events(sig, skipped: dict, truth=None, markers=None, marker_set=None, sync=None) -> dict:
    """Each leg's gait events of a trial, from its shank unit, from the markers and from the truth.

    Parameters
    ----------
    sig : CalibratedSignals
        The calibrated recording (:func:`~gaitwatch_lib.device.profile.calibrate_recording`).
    skipped : dict
        Segments without data (their side gets no IMU events).
    truth : dict, optional
        A simulated trial's truth document (:func:`~gaitwatch_lib.io.truth.load_truth`).
    markers : MarkerData, optional
    marker_set : MarkerSet, optional
    sync : SyncResult, optional
        Maps the capture's clock onto the GaitWatch's; without it no marker events.

    Returns
    -------
    dict
        The layout of :attr:`TrialValidation.events`: times in s on the
        GaitWatch clock. IMU events (:func:`~gaitwatch_lib.validation.gait_events.imu_gait_events`)
        and marker events (:func:`capture_gait_events`)
        are kept only where the two legs alternate (walking). Frames and signs:
        see :mod:`gaitwatch_lib.conventions`.
    """
    imu, mk, notes = {}, {}, {}
    for side in ("left", "right"):
        seg = f"{side}_shank"
        imu[side] = None if seg in skipped else imu_gait_events(
            sig.gyro_dps[seg][:, 1], sig.fs_hz, sig.acc_g[seg][:, [0, 2]], t0_s=float(sig.time_s[0]))
        mk[side], notes[side] = None, "no synchronisation" if sync is None else ""
        if sync is not None and markers is not None:
            try:
                ev = capture_gait_events(markers, side, marker_set)
            except (MarkerNotFoundError, ValueError, KeyError) as exc:
                notes[side] = f"no marker events: {exc}"
            else:
                mk[side] = SideEvents(sync.to_gaitwatch_time(ev.ic_s), sync.to_gaitwatch_time(ev.fc_s),
                                      ev.mid_swing_s, ev.source, ev.dropped_in_turns)
                notes[side] = f"{ev.source}; {ev.dropped_in_turns} event(s) dropped in turns"
    span = None
    if sync is not None and markers is not None:
        span = tuple(float(x) for x in sync.to_gaitwatch_time([0.0, (markers.n_frames - 1) / markers.rate_hz]))
    out = {}
    for side, other in (("left", "right"), ("right", "left")):
        row = {}
        for key, evs in (("imu", imu), ("markers", mk)):
            ev, ot = evs[side], evs[other]
            row[key] = ev if ev is None or ot is None else alternating(ev, ot)
        ic, fc = truth_contacts(truth, side) if truth is not None else (None, None)
        out[side] = {**row, "markers_note": notes[side], "capture_s": span, "truth_ic_s": ic, "truth_fc_s": fc}
    return out


def validate_trial(trial, profile, methods=METHODS, *, max_gap_s: float = 0.1, marker_method: str = "triangle",
                   plane: str = "segment", forward_axis="+x", with_truth: bool = True,
                   method_params: dict | None = None) -> TrialValidation:
    """Run the validation protocol on one trial (see the module docstring).

    Parameters
    ----------
    trial : study_manifest.Trial
        Its ``markers`` (a :class:`~gaitwatch_lib.io.marker_sets.MarkerSet`) name each
        segment's markers; the lab's own set when it has none.
    profile : DeviceProfile
    methods : sequence of str
        Methods of :mod:`gaitwatch_lib.orientation.leg_pitch` to run.
    max_gap_s : float, default 0.1
        Marker gaps up to this length are interpolated; longer ones are excluded.
    marker_method : {"triangle", "line"}
    plane : {"segment", "lab"}, default "segment"
        The marker pitch in each segment's own sagittal plane (the angle the
        leg unit measures, whatever the walking direction), or the manual's
        projection on the lab's fixed plane of ``forward_axis`` (for comparison).
    forward_axis : str, default "+x"
        The lab's walking direction: used by ``plane="lab"`` and, for a
        two-marker segment without neighbour or pelvis markers, as the last
        resort for the medio-lateral axis (said in ``marker_notes``).
    with_truth : bool, default True
        Also compare with the simulation's truth when the trial has one.
    method_params : dict, optional
        ``method -> dict`` of keyword parameters (e.g. tuned on other trials).

    Returns
    -------
    TrialValidation
        ``problems`` lists what was flagged (skipped segments, a drift fixed
        at zero, high gap fractions); when synchronisation is refused the
        result has no segments, the reason in ``problems`` and the error (with
        its evidence) in ``sync_error``.

    Raises
    ------
    FileFormatError, OSError
        A file that cannot be read (:func:`validate_trial_flagged` reports it instead).
    """
    method_params = method_params or {}
    rec = read_recording(trial.gaitwatch)
    sig = calibrate_recording(rec, profile)
    fs = sig.fs_hz
    n = rec.n_samples
    t = sig.time_s
    markers = read_markers(trial.qualisys)
    marker_set = getattr(trial, "markers", None) or LAB_MARKER_SET
    flat = _flat_units(sig, SEGMENTS, fs)
    problems, skipped, notes = [], dict(flat), {}
    for seg, why in skipped.items():
        problems.append(f"{seg} skipped: {why}")
    if not (20.0 <= markers.rate_hz <= 2000.0):
        problems.append(f"{trial.qualisys.name}: Qualisys frame rate {markers.rate_hz} Hz is unexpected "
                        "(20-2000 Hz); check the export")
    mpitch = {}
    for seg in SEGMENTS:
        if seg in skipped:
            continue
        try:
            mp = segment_pitch(markers, seg, method=marker_method, max_gap_s=max_gap_s, forward_axis=forward_axis,
                               plane=plane, marker_set=marker_set)
        except (MarkerNotFoundError, ValueError, KeyError) as exc:
            skipped[seg] = f"markers: {exc}"
            problems.append(f"{seg} skipped: {exc}")
            continue
        if mp.missing_fraction > 0.5:
            skipped[seg] = f"markers missing in {mp.missing_fraction:.0%} of the frames"
            problems.append(f"{seg} skipped: markers missing in {mp.missing_fraction:.0%} of the frames")
            continue
        if plane == "segment" and mp.ml_source.get("third", 0.0) < 1.0:
            notes[seg] = mp.describe()
        mpitch[seg] = mp
    rates = {seg: sig.gyro_dps[seg][:, 1] for seg in SEGMENTS}
    truth = _truth(trial) if with_truth else None
    truth_sync = None
    if truth is not None:
        truth_sync = {"offset_s": truth["qualisys_clock"]["offset_s"], "drift_ppm": truth["qualisys_clock"]["drift_ppm"]}

    def refused(exc):
        problems.append(f"synchronisation failed: {exc}")
        return TrialValidation(trial.id, trial.experiment, fs, t, None, slice(0, 0), {}, skipped, problems,
                               truth_sync, trial.subject, sync_error=exc, marker_notes=notes,
                               events=trial_events(sig, flat, truth))

    vertical, why = trunk_vertical_rate(sig)
    if vertical is None:
        problems.append(f"turns not compensated ({', '.join(TURN_COMPENSATED)}): {why}")
    if not mpitch:
        return refused(SynchronisationError(
            f"no segment has a marker pitch to synchronise on (the capture {trial.qualisys.name} has the labels "
            f"{list(markers.labels)}; the marker set {marker_set.name!r} needs {list(marker_set.labels)})"))
    try:
        sync = estimate_sync({s: rates[s] for s in mpitch}, fs, {s: mp.pitch_deg for s, mp in mpitch.items()},
                             markers.rate_hz, header_offset_s=_header_offset_s(rec, markers))
    except SynchronisationError as exc:
        return refused(exc)
    if not sync.drift_constrained:
        problems.append(f"drift fixed at 0 ppm: {sync.drift_note}")
    t_capture = sync.to_gaitwatch_time(np.array([0.0, (markers.n_frames - 1) / markers.rate_hz]))
    inside = (t >= t_capture[0]) & (t <= t_capture[1])
    try:
        quiet = _capture_quiet([rates[s] for s in SEGMENTS], fs, inside)
    except ValueError as exc:
        problems.append(f"no quiet standing inside the capture for the static alignment: {exc}; the first 2 s "
                        "of the capture are used")
        first = int(np.argmax(inside)) if inside.any() else 0
        quiet = slice(first, first + int(2 * fs))
    segs = {}
    for seg, mp in mpitch.items():
        ref = sync.resample(mp.time_s, mp.pitch_deg, t)
        w, a = sig.gyro_dps[seg][:, 1], sig.acc_g[seg][:, [0, 2]]
        sat = sig.saturated[f"{seg}/acc"] | sig.saturated[f"{seg}/gyro"]
        ests, offs = {}, {}
        for method in methods:
            est = leg_pitch(method, w, a, fs, saturated=sig.saturated[f"{seg}/acc"], vertical_rate_dps=vertical,
                            **method_params.get(method, {}))
            try:
                off = static_offset_deg(est, ref, quiet)
            except ValueError:
                off = 0.0
            ests[method] = est - off
            offs[method] = off
        tr = None
        if truth is not None:
            tr = np.asarray(truth["arrays"][f"pitch_deg/{seg}"], dtype=float)[:n]
            try:
                tr = tr + static_offset_deg(ref, tr, quiet)  # the same static alignment as the estimates
            except ValueError:
                pass
        gap = float(np.mean(~np.isfinite(ref[inside]))) if inside.any() else 1.0
        if gap > 0.1:
            problems.append(f"{seg}: {gap:.0%} of the overlap has no marker pitch (long gaps)")
        segs[seg] = SegmentValidation(seg, ref, ests, offs, tr, gap, float(sat.mean()), detect_cycles(w, fs),
                                      w, a, sig.saturated[f"{seg}/acc"], vertical)
    return TrialValidation(trial.id, trial.experiment, fs, t, sync, quiet, segs, skipped, problems, truth_sync,
                           trial.subject, marker_notes=notes,
                           events=trial_events(sig, flat, truth, markers, marker_set, sync))


def validate_trial_flagged(trial, profile, methods=METHODS, **options) -> TrialValidation:
    """:func:`validate_trial`, or, when a file cannot be read, a result that says so (no segments).

    Every failure of a trial thus ends in a result a report can explain:
    a refused synchronisation (``sync_error``), missing markers (``skipped``),
    or an unreadable file (``problems`` starting with ``"failed: "``).
    """
    try:
        return validate_trial(trial, profile, methods, **options)
    except (GaitWatchError, OSError, ValueError, KeyError) as exc:
        return TrialValidation(trial.id, trial.experiment, float("nan"), np.zeros(0), None, slice(0, 0), {}, {},
                               [f"failed: {exc}"], None, trial.subject)


def sync_numbers(tv, truth: bool = True) -> dict:
    """The synchronisation's numbers for a report: offset, drift (and its SE), correlation; {} if refused.

    With ``truth`` and a simulated trial, also the true offset and drift and
    the offset's error in GaitWatch samples.
    """
    s = tv.sync
    if s is None:
        return {}
    out = {"offset_s": s.offset_s, "drift_ppm": s.drift_ppm}
    if getattr(s, "drift_constrained", True):
        out["drift_se_ppm"] = getattr(s, "drift_se_ppm", float("nan"))
    out.update(correlation=s.correlation, peak_margin=s.peak_margin)
    if truth and tv.truth_sync:
        out.update(true_offset_s=tv.truth_sync["offset_s"], true_drift_ppm=tv.truth_sync["drift_ppm"],
                   **sync_truth_errors(tv))
    return out


def sync_truth_errors(tv) -> dict:
    """Offset error (ms and GaitWatch samples) and drift error (ppm) against a simulated trial's truth; {} otherwise."""
    if tv.sync is None or not tv.truth_sync:
        return {}
    d_off = tv.sync.offset_s - tv.truth_sync["offset_s"]
    return {"offset_error_ms": 1e3 * d_off, "offset_error_gw_samples": d_off * tv.fs_hz,
            "drift_error_ppm": tv.sync.drift_ppm - tv.truth_sync["drift_ppm"]}


def rmse_table(metrics, reference: str = "qualisys", value: str = "rmse_deg"):
    """Segments x methods table of one metric against one reference (pandas DataFrame)."""
    d = metrics[metrics["reference"] == reference]
    return d.pivot_table(index="segment", columns="method", values=value, sort=False).round(2)


def trial_heading(trial) -> str:
    """Markdown heading and note for a trial's report."""
    note = EXPERIMENT_NOTES.get(trial.experiment, "")
    return (f"## {trial.experiment.replace('_', ' ').capitalize()}: trial `{trial.id}`\n\n"
            f"Subject {trial.subject}. What makes this experiment hard: {note}.")


def find_trial(study, trial_id: str = "", experiment: str = ""):
    """The trial ``trial_id``, else the first trial of ``experiment``."""
    if trial_id:
        return study.trial(trial_id)
    trials = study.trials_of(experiment)
    if not trials:
        raise KeyError(f"study {study.name!r} has no {experiment!r} trial")
    return trials[0]


def load_truth_pitch(trial, segment: str, kind: str = "marker_axis"):
    """The simulation's truth for one segment, ``(time_s, pitch_deg)`` on the GaitWatch clock.

    ``kind="marker_axis"``: the axis the markers define, without soft-tissue
    motion; ``kind="imu"``: the IMU's true pitch. ``(None, None)`` for a
    trial without truth (a real recording).
    """
    if kind not in ("marker_axis", "imu"):
        raise ValueError(f"kind={kind!r}: must be 'marker_axis' or 'imu'")
    truth = _truth(trial)
    if truth is None:
        return None, None
    key = f"marker_axis_pitch_deg/{segment}" if kind == "marker_axis" else f"pitch_deg/{segment}"
    return np.asarray(truth["arrays"]["time_s"], float), np.asarray(truth["arrays"][key], float)


def marker_method_errors(trial, markers, sync, max_gap_s: float = 0.1) -> dict:
    """RMSE (deg) of the marker pitch against the marker-axis truth, per segment and way of computing it.

    ``<segment>_<line|triangle>_rmse_deg``: the two-marker line and the
    triangle in the segment's own sagittal plane; ``<segment>_lab_plane_rmse_deg``:
    the triangle projected on the lab's fixed plane (the manual's eq.
    5.1-5.3). Empty for a trial without truth or without synchronisation. The
    comparison is on the GaitWatch clock through ``sync``; it measures what
    soft-tissue motion, marker noise and the choice of plane cost.
    """
    out = {}
    if sync is None:
        return out
    marker_set = getattr(trial, "markers", None) or LAB_MARKER_SET
    for seg in SEGMENTS:
        t_true, p_true = load_truth_pitch(trial, seg)
        if t_true is None:
            return {}
        for name, method, plane in (("line", "line", "segment"), ("triangle", "triangle", "segment"),
                                    ("lab_plane", "triangle", "lab")):
            try:
                mp = segment_pitch(markers, seg, method=method, max_gap_s=max_gap_s, plane=plane,
                                   marker_set=marker_set)
            except (MarkerNotFoundError, ValueError, KeyError):
                continue
            t = sync.to_gaitwatch_time(mp.time_s)
            ref = np.interp(t, t_true, p_true, left=np.nan, right=np.nan)
            out[f"{seg}_{name}_rmse_deg"] = agreement(mp.pitch_deg, ref).rmse_deg
    return out


def load_truth_bias(trial, unit: str, profile=None, axis: str = "y"):
    """The gyroscope bias a filter should find in the calibrated signal, ``(time_s, bias_dps)``.

    The simulation knows the sensor's true bias and the device's true
    constants; calibrated with ``profile`` (which may differ from the truth,
    as the lab's 2013 constants differ from a unit's present ones) the rate
    is ``w_cal = (k_true / k) (w + bias) + (b_true - b) / k``, so the bias
    seen in the calibrated rate is ``(k_true / k) bias + (b_true - b) / k``.
    None for a trial without truth (every real trial).
    """
    truth = _truth(trial)
    if truth is None:
        return None

    arr = truth["arrays"]
    k_axis = "xyz".index(axis)
    b = np.asarray(arr[f"gyro_bias_dps/{unit}"], float)
    b = b[:, k_axis] if b.ndim == 2 else b
    if profile is not None:
        true_prof = load_profile(trial.truth.parent / truth["device_profile"])
        ct, cu = true_prof.gyro[unit][axis], profile.gyro[unit][axis]
        b = ct.k / cu.k * b + (ct.b - cu.b) / cu.k
    return np.asarray(arr["bias_time_s"], float), b
