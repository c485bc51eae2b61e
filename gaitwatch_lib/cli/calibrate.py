"""``gaitwatch calibrate``: sensor calibration from one recording (manual chapter 3).

Usage::

    gaitwatch calibrate gyro FILE --channel N [--json]
    gaitwatch calibrate acc2 FILE --channel N [--json]
    gaitwatch calibrate ellipsoid FILE --channels X,Y,Z [--radius R] [--json]
    gaitwatch calibrate ellipsoid FILE --channels 23 [--radius 0.482352]   (the magnetometer)
    gaitwatch calibrate ellipsoid FILE --channels 22,21,20 --gyro-channels 19,18,17   (turned by hand)

Every command finds the static periods, positions or turns itself
(:mod:`gaitwatch_lib.calibration`); sample ranges override that for odd
recordings (``--static 0:1000``, ``--turns 1200:1500,2100:2400``,
``--positions 0:600,900:1500``). ``--profile OUT.toml`` also writes the
result into a device profile dated with the recording's date (or
``--date``), starting from ``--base-profile`` (default: the manual's); an
existing file is only replaced with ``--overwrite``.

Output: ``gyro`` gives ``bias`` (counts), ``scale`` (counts per deg/s, signed
as the manual's table 3.2) and ``turns``; ``acc2`` gives ``k``, ``b``
(``a[g] = k raw + b``) and ``positions``; ``ellipsoid`` gives ``S`` (3x3),
``b`` (3), ``positions``, ``residual_before`` and ``residual_after`` (RMS of
``|v| - R`` in g or Gauss, before with the base profile, after with the new
constants), ``b_se`` (standard errors of ``b``) and, with ``--gyro-channels``
(a unit turned by hand, never resting: the fit models the centripetal and
tangential acceleration of the hand's rotation), ``lever_arm_m``. The
accelerometer's positions are trimmed to their still core unless
``--no-trim`` (the lab's intervals whole).

A result whose scale is more than 15 % from the base profile's (the wrong
recording or axis: the gyroscope "calibrated" on an accelerometer's
manoeuvre finds two "turns" and a scale 49 % off) is refused and nothing is
written, unless ``--accept-scale-change``. Exit status 2 with a message
naming the file and the option on bad input: a file that is not a GaitWatch
recording (a directory, FIFO or device is refused before it is opened), an
option out of range (``--turn-angle 0``, ``--channel 99``, ``--date
2024-13-01``), or a calibration that cannot be computed.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import sys
from pathlib import Path

import numpy as np

from gaitwatch_lib import _checks
from gaitwatch_lib.calibration.common import MAX_SCALE_CHANGE, check_channel_kind, saturated_counts
from gaitwatch_lib.calibration.gyro import calibrate_gyro
from gaitwatch_lib.calibration.profile_update import profile_with_calibrations, recording_date, write_dated_profile
from gaitwatch_lib.calibration.trunk import CORE_N_SIGMA, calibrate_magnetometer, calibrate_trunk_accelerometer
from gaitwatch_lib.calibration.two_position import calibrate_two_position
from gaitwatch_lib.cli._help import plain
from gaitwatch_lib.device.profile import apply_gyro, default_profile, load_profile
from gaitwatch_lib.errors import CalibrationError, GaitWatchError
from gaitwatch_lib.io.recording import MAG_CHANNEL, N_CHANNELS, demultiplex_magnetometer, read_recording


def _ranges(text: str | None, name: str):
    if text is None:
        return None
    out = []
    for part in text.split(","):
        try:
            a, b = (int(v) for v in part.split(":"))
        except ValueError:
            raise ValueError(f"{name}: {part!r} is not START:STOP (sample indices, stop exclusive)") from None
        if not 0 <= a < b:
            raise ValueError(f"{name}: {part!r}: START:STOP needs 0 <= START < STOP (sample indices, stop "
                             "exclusive)")
        out.append((a, b))
    return out


def _tolerance(text: str):
    if text == "auto":
        return text
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of counts or 'auto'") from None
    if not (v >= 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number >= 0 counts")
    return v


def _number(check, what: str):
    """An argparse type: ``float(text)`` checked by ``check`` (a :mod:`gaitwatch_lib._checks` function)."""
    def parse(text: str) -> float:
        try:
            return check("value", float(text))
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
    return parse


_POSITIVE = _number(_checks.positive, "a finite number > 0")
_NONNEGATIVE = _number(_checks.nonnegative, "a finite number >= 0")


def _channel_number(text: str) -> int:
    try:
        return _checks.integer("channel", int(text), 1, N_CHANNELS)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a channel number 1..{N_CHANNELS}") from None


def _iso_date(text: str) -> str:
    try:
        _dt.date.fromisoformat(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{text!r} is not a date YYYY-MM-DD ({exc})") from None
    return text


def _channels(text: str, option: str = "--channels"):
    try:
        ch = [int(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"{option}: {text!r} is not a comma-separated list of channel numbers") from None
    if not all(1 <= c <= N_CHANNELS for c in ch):
        raise ValueError(f"{option}: {text!r}: channel numbers are 1..{N_CHANNELS}")
    if option == "--channels" and (ch == [MAG_CHANNEL] or ch == [MAG_CHANNEL] * 3):
        return [MAG_CHANNEL]
    if len(ch) != 3 or MAG_CHANNEL in ch:
        example = "22,21,20) or 23 for the de-multiplexed magnetometer" if option == "--channels" else "19,18,17)"
        raise ValueError(f"{option}: {text!r}: give three channels X,Y,Z (e.g. {example}")
    return ch


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="gaitwatch calibrate", description=plain(__doc__).replace("::\n", ":\n"),
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="kind", metavar="KIND", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("file", metavar="FILE", help="GaitWatch recording (.mat or SD dump)")
    common.add_argument("--json", action="store_true", help="print one JSON object")
    common.add_argument("--base-profile", metavar="TOML", help="channel map and base constants "
                                                                "(default: the manual's profile)")
    common.add_argument("--profile", metavar="OUT.toml", help="also write the result into a device profile")
    common.add_argument("--overwrite", action="store_true", help="replace an existing --profile file")
    common.add_argument("--date", metavar="YYYY-MM-DD", type=_iso_date, help="calibration date of --profile "
                                                             "(default: the recording's date, else today)")
    common.add_argument("--no-check-kind", action="store_true",
                        help="accept a channel the profile maps to another kind of sensor")
    common.add_argument("--tolerance", type=_tolerance, default="auto",
                        help="quasi-static detector tolerance in counts, or 'auto' (default): "
                             "max(30, 8 x the noise), 30 being the lab's")
    common.add_argument("--accept-scale-change", action="store_true",
                        help=f"keep a result whose scale is more than {100 * MAX_SCALE_CHANGE:g} %% from the base "
                             "profile's (refused by default: the wrong recording or axis gives a "
                             "plausible-looking wrong constant)")

    g = sub.add_parser("gyro", parents=[common], help="gyroscope bias and scale from 180-degree turns")
    g.add_argument("--channel", type=_channel_number, required=True, metavar="N")
    g.add_argument("--sense", type=int, choices=(1, -1), help="sense compensation (default: the profile's)")
    g.add_argument("--turn-angle", type=_POSITIVE, default=180.0, help="degrees per turn (default 180)")
    g.add_argument("--min-static", type=_POSITIVE, default=1.0, help="shortest static period, s (default 1)")
    g.add_argument("--static", metavar="START:STOP", help="sample range of the static period (override)")
    g.add_argument("--turns", metavar="A:B,...", help="sample ranges of the positive turns (override)")
    g.add_argument("--no-check-signal", action="store_true",
                   help="calibrate even if the signal does not look like a gyroscope's (rests at different levels)")
    g.add_argument("--lab", action="store_true",
                   help="the lab's procedure: bias = mode of the static period, one bias for every turn "
                        "(default: clipped mean of every rest, each turn against the bias of its own rests)")

    a = sub.add_parser("acc2", parents=[common], help="two-position calibration of a biaxial accelerometer axis")
    a.add_argument("--channel", type=_channel_number, required=True, metavar="N")
    a.add_argument("--min-duration", type=_POSITIVE, default=1.0, help="shortest position, s (default 1)")
    a.add_argument("--min-separation", type=_NONNEGATIVE, help="distinct positions differ by more than this, "
                                                        "counts (default: the tolerance)")
    a.add_argument("--positions", metavar="A:B,...", help="sample ranges of the positions (override)")

    e = sub.add_parser("ellipsoid", parents=[common], help="9-parameter ellipsoid fit (trunk acc or magnetometer)")
    e.add_argument("--channels", required=True, metavar="X,Y,Z", help="three channels in x, y, z order, or 23")
    e.add_argument("--radius", type=_POSITIVE, help="reference magnitude: 1 (g, default for an accelerometer) or "
                                                   "the local field in Gauss (default: the profile's)")
    e.add_argument("--min-duration", type=_POSITIVE, default=1.0, help="shortest position, s (default 1)")
    e.add_argument("--statistic", choices=("mean", "mode"), default="mean",
                   help="value of a position fed to the fit (default mean)")
    e.add_argument("--positions", metavar="A:B,...", help="sample ranges: positions (acc) or samples to use (mag)")
    e.add_argument("--gyro-channels", metavar="X,Y,Z",
                   help="accelerometer turned by hand: gyroscope channels in x, y, z order (the accelerometer's "
                        "axes), converted with the base profile's constants; the fit models the rotation's "
                        "centripetal acceleration and fits the lever arm")
    e.add_argument("--no-trim", action="store_true",
                   help="keep the lab's quasi-static intervals whole (default: trim each to its still core)")
    return p


def _check_axis_order(base, channels: list[int], option: str) -> None:
    """The channels must be one unit's x, y and z, in that order (the fit's S and b are in that order)."""
    specs = [base.spec(c) for c in channels]
    units = {sp.unit for sp in specs}
    if len(units) != 1 or [sp.axis for sp in specs] != ["x", "y", "z"]:
        got = ", ".join(f"{c} = {sp.unit} {sp.sensor} {sp.axis}" for c, sp in zip(channels, specs))
        want = {u: ",".join(str(base.channel_of(u, specs[0].sensor, a)) for a in "xyz")
                for u in sorted(units) if all(_has(base, u, specs[0].sensor, a) for a in "xyz")}
        hint = "; ".join(f"{u}: {v}" for u, v in want.items()) or "a triaxial unit's x, y, z channels"
        raise ValueError(f"{option} {','.join(map(str, channels))}: give one unit's x, y, z channels in that "
                         f"order (profile {base.name!r}: {got}); e.g. {hint} (or --no-check-kind)")


def _has(base, unit: str, sensor: str, axis: str) -> bool:
    try:
        base.channel_of(unit, sensor, axis)
    except KeyError:
        return False
    return True


def _gyro_rps(rec, channels: list[int], base, check: bool) -> np.ndarray:
    """Gyroscope channels (x, y, z order) in rad/s with the profile's constants, (n, 3)."""
    out = []
    if check:
        for c in channels:
            check_channel_kind(base, c, "gyro", "--gyro-channels")
        _check_axis_order(base, channels, "--gyro-channels")
    for c in channels:
        spec = base.spec(c)
        try:
            cal = base.gyro[spec.unit][spec.axis]
        except KeyError:
            raise ValueError(f"--gyro-channels: channel {c} has no gyroscope calibration in profile "
                             f"{base.name!r}") from None
        raw = rec.channel(c).astype(float)
        w = np.radians(apply_gyro(raw, cal))
        w[saturated_counts(raw)] = np.nan  # at the rails: the rate is unknown (the fit skips those samples)
        out.append(w)
    return np.stack(out, axis=1)


