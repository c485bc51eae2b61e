"""Marker pitch in the segment's own sagittal plane, whatever the walking direction (validation.marker_pitch).

Synthetic captures with known geometry, no simulator: each segment's orientation is a quaternion of
the navigation frame (x forward at the start, y right, z down; gaitwatch_lib.conventions) built from
yaw (the heading), pitch and roll, and its truth is the project's own formula,
``conventions.segment_pitch_from_quat_deg``. The lab frame is Z up with Y to the subject's left at
the start: ``lab = (x_n, -y_n, -z_n)``, so walking along +X is yaw 0, along -X yaw 180, along +Y yaw -90.
"""

import numpy as np
import pytest

from gaitwatch_lib import conventions as cv
from gaitwatch_lib.io.marker_sets import LAB_MARKER_SET, MarkerSet, SegmentMarkers
from gaitwatch_lib.io.markers import MarkerData, MarkerNotFoundError
from gaitwatch_lib.validation.marker_pitch import (ML_SOURCES, line_pitch_deg, plane_difference_deg,
                                                   sagittal_pitch_deg, segment_pitch, triangle_normal,
                                                   triangle_pitch_deg)

RATE_HZ = 100.0
N = 1200  # 12 s
T_S = np.arange(N) / RATE_HZ
NAV_TO_LAB = np.diag([1.0, -1.0, -1.0])
#: Marker offsets (mm) in the frame of a RIGHT segment (x anterior, y right = lateral, z distal): the
#: three markers at the same lateral distance, so the triangle's plane is the sagittal plane exactly.
TRIANGLE = {"up": (30.0, 70.0, 100.0), "lo": (30.0, 70.0, 340.0), "back": (-70.0, 70.0, 220.0)}
#: The lab's layout (docs/qualisys.md, "The lab's marker set"), lateral distances unequal: the
#: triangle's plane is a few degrees off the sagittal plane.
UNEQUAL = {"up": (30.0, 85.0, 120.0), "lo": (30.0, 75.0, 360.0), "back": (-70.0, 65.0, 240.0)}
THIGH_MM = 420.0


def _pitch_curve(amplitude_deg, phase=0.0):
    """0 over the quiet standing (first 2 s), then a swing."""
    p = amplitude_deg * np.sin(2 * np.pi * 0.9 * (T_S - 2.0) + phase)
    return np.where(T_S < 2.0, 0.0, p)


def _turn(yaw_from_deg, yaw_to_deg, t0_s=4.0, t1_s=8.0):
    s = np.clip((T_S - t0_s) / (t1_s - t0_s), 0.0, 1.0)
    return yaw_from_deg + (yaw_to_deg - yaw_from_deg) * (3 * s**2 - 2 * s**3)


def _quat(yaw_deg, pitch_deg, roll_deg=0.0):
    b = np.broadcast_arrays(yaw_deg, pitch_deg, roll_deg, np.zeros(N))
    return cv.euler_zyx_to_quat(b[0], b[1], b[2])


def _to_lab(q, origin_mm, offset_mm):
    """Lab position (mm) of a point at ``offset_mm`` in the segment frame of orientation ``q``."""
    return origin_mm + np.einsum("ij,njk,k->ni", NAV_TO_LAB, cv.quat_to_matrix(q), np.asarray(offset_mm))


