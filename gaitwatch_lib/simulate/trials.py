"""The validation trials of manual chapter 5, simulated end to end.

:func:`simulate_trial` builds one trial in memory: the body's motion
(:mod:`~gaitwatch_lib.simulate.body`), the GaitWatch's counts
(:mod:`~gaitwatch_lib.simulate.imu`), the Qualisys markers
(:mod:`~gaitwatch_lib.simulate.markers`) and the ground truth. Every trial
starts with quiet standing; the GaitWatch is switched on first and the
Qualisys capture starts a few seconds later and stops before it (manual
5.2.1). A :class:`~gaitwatch_lib.simulate.variants.TrialVariant` makes a
trial as hard as the lab's real ones (overground with turns, a random
heading in the lab, short captures, two-marker thighs, wand markers,
clipped heel strikes, clocks seconds apart). Frames and signs:
:mod:`gaitwatch_lib.conventions`.
"""

from __future__ import annotations

import datetime as _dt
import zlib

import numpy as np

from gaitwatch_lib.device.profile import DeviceProfile
from gaitwatch_lib.io.recording import GaitWatchRecording, make_header
from gaitwatch_lib.study_manifest import EXPERIMENTS
from gaitwatch_lib.simulate.body import (FS_SIM_HZ, LEG_UNITS, Anthropometry, GaitPlan, gait_motion,
    impact_kernel, impact_train, jumping_motion, leg_swing_motion, rot_x, rot_y, rot_z, sagittal_pitch_deg,
    unit_poses, window)
from gaitwatch_lib.simulate.device import true_device_profile
from gaitwatch_lib.simulate.imu import DECIMATE, FS_GW_HZ, earth_field_n, simulate_units
from gaitwatch_lib.simulate.markers import (LAB_ORIGIN_MM, capture, marker_labels, marker_trajectories,
    nav_to_lab_mm, placement_rotations)
from gaitwatch_lib.simulate.variants import TrialVariant, resolve_variant
from gaitwatch_lib.simulate.walkway import MARGIN_M, RAMP_S, plan_walkway

#: Nominal Qualisys frame rate of the simulated lab (Hz).
QUALISYS_RATE_HZ = 100.0
#: Epoch of the simulated study's clock (the manual's calibration date).
STUDY_START = _dt.datetime(2013, 12, 10, 10, 0, 0)


def _rng(seed, *keys) -> np.random.Generator:
    words = [int(seed) & 0xFFFFFFFF] + [zlib.crc32(str(k).encode()) for k in keys]
    return np.random.default_rng(words)


def _timeline(experiment: str, rng: np.random.Generator) -> dict:
    quiet = rng.uniform(6.0, 8.0)
    if experiment in ("normal_gait", "fast_walking"):
        dur = rng.uniform(28.0, 34.0)
    elif experiment == "freezing":
        dur = rng.uniform(36.0, 40.0)
    elif experiment == "leg_swing":
        dur = rng.uniform(32.0, 36.0)
    else:
        dur = rng.uniform(24.0, 28.0)
    return dict(quiet_s=quiet, duration_s=dur, q_offset_s=rng.uniform(2.0, 4.5),
                q_stop_before_end_s=rng.uniform(1.0, 2.5),
                q_drift_ppm=rng.choice([-1.0, 1.0]) * rng.uniform(20.0, 100.0))


#: The walking experiments.
GAIT_EXPERIMENTS = ("normal_gait", "fast_walking", "freezing")


def _gait_speed(experiment, rng) -> tuple[float, float, float]:
    """Cruising speed (m/s), stride frequency (Hz) and amplitude scale of a walking experiment."""
    if experiment == "normal_gait":
        return 1.11 * rng.uniform(0.95, 1.05), 0.92 * rng.uniform(0.96, 1.04), 1.0
    if experiment == "fast_walking":
        return 1.67 * rng.uniform(0.95, 1.05), 1.05 * rng.uniform(0.96, 1.04), 1.15
    return 0.85 * rng.uniform(0.9, 1.1), 0.85 * rng.uniform(0.95, 1.05), 0.8