def _fmt(x) -> str:
    return f"{x:.6g}" if isinstance(x, float) else str(x)


def _clean(obj):
    """Make a result dict JSON-safe (NaN -> null, numpy -> Python)."""
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _scale_change(args, base, res, chans=None, radius=None) -> str | None:
    """Why the result is refused when its scale is far from the base profile's (None when it is not).

    A recording of another manoeuvre or axis gives a plausible-looking constant
    (the gyroscope "calibrated" on the accelerometer's manoeuvre: -49 %, from 2
    turns); real units differ from the manual's by a few percent, and the
    calibration flags more than ``MAX_SCALE_CHANGE``. The command refuses it
    (exit 2, no profile written) unless ``--accept-scale-change``.
    """
    limit = 100 * MAX_SCALE_CHANGE
    if args.kind in ("gyro", "acc2"):
        spec = base.spec(args.channel)
        sensor = "gyro" if args.kind == "gyro" else "acc"
        ref = getattr(base, sensor).get(spec.unit, {}).get(spec.axis) if spec.sensor == sensor else None
        if ref is None:
            return None
        k = res.scale if args.kind == "gyro" else res.k
        pct = 100 * (k / ref.k - 1.0)
        if abs(pct) <= limit:
            return None
        what = (f"scale {k:.4g} counts per deg/s" if args.kind == "gyro" else f"k = {k:.4g} g per count")
        manoeuvre = ("the calibration device's turns of this axis" if args.kind == "gyro"
                     else "the two-position manoeuvre of this axis")
        return (f"channel {args.channel} ({spec.unit} {spec.sensor} {spec.axis}): {what} is {pct:+.0f} % from the "
                f"base profile's {ref.k:.4g}, more than {limit:g} %: is this the recording of {manoeuvre}? "
                f"Nothing written; --accept-scale-change keeps the result")
    mag = chans == [MAG_CHANNEL]
    ref, ref_radius = (base.trunk_mag, base.local_field_gauss) if mag else (base.trunk_acc, 1.0)
    ratio = np.diag(res.fit.S) * radius / (np.diag(ref.S_array) * ref_radius)
    worst = float(np.max(np.abs(ratio - 1.0)))
    if not worst * 100 > limit:
        return None
    return (f"channels {args.channels}: the ellipsoid's scales {np.round(np.diag(res.fit.S), 4).tolist()} (radius "
            f"{radius:g}) are up to {100 * worst:.0f} % from the base profile's (radius {ref_radius:g}), more than "
            f"{limit:g} %: the right channels, recording and radius? Nothing written; --accept-scale-change "
            "keeps the result")


