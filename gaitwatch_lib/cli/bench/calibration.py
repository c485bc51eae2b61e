"""``gaitwatch bench calibration``: recovered against true calibration constants on the simulated study.

Usage::

    gaitwatch bench calibration [--study STUDY.toml] [--seed N] [--noise-scale X] [--gyro-lab] [--no-real]
    gaitwatch bench calibration --seeds A-B [--noise-scale X] [--gyro-lab]
    gaitwatch bench calibration --broad-sensitivity

Every calibration of chapters 2 and 3 on the simulated manoeuvres of the
study's seed (default: the default study), each constant beside the true one
(:func:`~gaitwatch_lib.benchmarks.calibration.evaluate_simulated_calibration`),
then the accelerometer's sphere on a real BROAD trial turned by hand, with
and without the lever arm (needs ``../shared``; ``--no-real`` skips it).
``--seeds`` gives a summary per row over several seeds (in parallel
processes; no BROAD lines); ``--broad-sensitivity`` only the BROAD offsets
over a grid of detector settings. Exit status 0 when every counted row
(simulated, and BROAD with the lever arm) is within tolerance, 1 otherwise,
2 when the BROAD trial is missing for ``--broad-sensitivity``.
"""

from __future__ import annotations

import argparse
import sys

from gaitwatch_lib.benchmarks.calibration import (broad_sensitivity, default_broad_trial, evaluate_real_broad,
    evaluate_seeds, evaluate_simulated_calibration, format_rows, format_seed_summary, format_sensitivity,
    parse_seeds)
from gaitwatch_lib.calibration.trunk import BROAD_MIN_DURATION_S, BROAD_TOLERANCE_MS2
from gaitwatch_lib.cli._help import plain
from gaitwatch_lib.paths import default_study_manifest
from gaitwatch_lib.study_manifest import load_study


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="gaitwatch bench calibration",
                                 description=plain(__doc__).replace("::\n", ":\n"),
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--study", default=None, metavar="STUDY.toml",
                    help="study manifest whose seed and noise scale to use (default: the default study)")
    ap.add_argument("--seed", type=int, metavar="N", help="simulation seed (default: the study's)")
    ap.add_argument("--noise-scale", type=float, metavar="X", help="sensor noise multiplier (default: the study's)")
    ap.add_argument("--seeds", metavar="A-B,...",
                    help="several seeds, e.g. 1-10 or 3,7,20131210: a summary per row (worst error, how many seeds "
                         "within tolerance) instead of the full table")
    ap.add_argument("--gyro-lab", action="store_true",
                    help="gyroscopes by the lab's procedure (bias = mode of the static period, one bias for every "
                         "turn), for comparison with the default")
    ap.add_argument("--no-real", action="store_true", help="skip the real-data (BROAD) line")
    ap.add_argument("--broad-sensitivity", action="store_true",
                    help="only the BROAD offsets over a grid of detector settings, the 9-parameter fit beside "
                         "the fit with the lever arm")
    return ap


def main(argv=None) -> int:
    """Run the benchmark, print its tables; returns the exit status (see the module's docstring)."""
    args = _parser().parse_args(argv)
    broad = default_broad_trial()
    if args.broad_sensitivity:
        if not broad.exists():
            print(f"{broad}: not present", file=sys.stderr)
            return 2
        print(f"Real data: {broad.name} (already calibrated, m/s^2): offsets over detector settings")
        print(format_sensitivity(broad_sensitivity(broad)))
        return 0
    seed, noise = args.seed, args.noise_scale
    if seed is None or noise is None:
        st = load_study(args.study or default_study_manifest())
        seed = st.simulation.seed if seed is None else seed
        noise = st.simulation.noise_scale if noise is None else noise
    if args.seeds:
        by_seed = evaluate_seeds(parse_seeds(args.seeds), float(noise), gyro_lab=args.gyro_lab)
        print(f"Simulated study, seeds {args.seeds}, noise scale {noise:g}: recovered vs TRUE constants")
        print(format_seed_summary(by_seed))
        return 0 if all(r.ok for rows in by_seed.values() for r in rows if r.counted) else 1
    rows = evaluate_simulated_calibration(int(seed), float(noise), gyro_lab=args.gyro_lab)
    print(f"Simulated study, seed {seed}, noise scale {noise:g}: recovered vs TRUE constants")
    print(format_rows(rows))
    ok = all(r.ok for r in rows if r.counted)
    if not args.no_real:
        if broad.exists():
            real, _ = evaluate_real_broad(broad)
            print(f"\nReal data: {broad.name} (already calibrated, m/s^2), detector tolerance "
                  f"{BROAD_TOLERANCE_MS2:g} m/s^2, positions >= {BROAD_MIN_DURATION_S:g} s, rigid-body "
                  "acceleration of the hand's rotation modelled (lever arm fitted)")
            print(format_rows(real))
            ok = ok and all(r.ok for r in real if r.counted)
            plain_rows, _ = evaluate_real_broad(broad, lever_arm=False)
            print("\nThe same without the rigid-body term (9 parameters only), for comparison:")
            print(format_rows(plain_rows))
        else:
            print(f"\nReal data: {broad} not present; line skipped")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