def _variant_timeline(experiment: str, tl: dict, v: TrialVariant, rng: np.random.Generator,
                      fixed_duration: bool) -> dict:
    """The timeline of a variant: the lab's clock, a short capture, the end of the walking.

    Adds ``stamp_error_s`` (QTM header minus true capture start), and where
    the variant has them ``activity_end_s`` (end of walking / swinging /
    jumping), ``q_end_s`` (end of a short capture), ``first_episode``.
    """
    tl = dict(tl, stamp_error_s=0.0)
    if v.lab_clock:
        hi = min(10.0, 0.25 * tl["duration_s"]) if fixed_duration else 10.0
        tl["q_offset_s"] = rng.uniform(min(1.0, hi), hi)
        tl["stamp_error_s"] = rng.uniform(-1.5, 1.5)
        need = tl["q_offset_s"] + rng.uniform(2.5, 4.0)  # the capture starts with quiet standing
        if fixed_duration:
            need = min(need, 0.5 * tl["duration_s"])
        elif need > tl["quiet_s"]:
            tl["duration_s"] += need - tl["quiet_s"]
        tl["quiet_s"] = max(tl["quiet_s"], need)
    if v.short_capture:
        # the activity in the capture: walking, swings of both legs, or 1-2 jumps
        if experiment in GAIT_EXPERIMENTS:
            bout = rng.uniform(4.5 if experiment == "freezing" else 3.6, 6.0)
        else:
            bout = rng.uniform(8.0, 10.0) if experiment == "leg_swing" else rng.uniform(5.0, 8.0)
        busy = bout
        if experiment == "freezing":  # one episode turning in place, 1.5-2.5 s into the walk
            episode = (rng.uniform(2.0, 3.0), rng.uniform(3.0, 5.5))
            busy += episode[0] + episode[1] + 1.0
        cap = rng.uniform(max(12.0, busy + 4.0), max(20.0, busy + 4.0))
        tl["quiet_s"] = tl["q_offset_s"] + rng.uniform(2.5, cap - busy - 1.5)
        tl["activity_end_s"] = tl["quiet_s"] + busy
        tl["q_end_s"] = tl["q_offset_s"] + cap
        end = tl["q_end_s"] + tl["q_stop_before_end_s"]
        tl["duration_s"] = end if v.short_recording else max(tl["duration_s"], end)
        if experiment == "freezing":
            tl["first_episode"] = (tl["quiet_s"] + rng.uniform(1.5, 2.5),) + episode
    elif v.turns and experiment in GAIT_EXPERIMENTS:
        if experiment == "freezing" and not fixed_duration:
            tl["duration_s"] += 8.0  # room for two episodes turning in place and the walking between them
        tl["activity_end_s"] = tl["duration_s"] - rng.uniform(3.0, 5.0)
    return tl


def _walkway_plan(experiment, t, tl, rng, vrng, walkway_m) -> tuple[GaitPlan, list]:
    """Overground walking with turns (:func:`~gaitwatch_lib.simulate.walkway.plan_walkway`)."""
    v, f, a = _gait_speed(experiment, rng)
    freezing = experiment == "freezing"
    trem_hz = rng.uniform(3.5, 7.5) if freezing else 5.0
    first = tl.get("first_episode")
    plan, events, _ = plan_walkway(t, v, f, a, tl["quiet_s"], tl["activity_end_s"] - RAMP_S, walkway_m, vrng,
                                   freezing=freezing, first_episode=first,
                                   n_episodes=1 if first is not None else None, tremble_hz=trem_hz)
    return plan, events