def _capture(yaw_deg, thigh_deg, shank_deg, roll_deg=0.0, layout=TRIANGLE, pelvis=True, drop=()):
    """Both legs, pelvis markers, walking 1 m/s along the heading; ``drop``: labels left out."""
    yaw = np.broadcast_to(np.asarray(yaw_deg, dtype=float), (N,))
    heading_lab = np.stack([np.cos(np.radians(yaw)), -np.sin(np.radians(yaw)), np.zeros(N)], axis=1)
    pelvis_mm = np.array([1500.0, 400.0, 950.0]) + np.cumsum(heading_lab, axis=0) * 1000.0 / RATE_HZ
    q_pelvis = _quat(yaw, 0.0)
    pos = {}
    for side, s in (("left", -1.0), ("right", 1.0)):
        hip = _to_lab(q_pelvis, pelvis_mm, (0.0, s * 100.0, 0.0))
        q_thigh, q_shank = _quat(yaw, thigh_deg, roll_deg), _quat(yaw, shank_deg, roll_deg)
        knee = _to_lab(q_thigh, hip, (0.0, 0.0, THIGH_MM))
        for part, q, origin in (("thigh", q_thigh, hip), ("shank", q_shank, knee)):
            for m, (x, y, z) in layout.items():
                pos[f"{side}_{m}_{part}"] = _to_lab(q, origin, (x, s * y, z))
    if pelvis:
        for side, s in (("left", -1.0), ("right", 1.0)):
            pos[f"{side}_hip"] = _to_lab(q_pelvis, pelvis_mm, (80.0, s * 120.0, -50.0))
    labels = tuple(lab for lab in pos if lab not in drop)
    return MarkerData(labels, np.stack([pos[lab] for lab in labels]), RATE_HZ)


def _truth(yaw_deg, pitch_deg, roll_deg=0.0):
    return cv.segment_pitch_from_quat_deg(_quat(yaw_deg, pitch_deg, roll_deg))


def _with_gap(markers, label, frames):
    p = markers.positions_mm.copy()
    p[markers.labels.index(label), frames] = np.nan
    return MarkerData(markers.labels, p, markers.rate_hz)


THIGH, SHANK = _pitch_curve(25.0), _pitch_curve(35.0, 1.0) - 20.0


# --------------------------------------------------------------------------
# the walking direction
# --------------------------------------------------------------------------

@pytest.mark.parametrize("yaw_deg", [0.0, 180.0, -90.0, 45.0], ids=["+X", "-X", "+Y", "45deg"])
@pytest.mark.parametrize("method", ["line", "triangle"])
@pytest.mark.parametrize("side", ["left", "right"])
def test_segment_plane_pitch_is_the_true_pitch_in_any_direction(yaw_deg, method, side):
    cap = _capture(yaw_deg, THIGH, SHANK)
    for part, pitch in (("thigh", THIGH), ("shank", SHANK)):
        mp = segment_pitch(cap, f"{side}_{part}", method)
        assert mp.plane == "segment" and mp.ml_source["third"] == 1.0
        assert np.max(np.abs(mp.pitch_deg - _truth(yaw_deg, pitch))) < 1e-6
        assert np.max(np.abs(mp.pitch_deg - pitch)) < 1e-6  # no roll: the pitch angle itself


def test_lab_plane_is_the_projection_on_the_fixed_plane():
    # the manual's plane, kept by name: right along +X, negated along -X, flattened across it
    for yaw, expect in ((0.0, THIGH), (180.0, -THIGH), (-90.0, 0.0 * THIGH),
                        (45.0, np.degrees(np.arctan(np.tan(np.radians(THIGH)) * np.cos(np.radians(45.0)))))):
        cap = _capture(yaw, THIGH, SHANK)
        mp = segment_pitch(cap, "right_thigh", "line", plane="lab")
        assert mp.plane == "lab" and mp.ml_source["lab"] == 1.0
        assert np.max(np.abs(mp.pitch_deg - expect)) < 1e-6, yaw
        lo, up, back = (cap.marker(f"right_{m}_thigh") for m in ("lo", "up", "back"))
        assert np.array_equal(mp.pitch_deg, line_pitch_deg(lo, up))
        tri = segment_pitch(cap, "right_thigh", plane="lab")
        assert np.array_equal(tri.pitch_deg, triangle_pitch_deg(lo, up, back, T_S < 2.0))  # the same numbers as before