def run(args) -> dict:
    """Run one calibration from parsed arguments; returns the result dict (and writes --profile)."""
    if args.profile and Path(args.profile).is_dir():
        raise ValueError(f"--profile {args.profile}: is a directory; give the profile file to write")
    rec = read_recording(args.file)
    base = load_profile(args.base_profile) if args.base_profile else default_profile()
    check = not args.no_check_kind
    if args.kind == "gyro":
        res = calibrate_gyro(rec.channel(args.channel), rec.fs_hz, sense=args.sense, channel=args.channel,
                             profile=base, check_kind=check, check_signal=not args.no_check_signal,
                             turn_angle_deg=args.turn_angle,
                             tolerance_counts=args.tolerance, min_static_s=args.min_static,
                             static_range=(_ranges(args.static, "--static") or [None])[0],
                             turn_ranges=_ranges(args.turns, "--turns"),
                             bias_method="mode" if args.lab else "rests",
                             turn_bias="global" if args.lab else "local")
        out = res.to_dict()
        update = {}
        if args.profile:
            spec = base.spec(args.channel)
            update = dict(gyro={(spec.unit, spec.axis): res})
    elif args.kind == "acc2":
        res = calibrate_two_position(rec.channel(args.channel), rec.fs_hz, channel=args.channel, profile=base,
                                     check_kind=check, tolerance_counts=args.tolerance,
                                     min_duration_s=args.min_duration, min_separation_counts=args.min_separation,
                                     position_ranges=_ranges(args.positions, "--positions"))
        out = res.to_dict()
        update = {}
        if args.profile:
            spec = base.spec(args.channel)
            update = dict(acc={(spec.unit, spec.axis): res})
    else:
        chans = _channels(args.channels)
        if chans == [MAG_CHANNEL] and args.gyro_channels:
            raise ValueError("--gyro-channels: only for an accelerometer (the magnetometer feels no acceleration)")
        if chans == [MAG_CHANNEL]:
            if check:
                check_channel_kind(base, MAG_CHANNEL, "mag", "the magnetometer ellipsoid")
            radius = args.radius if args.radius is not None else base.local_field_gauss
            res = calibrate_magnetometer(demultiplex_magnetometer(rec.channel(MAG_CHANNEL)), radius=radius,
                                         base=base.trunk_mag, sample_ranges=_ranges(args.positions, "--positions"))
            update = dict(trunk_mag=res)
        else:
            if check:
                for c in chans:
                    check_channel_kind(base, c, "acc", "the accelerometer ellipsoid")
                _check_axis_order(base, chans, "--channels")
            radius = args.radius if args.radius is not None else 1.0
            v = np.stack([rec.channel(c) for c in chans], axis=1).astype(float)
            gyro = None
            if args.gyro_channels:
                gch = [int(x) for x in _channels(args.gyro_channels, "--gyro-channels")]
                gyro = _gyro_rps(rec, gch, base, check)
                if check and base.spec(gch[0]).unit != base.spec(chans[0]).unit:
                    raise ValueError(f"--gyro-channels {args.gyro_channels}: the {base.spec(gch[0]).unit} "
                                     f"gyroscope, but --channels {args.channels} is the "
                                     f"{base.spec(chans[0]).unit} accelerometer; give the same unit's")
            res = calibrate_trunk_accelerometer(v, rec.fs_hz, radius=radius, base=base.trunk_acc,
                                                tolerance=args.tolerance, min_duration_s=args.min_duration,
                                                statistic=args.statistic, channels=tuple(chans),
                                                position_ranges=_ranges(args.positions, "--positions"),
                                                gyro_rps=gyro, core_n_sigma=None if args.no_trim else CORE_N_SIGMA)
            update = dict(trunk_acc=res)
        out = res.to_dict()
    if not args.accept_scale_change:
        why = _scale_change(args, base, res, chans if args.kind == "ellipsoid" else None,
                            radius if args.kind == "ellipsoid" else None)
        if why:
            raise CalibrationError(why)
    out["file"] = str(args.file)
    if args.profile:
        date = args.date or recording_date(rec)
        prof = profile_with_calibrations(base, calibration_date=date, **update)
        path = write_dated_profile(prof, args.profile, overwrite=args.overwrite,
                                   comment=f"gaitwatch calibrate {args.kind} {args.file}")
        out["profile"] = str(path)
    return out