def _gait_plan(experiment, t, tl, rng) -> tuple[GaitPlan, list]:
    n = t.size
    q = tl["quiet_s"]
    events = [(q, "start walking")]
    v, f, a = _gait_speed(experiment, rng)
    act = window(t, q, tl.get("activity_end_s", t[-1] + 10.0), 1.8)
    stride = np.full(n, f)
    amp = np.full(n, a)
    tremble = None
    trem_hz = 5.0
    if experiment == "freezing":
        tremble = np.zeros(n)
        trem_hz = rng.uniform(3.5, 7.5)
        t0 = q + rng.uniform(6.0, 8.0)
        n_ep = 3 if tl["duration_s"] - t0 > 24 else 2
        for _ in range(n_ep):
            fest, freeze = rng.uniform(2.0, 3.0), rng.uniform(3.0, 5.5)
            if t0 + fest + freeze + 3.0 > t[-1]:
                break
            # festination: shorter, faster steps
            w_f = window(t, t0, t0 + fest + 0.6, 0.6)
            stride = stride + w_f * (rng.uniform(1.6, 2.0) - f)
            amp = amp - w_f * (a - 0.35)
            # freezing: trembling in place
            w_z = window(t, t0 + fest, t0 + fest + freeze, 0.5)
            act = act * (1 - 0.9 * w_z)
            tremble = tremble + w_z
            events += [(t0, "festination"), (t0 + fest, "freezing"), (t0 + fest + freeze, "resume")]
            t0 = t0 + fest + freeze + rng.uniform(6.0, 8.0)
    speed = v * act * (amp / a) * (stride / f)
    return GaitPlan(activity=act, stride_hz=stride, amplitude=amp, speed_ms=speed,
                    treadmill=experiment != "freezing", tremble=tremble, tremble_hz=trem_hz), events


def body_for(experiment: str, t: np.ndarray, tl: dict, rng: np.random.Generator, anthro: Anthropometry,
             walkway_m: float | None = None, vrng: np.random.Generator | None = None):
    """The :class:`~gaitwatch_lib.simulate.body.BodyMotion` of one experiment.

    With ``walkway_m`` (and ``vrng`` for its turns) the walking experiments
    are overground in a walkway of that length (m), with turns.
    """
    if experiment in GAIT_EXPERIMENTS:
        if walkway_m is not None:
            plan, events = _walkway_plan(experiment, t, tl, rng, vrng, walkway_m)
        else:
            plan, events = _gait_plan(experiment, t, tl, rng)
        body = gait_motion(t, plan, rng, anthro)
        body.events.extend(events)
        return body
    if experiment == "leg_swing":
        first = rng.choice(["left", "right"])
        second = "right" if first == "left" else "left"
        t0 = tl["quiet_s"]
        span = (tl.get("activity_end_s", tl["duration_s"] - 3.0) - t0) / 2
        swings = []
        for side in (first, second):
            swings.append((side, t0, t0 + span - 1.5, rng.uniform(0.75, 1.0), rng.uniform(25.0, 35.0)))
            t0 += span
        body = leg_swing_motion(t, swings, rng, anthro)
        body.events.extend([(s[1], f"{s[0]} leg swing") for s in swings])
        return body
    if experiment == "jumping":
        jumps = []
        t0 = tl["quiet_s"]
        while t0 + 3.0 < tl.get("activity_end_s", tl["duration_s"] - 1.0):
            jumps.append((t0, rng.uniform(0.22, 0.32), rng.uniform(2.0, 2.5)))
            t0 += rng.uniform(3.5, 4.5)
        return jumping_motion(t, jumps, rng, anthro)
    raise ValueError(f"experiment={experiment!r}: must be one of {EXPERIMENTS}")


def mount_rotations(rng: np.random.Generator):
    """Fixed IMU mounting errors on the segments: pitch +-1.5 deg, roll and yaw +-2 deg."""
    out, pitch = {}, {}
    for unit in LEG_UNITS + ("left_arm", "right_arm", "trunk"):
        p = rng.uniform(-1.5, 1.5)
        out[unit] = rot_z(np.radians(rng.uniform(-2, 2))) @ rot_y(np.radians(p)) @ rot_x(np.radians(rng.uniform(-2, 2)))
        pitch[unit] = p
    return out, pitch