@pytest.mark.parametrize("method", ["line", "triangle"])
def test_turning_180_deg_segment_plane_follows_and_lab_plane_does_not(method):
    yaw = _turn(0.0, 180.0)
    cap = _capture(yaw, THIGH, SHANK)
    for seg, pitch in (("left_thigh", THIGH), ("right_shank", SHANK)):
        cmp = plane_difference_deg(cap, seg, method)
        assert np.max(np.abs(cmp.segment_plane_pitch_deg - _truth(yaw, pitch))) < 1e-6
        before, after = T_S < 4.0, T_S >= 8.0
        assert np.max(np.abs(cmp.difference_deg[before])) < 1e-6  # walking along +X: the same angle
        # after the turn the lab's plane sees the swing mirrored: it is not what the leg unit measures
        assert np.max(np.abs(cmp.difference_deg[after])) > 40.0
        if method == "line":
            assert np.max(np.abs(cmp.lab_plane_pitch_deg[after] + pitch[after])) < 1e-6


def test_left_and_right_give_the_same_sign_with_the_labs_unequal_layout():
    cap = _capture(_turn(0.0, 180.0), THIGH, SHANK, layout=UNEQUAL)
    right_n = np.array([0.0, -1.0, 0.0])  # subject's right at the start, walking along +X
    for side in ("left", "right"):
        lo, up, back = (cap.marker(f"{side}_{m}_shank")[:10] for m in ("lo", "up", "back"))
        cos = triangle_normal(lo, up, back) @ right_n
        assert np.all((cos > 0.98) & (cos < 0.995))  # the subject's right on both legs, ~9 deg off
        mp = segment_pitch(cap, f"{side}_thigh", "line")
        swing = np.abs(THIGH) > 5.0
        assert np.all(np.sign(mp.pitch_deg[swing]) == np.sign(THIGH[swing]))
        # the triangle's normal is ~9 deg (about z) off the medio-lateral axis and the line ~2 deg
        # off the segment axis: an offset of ~0.35 deg and a ~1 % scale error, no more
        assert np.max(np.abs(mp.pitch_deg - THIGH)) < 0.6


# --------------------------------------------------------------------------
# the medio-lateral axis of a two-marker segment
# --------------------------------------------------------------------------

def _two_marker_set():
    segs = dict(LAB_MARKER_SET.segments)
    segs["left_thigh"] = SegmentMarkers("left_lo_thigh", "left_up_thigh")
    return MarkerSet("two-marker thigh", segs, pelvis=LAB_MARKER_SET.pelvis)


def test_two_marker_segment_takes_neighbour_pelvis_then_lab():
    cap = _capture(0.0, THIGH, SHANK, drop=("left_back_thigh",))
    cap = _with_gap(cap, "left_back_shank", slice(600, N))  # the shank triangle in the first half only
    cap = _with_gap(cap, "left_hip", slice(900, N))  # the pelvis until 9 s
    mp = segment_pitch(cap, "left_thigh")
    assert mp.labels == ("left_lo_thigh", "left_up_thigh", None)
    assert set(mp.gaps) == {"left_lo_thigh", "left_up_thigh"}
    assert mp.ml_source == pytest.approx({"third": 0.0, "neighbour": 0.5, "pelvis": 0.25, "lab": 0.25})
    assert np.max(np.abs(mp.pitch_deg - THIGH)) < 1e-6  # along +X every source is the right one
    assert mp.describe() == ("left thigh: two-marker segment, medio-lateral axis from the shank triangle in "
                             "50 % of frames, the pelvis markers in 25 %, the lab's fixed direction in 25 %")
    # the same from a marker set without the third marker (the label may then be in the capture)
    full = _capture(0.0, THIGH, SHANK)
    by_set = segment_pitch(full, "left_thigh", marker_set=_two_marker_set())
    assert by_set.ml_source["neighbour"] == 1.0 and by_set.labels[2] is None
    by_labels = segment_pitch(full, "left_thigh", labels=("left_lo_thigh", "left_up_thigh", None))
    assert np.array_equal(by_set.pitch_deg, by_labels.pitch_deg)


