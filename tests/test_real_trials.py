"""Issue 13's symptoms on simulated trials of the same shape as the real recordings that showed them.

Each test builds a small study (GaitWatch ``.mat`` and QTM ``.mat`` files, no
truth: a real study has none) from a simulated trial changed the way the real
one differed, and runs the protocol as a new user would:

1. a study without truth builds every report (tests/test_study_outputs.py and
   the end-to-end test at the bottom of this file);
2. a thigh with two markers (manual 5.1.1) is compared, not skipped;
3. the subject turns 180 degrees and walks back: synchronised, and the marker
   pitch is the angle the leg unit measures; a refused synchronisation is
   explained, never an AttributeError;
4. a short, mostly-standing capture: the offset is found, the drift is fixed at
   zero and flagged as unconstrained;
5. recordings that do not overlap are refused and add no rows to summary.csv.
"""

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from gaitwatch_lib.device.profile import default_profile
from gaitwatch_lib.io.markers import MarkerData
from gaitwatch_lib.io.qtm_mat import write_qtm_mat
from gaitwatch_lib.io.recording import GaitWatchRecording, make_header, write_gaitwatch_mat
from gaitwatch_lib.simulate.trials import simulate_trial
from gaitwatch_lib.study_manifest import Study, Subject, Trial, load_study, write_study
from gaitwatch_lib.validation import figures as vf
from gaitwatch_lib.validation.trial import sync_numbers, validate_trial, validate_trial_flagged

SEED = 41  # not a seed anything was tuned on


def _turned(mk: MarkerData, t_turn_s: float, turn_s: float = 2.0) -> MarkerData:
    """The capture as if the subject turned 180 deg about the vertical at ``t_turn_s`` (capture clock).

    Every marker of a frame is rotated about the vertical through the frame's
    hip-marker centre by a heading that ramps smoothly from 0 to 180 deg: the
    same body motion, walking the other way after the turn. The segments'
    own sagittal pitch is unchanged; their projection on the lab's fixed
    plane is not.
    """
    t = np.arange(mk.n_frames) / mk.rate_hz
    x = np.clip((t - t_turn_s) / turn_s, 0.0, 1.0)
    psi = np.pi * (3 * x ** 2 - 2 * x ** 3)
    p = np.array(mk.positions_mm)
    hips = [mk.labels.index(lab) for lab in ("left_hip", "right_hip", "back_hip")]
    centre = np.nanmean(p[hips], axis=0)  # (n_frames, 3)
    centre = pd.DataFrame(centre).interpolate(limit_direction="both").to_numpy()
    c, s = np.cos(psi), np.sin(psi)
    d = p - centre[None]
    out = p.copy()
    out[..., 0] = centre[None, :, 0] + c * d[..., 0] - s * d[..., 1]
    out[..., 1] = centre[None, :, 1] + s * d[..., 0] + c * d[..., 1]
    return replace(mk, positions_mm=out, path=None)


def _without(mk: MarkerData, labels) -> MarkerData:
    keep = [i for i, lab in enumerate(mk.labels) if lab not in labels]
    return replace(mk, labels=tuple(mk.labels[i] for i in keep), positions_mm=mk.positions_mm[keep],
                   residuals_mm=None if mk.residuals_mm is None else mk.residuals_mm[keep], path=None)


def _frames(mk: MarkerData, n: int) -> MarkerData:
    return replace(mk, positions_mm=mk.positions_mm[:, :n],
                   residuals_mm=None if mk.residuals_mm is None else mk.residuals_mm[:, :n], path=None)


def _study(tmp_path, trials) -> Study:
    """Write (trial id, experiment, recording, markers) tuples as a study without truth."""
    out = []
    for k, (tid, exp, rec, mk) in enumerate(trials):
        gw = write_gaitwatch_mat(rec, tmp_path / "gaitwatch" / f"GaitWatch_{k + 1:04d}.mat")
        q = tmp_path / "qualisys" / f"{tid}.mat"
        write_qtm_mat(mk, q)
        out.append(Trial(id=tid, subject="P01", experiment=exp, gaitwatch=gw, qualisys=q))
    st = Study(name="real-shaped", root=tmp_path, device_profile="default", subjects=(Subject("P01"),),
               trials=tuple(out))
    write_study(st, tmp_path / "study.toml")
    return load_study(tmp_path / "study.toml")