def add_impact_wobble(poses: dict, body, rng: np.random.Generator) -> dict:
    """Soft-tissue wobble of the units at every foot contact (translation and rotation).

    Each leg unit rests on soft tissue that rings at 12-25 Hz (damping
    0.2-0.4) after a foot contact of its side; the shank gets the contact's
    full peak acceleration, the thigh about 40 %, the trunk box 15 % of both
    sides' contacts. The wobble rotates the unit a little about its Y axis too.
    """
    n = body.t_s.size
    out = dict(poses)
    for unit, (R, p) in poses.items():
        if unit.endswith("_arm"):
            continue
        if unit == "trunk":
            times = body.heel_strikes_s.get("left", []) + body.heel_strikes_s.get("right", [])
            amps = list(np.asarray(body.impact_g.get("left", [])) * 0.15) + \
                list(np.asarray(body.impact_g.get("right", [])) * 0.15)
            gain = 1.0
        else:
            side, seg = unit.split("_")
            times = body.heel_strikes_s.get(side, [])
            amps = body.impact_g.get(side, [])
            gain = 1.0 if seg == "shank" else 0.4
        if not times:
            continue
        k = impact_kernel(FS_SIM_HZ, rng.uniform(12, 25), rng.uniform(0.2, 0.4))
        a = np.asarray(amps) * gain * 9.80665 * rng.uniform(0.8, 1.2, len(amps))
        u = impact_train(n, FS_SIM_HZ, times, a, k)
        d = np.array([rng.uniform(0.5, 1.0), rng.uniform(-0.3, 0.3), rng.uniform(0.6, 1.0)])
        d /= np.linalg.norm(d)
        # rotation: ~0.15 deg per g of peak acceleration
        kr = impact_kernel(FS_SIM_HZ, rng.uniform(12, 25), rng.uniform(0.25, 0.45))
        kr = kr / np.max(np.abs(kr))
        ang = impact_train(n, FS_SIM_HZ, times, np.radians(0.15) * a / 9.80665, kr)
        Rw = R @ rot_y(ang)
        out[unit] = (Rw, p + np.einsum("nij,nj->ni", R, u[:, None] * d))
    return out


def harden_heel_strikes(body, experiment: str, rng: np.random.Generator) -> None:
    """Heavier-tailed heel-strike shocks of normal and fast walking (in place, on ``body.impact_g``).

    Each contact's shank peak is multiplied by a log-normal factor of median
    1.6 (normal) or 1.5 (fast walking) and log-SD 0.4: about 10-50 % of the
    heel strikes of normal walking and 50-80 % of fast walking's drive the
    shank's +-3 g accelerometer into its range (``truth["saturated"]``), as
    real tibial shocks of 3-6 g do. Other experiments are left as they are.
    """
    if experiment not in ("normal_gait", "fast_walking"):
        return
    median = 1.6 if experiment == "normal_gait" else 1.5
    for side, amps in body.impact_g.items():
        body.impact_g[side] = list(np.asarray(amps) * median * np.exp(rng.normal(0.0, 0.4, len(amps))))


def _lost_markers(v: TrialVariant, q0_s: float, q1_s: float, rng: np.random.Generator) -> dict:
    """Thigh back markers missing for part of the capture: label -> (t0_s, t1_s, how)."""
    out = {}
    for side in v.thigh_back_lost:
        span = q1_s - q0_s
        if rng.uniform() < 0.5:
            t0 = q0_s + rng.uniform(0.35, 0.7) * span
            out[f"{side}_back_thigh"] = (t0, q1_s + 1.0, "fell off")
        else:
            t0 = q0_s + rng.uniform(0.2, 0.6) * span
            out[f"{side}_back_thigh"] = (t0, min(t0 + rng.uniform(3.0, 8.0), q1_s + 1.0), "occluded")
    return out