@pytest.mark.parametrize("source", ["neighbour", "pelvis", "lab"])
def test_each_fallback_source_through_a_turn(source):
    drop = {"neighbour": ("left_back_thigh",), "pelvis": ("left_back_thigh", "left_back_shank"),
            "lab": ("left_back_thigh", "left_back_shank", "left_hip")}[source]
    yaw = _turn(0.0, 180.0)
    mp = segment_pitch(_capture(yaw, THIGH, SHANK, drop=drop), "left_thigh")
    assert mp.ml_source[source] == 1.0 and sum(mp.ml_source.values()) == pytest.approx(1.0)
    err = np.abs(mp.pitch_deg - _truth(yaw, THIGH))
    assert np.max(err[T_S < 4.0]) < 1e-6
    if source == "lab":
        # the lab's direction is the subject's right only along forward_axis: after the turn it is
        # the left, and the pitch is mirrored; reported so by describe()
        assert np.max(np.abs(mp.pitch_deg[T_S >= 8.0] + THIGH[T_S >= 8.0])) < 1e-6
        assert "lab's fixed direction in 100 % of frames" in mp.describe()
    else:
        assert np.max(err) < 1e-6


def test_third_marker_missing_for_part_of_the_trial():
    yaw = _turn(0.0, 180.0)
    cap = _with_gap(_capture(yaw, THIGH, SHANK), "right_back_thigh", slice(500, 800))  # 3 s, not filled
    for method in ("line", "triangle"):
        mp = segment_pitch(cap, "right_thigh", method, max_gap_s=0.1)
        assert mp.ml_source == pytest.approx({"third": 0.75, "neighbour": 0.25, "pelvis": 0.0, "lab": 0.0})
        assert mp.gaps["right_back_thigh"].remaining_fraction == pytest.approx(0.25)
        assert mp.missing_fraction == 0.0
        assert np.max(np.abs(mp.pitch_deg - _truth(yaw, THIGH))) < 1e-6
    # the third marker missing throughout: a two-marker segment with either method, not an error
    cap = _capture(yaw, THIGH, SHANK, drop=("right_back_thigh",))
    for method in ("line", "triangle"):
        mp = segment_pitch(cap, "right_thigh", method)
        assert mp.labels[2] is None and mp.ml_source["neighbour"] == 1.0
        assert np.max(np.abs(mp.pitch_deg - _truth(yaw, THIGH))) < 1e-6


def test_short_gaps_filled_long_ones_left_in_the_segment_plane():
    cap = _capture(45.0, THIGH, SHANK)
    cap = _with_gap(_with_gap(cap, "left_lo_shank", slice(400, 405)), "left_lo_shank", slice(700, 760))
    mp = segment_pitch(cap, "left_shank", "line")
    assert np.all(np.isfinite(mp.pitch_deg[400:405]))
    assert np.abs(mp.pitch_deg[400:405] - SHANK[400:405]).max() < 0.05
    assert np.isnan(mp.pitch_deg[700:760]).all() and mp.missing_fraction == pytest.approx(60 / N)
    assert mp.describe().endswith("; no pitch in 5 % of frames")
    # the triangle keeps the sides that remain where the lower marker is missing
    tri = segment_pitch(cap, "left_shank", "triangle")
    exact = np.ones(N, bool)
    exact[400:405] = False  # interpolated
    assert np.max(np.abs(tri.pitch_deg - SHANK)[exact]) < 1e-6 and tri.missing_fraction == 0.0


# --------------------------------------------------------------------------
# roll, noise, errors
# --------------------------------------------------------------------------