def _print_text(out: dict) -> None:
    kind = out["kind"]
    if kind == "gyro":
        print(f"gyroscope channel {out['channel']}: bias {out['bias']:.1f} counts, "
              f"scale {out['scale']:.4f} counts per deg/s (sense {out['sense']:+d})")
        print(f"  {len(out['turns'])} positive turns, per-turn spread {_fmt(out['scale_spread_pct'])} %, "
              f"{out['n_negative_turns']} turns of the other sense, {out['n_saturated']} saturated samples")
        for (a, b), k in zip(out["turns"], out["turn_scales"]):
            print(f"  turn {a}:{b}  k = {k:.4f}")
    elif kind == "acc2":
        print(f"accelerometer channel {out['channel']}: k = {out['k']:.6g} g per count, b = {out['b']:.6g} g "
              f"(+1 g at {out['plus_counts']:.0f}, -1 g at {out['minus_counts']:.0f} counts)")
        for p in out["positions"]:
            print(f"  position {p['start']}:{p['stop']}  mean {p['mean']:.1f}  mode {p['mode']:.0f}")
    else:
        S = np.array(out["S"])
        print(f"ellipsoid ({out['sensor']}, channels {out['channels']}), radius {out['radius']:g}:")
        for row in S:
            print("  S  " + "  ".join(f"{v:12.6g}" for v in row))
        print("  b  " + "  ".join(f"{v:12.6g}" for v in out["b"]))
        if out.get("b_se") is not None:
            print("  +- " + "  ".join(f"{_fmt(v):>12}" for v in out["b_se"]) + "  (standard errors of b)")
        if out.get("lever_arm_m") is not None:
            print("  lever arm (m) " + "  ".join(f"{v:+.4f}" for v in out["lever_arm_m"])
                  + "  (from the centre of the hand's rotation)")
        print(f"  {out['n_points']} points; residual of |v| - R: before {_fmt(out['residual_before'])}, "
              f"after {_fmt(out['residual_after'])} ({_fmt(out['residual_after_pct'])} % of R)")
    for f in out.get("flags", []):
        print(f"  note: {f}")
    if "profile" in out:
        print(f"profile written: {out['profile']}")


def main(argv=None) -> int:
    """Entry point of ``gaitwatch calibrate``; returns the exit status."""
    args = _parser().parse_args(list(sys.argv[1:] if argv is None else argv))
    try:
        out = run(args)
    except (GaitWatchError, ValueError, KeyError, OSError) as exc:
        msg = str(exc.args[0] if isinstance(exc, KeyError) and exc.args else exc)
        where = "" if msg.startswith(str(args.file)) else f"{args.file}: "
        print(f"gaitwatch calibrate {args.kind}: {where}error: {msg}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(_clean(out)))
    else:
        _print_text(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