def _check_overrides(duration_s, qualisys_offset_s, qualisys_drift_ppm, variant, tl):
    if duration_s is not None:
        if duration_s < 4.0:
            raise ValueError(f"duration_s={duration_s!r}: must be at least 4 s")
        if variant.short_capture:
            raise ValueError(f"duration_s={duration_s!r}: not with the short-capture variant "
                             f"{variant.name!r}, which sets the trial's length")
        tl["duration_s"] = float(duration_s)
        tl["quiet_s"] = min(tl["quiet_s"], 0.5 * duration_s)
        tl["q_offset_s"] = min(tl["q_offset_s"], 0.25 * duration_s)
    if qualisys_drift_ppm is not None and not abs(qualisys_drift_ppm) < 1e5:
        raise ValueError(f"qualisys_drift_ppm={qualisys_drift_ppm!r}: must be within +-1e5 ppm")


def simulate_trial(experiment: str, seed: int, device: DeviceProfile | None = None,
                   noise_scale: float = 1.0, anthro: Anthropometry | None = None,
                   subject: str = "S01", index: int = 1, file_number: int = 1,
                   start: _dt.datetime | None = None, duration_s: float | None = None,
                   qualisys_offset_s: float | None = None, qualisys_drift_ppm: float | None = None,
                   variant: TrialVariant | str | None = None):
    """Simulate one validation trial in memory.

    Parameters
    ----------
    experiment : str
        One of ``fast_walking, jumping, leg_swing, freezing, normal_gait``.
    seed : int
        Seed; the same arguments give identical results.
    device : DeviceProfile, optional
        The device's TRUE constants (default :func:`true_device_profile` of ``seed``).
    noise_scale : float, default 1
        Multiplies every sensor noise and bias level and the marker noise
        (0.5 mm at 1); 0 also leaves the markers without occlusion gaps.
    anthro : Anthropometry, optional
        Segment lengths and mountings (default 0.43 m thigh, 0.42 m shank).
    subject : str, default 'S01'
    index : int, default 1
        Trial number of this experiment (another index gives another trial).
    file_number : int, default 1
        GaitWatch ``FileNumber``.
    start : datetime, optional
        GaitWatch start time (default: the study's clock).
    duration_s : float, optional
        Override the trial's length (s), e.g. short trials for tests (not
        with a short-capture variant).
    qualisys_offset_s, qualisys_drift_ppm : float, optional
        Override the Qualisys clock's start offset (s, > 0: the GaitWatch
        starts first) and drift (ppm) drawn from the seed.
    variant : TrialVariant, str or None, default None
        None or ``"classic"``: the classic trial (treadmill, facing the lab's
        +X, the same numbers as before variants existed). A name of
        :data:`~gaitwatch_lib.simulate.variants.VARIANTS` (``"lab"``,
        ``"lab_short_capture"``, ...) or a
        :class:`~gaitwatch_lib.simulate.variants.TrialVariant`. The variant's
        draws come from a random stream of their own, so the classic part of
        a trial (device, mounting, noise) is the same in every variant.

    Returns
    -------
    recording : GaitWatchRecording
        200 Hz, 23 channels, int16.
    markers : MarkerData
        The lab's 15 markers (fewer with a two-marker thigh), lab frame mm, Qualisys clock.
    truth : dict
        ``time_s`` (n,), ``pitch_deg`` {unit: (n,)} true IMU pitch of the four
        leg units and the trunk, ``marker_axis_pitch_deg`` {leg unit: (n,)}
        (marker-defined segment axis without soft tissue), ``trunk_roll_deg``,
        ``trunk_yaw_deg``, ``gyro_bias_dps`` {unit: (n, 3)},
        ``acc_bias_g`` {unit: (n, 3)}, ``saturated`` {"unit/sensor": (n,) bool},
        ``qualisys_offset_s`` (true start of the capture on the GaitWatch
        clock), ``qualisys_drift_ppm``, ``qualisys_rate_hz``,
        ``qualisys_timestamp_error_s`` (QTM header minus true start),
        ``imu_marker_misalignment_deg`` {leg unit: float}, ``events``,
        ``experiment``, ``seed``, ``variant`` (:meth:`TrialVariant.to_dict`),
        ``heel_strikes_s`` and ``toe_offs_s`` {side: [s]} the true initial and
        final contacts of each leg (GaitWatch clock; toe-off at
        :data:`~gaitwatch_lib.simulate.body.TOE_OFF_PHASE` of the gait cycle,
        take-off of a jump),
        ``lab_heading_deg``, ``lab_origin_mm``, ``walkway_m`` (0 in place),
        ``markers_absent`` (labels not in the file), ``markers_missing``
        {label: [t0_s, t1_s, how]}, ``path_time_s`` (20 Hz), ``pelvis_lab_mm``
        (m, 3) and ``pelvis_heading_lab_deg`` (m,) the pelvis in the lab
        (heading from lab +X towards +Y, unwrapped).

    Examples
    --------
    >>> from gaitwatch_lib.simulate import simulate_trial
    >>> rec, mk, truth = simulate_trial("normal_gait", seed=1, duration_s=10.0)
    >>> print(rec.counts.shape, rec.fs_hz, mk.labels[0])
    (2000, 23) 200.0 left_lo_thigh
    """
    if experiment not in EXPERIMENTS:
        raise ValueError(f"experiment={experiment!r}: must be one of {EXPERIMENTS}")
    if noise_scale < 0 or not np.isfinite(noise_scale):
        raise ValueError(f"noise_scale={noise_scale!r}: must be a finite number >= 0")
    variant = resolve_variant(variant)
    rng = _rng(seed, "trial", subject, experiment, index)
    vrng = _rng(seed, "variant", subject, experiment, index)
    device = device or true_device_profile(seed)
    anthro = anthro or Anthropometry()
    tl = _timeline(experiment, rng)
    _check_overrides(duration_s, qualisys_offset_s, qualisys_drift_ppm, variant, tl)
    if not variant.is_classic():
        tl = _variant_timeline(experiment, tl, variant, vrng, duration_s is not None)
    if qualisys_offset_s is not None:
        if not 0 < qualisys_offset_s < 0.5 * tl["duration_s"]:
            raise ValueError(f"qualisys_offset_s={qualisys_offset_s!r}: must be in (0, half the "
                             f"trial's {tl['duration_s']:.1f} s)")
        tl["q_offset_s"] = float(qualisys_offset_s)
    if qualisys_drift_ppm is not None:
        tl["q_drift_ppm"] = float(qualisys_drift_ppm)
    lab_heading = variant.lab_heading_deg if variant.lab_heading_deg is not None else vrng.uniform(0.0, 360.0)
    walkway = None
    if variant.turns and experiment in GAIT_EXPERIMENTS:
        walkway = variant.walkway_m if variant.walkway_m is not None else vrng.uniform(6.0, 8.0)
    n_gw = int(round(tl["duration_s"] * FS_GW_HZ))
    n_sim = n_gw * DECIMATE
    t = np.arange(n_sim) / FS_SIM_HZ
    body = body_for(experiment, t, tl, rng, anthro, walkway, vrng)
    if variant.hard_heel_strikes:
        harden_heel_strikes(body, experiment, vrng)
    mount, mount_pitch = mount_rotations(rng)
    poses = add_impact_wobble(unit_poses(body, mount, rng), body, rng)
    heading = rng.uniform(0, 360)
    counts, info = simulate_units(poses, device, rng, noise_scale, earth_field_n(heading),
                                  device_seed=seed)
    start = start or STUDY_START
    header = make_header(n_gw, FS_GW_HZ, start=start, file_number=file_number)
    rec = GaitWatchRecording(header=header, counts=counts)

    # markers: the walkway's middle at the lab's origin, or the classic origin
    origin = np.array(LAB_ORIGIN_MM)
    if walkway is not None:
        h = np.radians(lab_heading)
        origin = -np.array([np.cos(h), np.sin(h), 0.0]) * (0.5 * walkway - MARGIN_M) * 1000.0
    placement = placement_rotations(rng, {k: (mount_pitch[k], mount[k]) for k in LEG_UNITS})
    pos, marker_R = marker_trajectories(body, {k: v[0] for k, v in placement.items()}, rng,
                                        wand_rng=vrng if variant.wand_markers else None)
    q_rate = QUALISYS_RATE_HZ
    q_end = tl.get("q_end_s", tl["duration_s"] - tl["q_stop_before_end_s"])
    stamp = start + _dt.timedelta(seconds=round(tl["q_offset_s"] + tl.get("stamp_error_s", 0.0), 3))
    absent = tuple(f"{side}_back_thigh" for side in variant.thigh_back_absent)
    lost = _lost_markers(variant, tl["q_offset_s"], q_end, vrng)
    mk = capture(pos, tuple(lab for lab in marker_labels() if lab not in absent), q_end, tl["q_offset_s"],
                 tl["q_drift_ppm"], q_rate, rng, timestamp=stamp, noise_mm=0.5 * noise_scale,
                 gaps=noise_scale > 0, heading_deg=lab_heading, origin_mm=origin,
                 missing={k: v[:2] for k, v in lost.items()})

    # truth on the GaitWatch time axis
    sl = slice(None, None, DECIMATE)
    pitch = {u: sagittal_pitch_deg(poses[u][0][sl]) for u in LEG_UNITS}
    Rt = poses["trunk"][0][sl]
    pitch["trunk"] = np.degrees(np.arcsin(np.clip(-Rt[:, 2, 0], -1, 1)))
    ps = slice(None, None, 10 * DECIMATE)
    pel_yaw = np.unwrap(np.arctan2(body.pelvis_R[ps, 1, 0], body.pelvis_R[ps, 0, 0]))
    truth = dict(
        experiment=experiment, seed=int(seed), subject=subject, index=int(index),
        time_s=np.arange(n_gw) / FS_GW_HZ, pitch_deg=pitch,
        marker_axis_pitch_deg={u: sagittal_pitch_deg(marker_R[u][sl]) for u in LEG_UNITS},
        trunk_roll_deg=np.degrees(np.arctan2(Rt[:, 2, 1], Rt[:, 2, 2])),
        trunk_yaw_deg=np.degrees(np.arctan2(Rt[:, 1, 0], Rt[:, 0, 0])),
        gyro_bias_dps={u: b for (u, s), b in info["bias"].items() if s == "gyro"},
        acc_bias_g={u: b for (u, s), b in info["bias"].items() if s == "acc"},
        saturated={f"{u}/{s}": v for (u, s), v in info["saturated"].items()},
        clip_levels={f"{u}/{s}": float(v) for (u, s), v in info["clip"].items()},
        qualisys_offset_s=float(tl["q_offset_s"]), qualisys_drift_ppm=float(tl["q_drift_ppm"]),
        qualisys_rate_hz=float(q_rate), qualisys_timestamp_error_s=float(tl.get("stamp_error_s", 0.0)),
        quiet_standing_s=float(tl["quiet_s"]),
        imu_marker_misalignment_deg={k: float(v[1]) for k, v in placement.items()},
        imu_mount_pitch_deg={k: float(v) for k, v in mount_pitch.items()},
        heading_deg=float(heading), noise_scale=float(noise_scale),
        events=sorted((float(a), str(b)) for a, b in body.events),
        heel_strikes_s={s: [float(x) for x in v] for s, v in body.heel_strikes_s.items()},
        toe_offs_s={s: [float(x) for x in v] for s, v in body.toe_offs_s.items()},
        variant=variant.to_dict(), lab_heading_deg=float(lab_heading),
        lab_origin_mm=[float(x) for x in origin], walkway_m=float(walkway or 0.0),
        markers_absent=list(absent),
        markers_missing={k: [float(v[0]), float(min(v[1], q_end)), v[2]] for k, v in lost.items()},
        path_time_s=t[ps], pelvis_lab_mm=nav_to_lab_mm(body.pelvis_m[ps], lab_heading, origin),
        pelvis_heading_lab_deg=lab_heading - np.degrees(pel_yaw),
    )
    return rec, mk, truth