@pytest.mark.parametrize("method", ["line", "triangle"])
def test_roll_changes_the_pitch_by_the_formulas_amount_only(method):
    yaw = _turn(30.0, -150.0)
    cap0 = _capture(yaw, THIGH, SHANK)
    cap10 = _capture(yaw, THIGH, SHANK, roll_deg=10.0)
    for side in ("left", "right"):
        p0 = segment_pitch(cap0, f"{side}_thigh", method).pitch_deg
        p10 = segment_pitch(cap10, f"{side}_thigh", method).pitch_deg
        th = np.radians(THIGH)
        expect = np.degrees(np.arctan2(np.sin(th), np.cos(th) * np.cos(np.radians(10.0))))
        assert np.max(np.abs(p10 - expect)) < 1e-6
        assert np.max(np.abs(p10 - _truth(yaw, THIGH, 10.0))) < 1e-6
        assert np.max(np.abs(p10 - p0)) == pytest.approx(np.max(np.abs(expect - THIGH)), abs=1e-6)
        assert 0.2 < np.max(np.abs(p10 - p0)) < 0.5  # at 25 deg of pitch
    # a two-marker segment rolled about its own x: the pelvis direction, made orthogonal to the
    # segment axis, is the rolled medio-lateral axis, and the pitch is the formula's again
    two = segment_pitch(_capture(yaw, THIGH, SHANK, roll_deg=10.0, drop=("left_back_thigh", "left_back_shank")),
                        "left_thigh", method)
    assert two.ml_source["pelvis"] == 1.0
    assert np.max(np.abs(two.pitch_deg - _truth(yaw, THIGH, 10.0))) < 1e-6


@pytest.mark.parametrize("method", ["line", "triangle"])
def test_half_a_millimetre_of_marker_noise_costs_less_than_half_a_degree(method):
    rng = np.random.default_rng(20261217)
    yaw = _turn(0.0, 180.0)
    cap = _capture(yaw, THIGH, SHANK)
    noisy = MarkerData(cap.labels, cap.positions_mm + rng.normal(0.0, 0.5, cap.positions_mm.shape), RATE_HZ)
    for side in ("left", "right"):
        for part, pitch in (("thigh", THIGH), ("shank", SHANK)):
            err = segment_pitch(noisy, f"{side}_{part}", method).pitch_deg - _truth(yaw, pitch)
            rmse = float(np.sqrt(np.mean(err**2)))
            assert 0.01 < rmse < 0.5, (side, part, rmse)


def test_missing_lower_or_upper_marker_names_the_labels():
    cap = _capture(0.0, THIGH, SHANK, drop=("left_lo_thigh",))
    with pytest.raises(MarkerNotFoundError, match=r"marker 'left_lo_thigh' not found.*labels are: left_up_thigh, "
                       r"left_back_thigh, left_up_shank"):
        segment_pitch(cap, "left_thigh")
    with pytest.raises(MarkerNotFoundError, match="'nope'.*labels are: left_up_thigh"):
        segment_pitch(cap, "left_shank", labels=("left_lo_shank", "nope", None))
    assert segment_pitch(cap, "left_shank").ml_source["third"] == 1.0  # the other segments still work


def test_arguments_checked_by_name():
    cap = _capture(0.0, THIGH, SHANK)
    with pytest.raises(ValueError, match=r"plane='sagittal': must be one of \('segment', 'lab'\)"):
        segment_pitch(cap, "left_thigh", plane="sagittal")
    with pytest.raises(ValueError, match=r"labels=\('left_lo_thigh',\): must be \(lower, upper\)"):
        segment_pitch(cap, "left_thigh", labels=("left_lo_thigh",))
    with pytest.raises(ValueError, match="marker_set must be a MarkerSet, got dict"):
        segment_pitch(cap, "left_thigh", marker_set={"left_thigh": ("a", "b")})
    with pytest.raises(ValueError, match="forward_axis='up'"):
        segment_pitch(cap, "left_thigh", forward_axis="up")
    with pytest.raises(KeyError, match="maps no markers to segment 'left_foot'"):
        segment_pitch(cap, "left_foot")
    with pytest.raises(ValueError, match=r"right must have shape \(3,\) or \(1200, 3\), got shape \(2,\)"):
        sagittal_pitch_deg(cap.marker("left_lo_thigh"), cap.marker("left_up_thigh"), [0.0, 1.0])