@pytest.fixture(scope="module")
def walk():
    """A 30-s normal-gait trial of the classic simulator: recording, capture, truth."""
    return simulate_trial("normal_gait", SEED, duration_s=30.0)


def test_two_marker_thigh_is_compared_not_skipped(walk, tmp_path):
    rec, mk, truth = walk
    st = _study(tmp_path, [("two_markers", "normal_gait", rec, _without(mk, ("left_back_thigh",)))])
    tv = validate_trial(st.trials[0], default_profile(), ["kf"])
    assert "left_thigh" in tv.segments, tv.problems
    assert "left_thigh" in tv.marker_notes and "two-marker" in tv.marker_notes["left_thigh"]
    assert not any("left_back_thigh" in p for p in tv.problems)


def test_a_180_degree_turn_is_synchronised_and_keeps_the_pitch(walk, tmp_path):
    rec, mk, truth = walk
    turned = _turned(mk, t_turn_s=14.0)
    st = _study(tmp_path, [("turn", "normal_gait", rec, turned)])
    tv = validate_trial(st.trials[0], default_profile(), ["kf"])
    assert tv.validated, tv.status()
    assert abs(tv.sync.offset_s - truth["qualisys_offset_s"]) * tv.fs_hz <= 1.0
    # the fixed-plane projection is another angle after the turn: refused, or far off
    lab = validate_trial_flagged(st.trials[0], default_profile(), ["kf"], plane="lab")
    if lab.validated:
        late = tv.time_s > truth["qualisys_offset_s"] + 17.0
        for seg in lab.segments:
            own, fixed = tv.segments[seg].reference_deg[late], lab.segments[seg].reference_deg[late]
            ok = np.isfinite(own) & np.isfinite(fixed)
            assert np.sqrt(np.mean((own[ok] - fixed[ok]) ** 2)) > 5.0
    else:
        assert lab.sync_error is not None


def test_a_refused_synchronisation_is_explained_with_its_evidence(walk, tmp_path):
    rec, mk, truth = walk
    # the fixed-plane pitch after a turn (or any capture that does not match) gives a refusal or a
    # result; a capture of another trial's motion is refused: the report still draws and says why
    other = simulate_trial("leg_swing", SEED + 1, duration_s=30.0)[1]
    st = _study(tmp_path, [("mismatch", "normal_gait", rec, other)])
    tv = validate_trial_flagged(st.trials[0], default_profile(), ["kf"])
    assert not tv.validated and tv.sync_error is not None
    assert "synchronisation refused" in tv.status()
    assert sync_numbers(tv) == {}
    assert tv.metrics().empty and "rmse_deg" in tv.metrics().columns
    for fig in (vf.plot_xcorr(tv), vf.plot_sync_evidence(tv), vf.plot_bland_altman(tv),
                vf.plot_all_segments(tv), vf.plot_alignment(tv, "left_shank"),
                vf.plot_rmse_bars(tv.metrics(), "qualisys")):
        assert fig.axes


def test_a_short_mostly_standing_capture_fixes_the_drift_and_says_so(tmp_path):
    rec, mk, truth = simulate_trial("normal_gait", SEED, duration_s=30.0, qualisys_offset_s=1.5,
                                    qualisys_drift_ppm=40.0)
    walking_starts = truth["quiet_standing_s"] - truth["qualisys_offset_s"]  # capture clock
    n = int((walking_starts + 4.0) * mk.rate_hz)  # about 4 s of walking
    st = _study(tmp_path, [("short", "normal_gait", rec, _frames(mk, n))])
    tv = validate_trial(st.trials[0], default_profile(), ["kf"])
    assert tv.validated, tv.status()
    assert abs(tv.sync.offset_s - 1.5) * tv.fs_hz <= 1.0
    assert tv.sync.drift_constrained is False and tv.sync.drift_ppm == 0.0
    assert any("drift fixed at 0" in p for p in tv.problems)