def test_sagittal_pitch_with_the_labs_direction_is_eq_5_1():
    # along the forward axis the two planes coincide for a line without roll (either sign of forward)
    for yaw, fwd in ((0.0, "+x"), (180.0, "-x"), (-90.0, "+y")):
        cap = _capture(yaw, THIGH, SHANK)
        lo, up = cap.marker("right_lo_shank"), cap.marker("right_up_shank")
        right = np.cross(np.array({"+x": (1, 0, 0), "-x": (-1, 0, 0), "+y": (0, 1, 0)}[fwd], float), (0, 0, 1.0))
        assert np.max(np.abs(sagittal_pitch_deg(lo, up, right) - line_pitch_deg(lo, up, fwd))) < 1e-9
        mp = segment_pitch(_capture(yaw, THIGH, SHANK, drop=("right_back_shank", "right_back_thigh", "left_hip")),
                           "right_shank", forward_axis=fwd)
        assert mp.ml_source["lab"] == 1.0 and np.max(np.abs(mp.pitch_deg - SHANK)) < 1e-6
    assert ML_SOURCES == ("third", "neighbour", "pelvis", "lab")


@pytest.mark.parametrize("method", ["triangle", "line"])
def test_a_short_hole_in_the_medio_lateral_sources_is_bridged_not_taken_from_the_lab(method):
    # facing 150 deg from +X: the lab's fixed direction is nearly the subject's LEFT. The thigh's upper
    # marker is lost for 0.6 s (the triangle keeps its lower-back side) and, within that, the shank
    # triangle and the pelvis for 0.15 s each (not filled), overlapping in 6 frames: no measured
    # medio-lateral axis there.
    yaw = 150.0
    cap = _with_gap(_capture(yaw, THIGH, SHANK), "left_up_thigh", slice(500, 560))
    cap = _with_gap(_with_gap(cap, "left_back_shank", slice(515, 530)), "left_hip", slice(524, 540))
    mp = segment_pitch(cap, "left_thigh", method)
    err = np.abs(mp.pitch_deg - _truth(yaw, THIGH))
    assert mp.ml_source["lab"] == 0.0
    if method == "triangle":
        # before the fix the lab's direction gave -2x the side's angle (about -80 deg) there
        assert np.all(np.isfinite(mp.pitch_deg[500:560])) and np.max(err) < 1e-6
    else:
        assert np.isnan(mp.pitch_deg[500:560]).all() and np.nanmax(err) < 1e-6
    # a hole longer than max_gap_s is not bridged. Facing 150 deg away, the lab's direction disagrees with
    # the markers' axis on either side of the hole: those frames get no axis and no pitch, said as such
    # (before, the lab's direction gave them a pitch off by about -80 deg)
    long = _with_gap(_with_gap(cap, "left_back_shank", slice(515, 600)), "left_hip", slice(524, 600))
    mp = segment_pitch(long, "left_thigh", method, max_gap_s=0.1)
    assert mp.ml_source["lab"] == 0.0 and np.isnan(mp.pitch_deg[524:560]).all()
    assert np.nanmax(np.abs(mp.pitch_deg - _truth(yaw, THIGH))) < 1e-6
    if method == "triangle":  # frames 524-560, until the thigh's triangle is back
        assert mp.lab_refused_frames == 36 and "36 of them with no medio-lateral axis" in mp.describe()
    # facing the lab's forward axis, the lab's direction agrees with the markers' and is taken, said as such
    yaw = 10.0
    cap = _with_gap(_capture(yaw, THIGH, SHANK), "left_up_thigh", slice(500, 560))
    long = _with_gap(_with_gap(cap, "left_back_shank", slice(515, 600)), "left_hip", slice(524, 600))
    mp = segment_pitch(long, "left_thigh", method, max_gap_s=0.1)
    if method == "triangle":
        assert mp.ml_source["lab"] * np.isfinite(mp.pitch_deg).sum() == pytest.approx(36)
        assert "the lab's fixed direction in 3 %" in mp.describe() and mp.lab_refused_frames == 0
        assert np.isfinite(mp.pitch_deg[524:560]).all()
    else:  # the line has no pitch where the upper marker is missing
        assert mp.ml_source["lab"] == 0.0 and np.isnan(mp.pitch_deg[500:560]).all()