def _apart(seed: int):
    """A GaitWatch recording of 0-12 s and a capture that starts at 15 s GaitWatch time (no overlap)."""
    rec, mk, truth = simulate_trial("normal_gait", seed, duration_s=30.0)
    n12 = int(12 * rec.fs_hz)
    short = GaitWatchRecording(header=make_header(n12, int(rec.fs_hz), start=rec.header.start, file_number=3),
                               counts=rec.counts[:n12])
    k0 = int(np.ceil((15.0 - truth["qualisys_offset_s"]) * mk.rate_hz))
    late = replace(mk, positions_mm=mk.positions_mm[:, k0:], path=None,
                   residuals_mm=None if mk.residuals_mm is None else mk.residuals_mm[:, k0:])
    return short, late


@pytest.mark.parametrize("seed", [1, 2, 5])  # the library before issue 13 "synchronised" all three
def test_recordings_that_do_not_overlap_are_refused(tmp_path, seed):
    # before: offset ~5.1 s, drift -8,228 / -8,430 / -527 ppm, no window of evidence, 4 segments scored
    st = _study(tmp_path, [("apart", "normal_gait", *_apart(seed))])
    tv = validate_trial_flagged(st.trials[0], default_profile(), ["kf"])
    assert not tv.validated and tv.sync_error is not None, tv.status()
    assert tv.metrics_rows() == []


def test_study_run_on_a_real_shaped_study_builds_every_report(walk, tmp_path):
    """No truth, no manoeuvres; a turn, a two-marker thigh, a capture with the lab's own marker labels
    (a [markers] table) and recordings that do not overlap: exit 0, every report built (the refused
    trial's says what failed), series/ written, no rows of the refused trial."""
    from gaitwatch_lib.io.marker_sets import propose_marker_set
    from gaitwatch_lib.reports.jobs import run_study

    rec, mk, truth = walk
    apart_rec, apart_mk = _apart(1)
    own = _relabelled(mk)
    st = _study(tmp_path / "study", [
        ("P01_turn", "normal_gait", rec, _turned(mk, t_turn_s=14.0)),
        ("P01_two_markers", "normal_gait", rec, _without(mk, ("left_back_thigh", "right_back_thigh"))),
        ("P01_own_labels", "normal_gait", rec, own),
        ("P01_apart", "normal_gait", apart_rec, apart_mk)])
    ms = propose_marker_set(own.labels).marker_set
    st = replace(st, trials=tuple(replace(t, markers=ms) if t.id == "P01_own_labels" else t for t in st.trials))
    manifest = write_study(st, tmp_path / "study" / "with_markers.toml")
    out = tmp_path / "out"
    assert run_study(manifest, out, workers=2) == 0
    built = {p.stem for p in out.glob("*.html")} - {"index"}
    assert built == {"device", "orientation", "qualisys"} | {f"trial_{t.id}" for t in st.trials}
    assert "synchronisation refused" in (out / "trial_P01_apart.html").read_text()
    summary = pd.read_csv(out / "summary.csv")
    assert set(summary["trial"]) == {"P01_turn", "P01_two_markers", "P01_own_labels"}
    assert {p.name for p in (out / "series").glob("*.csv")} == {"P01_turn.csv", "P01_two_markers.csv",
                                                                "P01_own_labels.csv"}
    series = pd.read_csv(out / "series" / "P01_turn.csv")
    assert {"time_s", "left_thigh_qualisys_pitch_deg", "left_thigh_kf_pitch_deg"} <= set(series.columns)
    # the paper's outputs without truth: strides of the walking trials (events from the shank IMUs), the
    # agreement table and the Bland-Altman figure; the refused trial adds no strides either
    strides = pd.read_csv(out / "strides.csv")
    assert set(strides["trial"]) <= set(summary["trial"]) and "P01_turn" in set(strides["trial"])
    walk = strides[strides["scored"]]
    assert len(walk) and walk["events"].str.startswith("IC to IC, imu").all() and walk["bout_edge"].any()
    agreement = pd.read_csv(out / "paper" / "table_agreement.csv")
    assert set(agreement["Experiment"]) == {"normal gait"} and agreement["Bias (deg)"].notna().all()
    assert (out / "paper" / "fig_bland_altman.pdf").stat().st_size > 0


def _relabelled(mk: MarkerData, prefix: str = "Subject01:") -> MarkerData:
    """The capture with the labels a lab of its own would use (upper case, QTM's subject prefix)."""
    return replace(mk, labels=tuple(prefix + lab.upper() for lab in mk.labels), path=None)


def test_a_study_with_its_own_marker_labels_is_validated_through_its_marker_set(walk, tmp_path):
    from gaitwatch_lib.io.marker_sets import propose_marker_set

    rec, mk, truth = walk
    own = _relabelled(mk)
    # the lab's set under other names: gaitwatch inspect / study init propose it from the labels
    proposal = propose_marker_set(own.labels)
    assert proposal is not None and proposal.marker_set.segment("left_thigh").lower == "Subject01:LEFT_LO_THIGH"
    st = _study(tmp_path, [("own_labels", "normal_gait", rec, own)])
    plain = validate_trial_flagged(st.trials[0], default_profile(), ["kf"])
    assert not plain.validated and "Subject01:LEFT_LO_THIGH" in plain.status()  # says which labels it has
    ms = proposal.marker_set  # what study init writes into study.toml for these captures
    st2 = replace(st, trials=(replace(st.trials[0], markers=ms),))
    write_study(st2, tmp_path / "with_markers.toml")
    tr = load_study(tmp_path / "with_markers.toml").trials[0]
    assert tr.markers.segment("left_shank").third == "Subject01:LEFT_BACK_SHANK"
    tv = validate_trial(tr, default_profile(), ["kf"])
    ref = validate_trial(_study(tmp_path / "lab", [("lab_labels", "normal_gait", rec, mk)]).trials[0],
                         default_profile(), ["kf"])
    assert tv.validated and set(tv.segments) == set(ref.segments)
    for seg in tv.segments:
        np.testing.assert_array_equal(tv.segments[seg].reference_deg, ref.segments[seg].reference_deg)


def test_a_unit_without_data_is_skipped_and_said(walk, tmp_path):
    rec, mk, truth = walk
    counts = np.array(rec.counts)
    channels = [c.channel for c in default_profile().channels if c.unit == "left_shank"]
    assert len(channels) == 3  # gyro Y, acc X and Z
    for ch in channels:
        counts[:, ch - 1] = counts[0, ch - 1]  # a unit that sends one constant value (unplugged)
    dead = GaitWatchRecording(header=rec.header, counts=counts)
    st = _study(tmp_path, [("dead_unit", "normal_gait", dead, mk)])
    tv = validate_trial(st.trials[0], default_profile(), ["kf"])
    assert "left_shank" in tv.skipped and "no data from the unit" in tv.skipped["left_shank"]
    assert tv.validated and "left_shank" not in tv.segments


def test_a_trunk_unit_without_data_leaves_the_turns_uncompensated_and_says_so(walk, tmp_path):
    rec, mk, truth = walk
    counts = np.array(rec.counts)
    channels = [c.channel for c in default_profile().channels if c.unit == "trunk" and c.sensor == "gyro"]
    assert len(channels) == 3
    for ch in channels:
        counts[:, ch - 1] = counts[0, ch - 1]
    st = _study(tmp_path, [("dead_trunk", "normal_gait", GaitWatchRecording(header=rec.header, counts=counts), mk)])
    tv = validate_trial(st.trials[0], default_profile(), ["inertial"])
    assert tv.validated, tv.status()
    assert any(p.startswith("turns not compensated (inertial)") and "constant" in p for p in tv.problems), tv.problems
    assert all(sv.vertical_rate_dps is None for sv in tv.segments.values())
    # with its trunk, the same trial hands inertial the trunk's vertical rate
    whole = validate_trial(_study(tmp_path / "whole", [("whole", "normal_gait", rec, mk)]).trials[0],
                           default_profile(), ["inertial"])
    assert not any(p.startswith("turns not compensated") for p in whole.problems)
    assert all(sv.vertical_rate_dps is not None for sv in whole.segments.values())
