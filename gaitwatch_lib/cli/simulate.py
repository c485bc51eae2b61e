"""``gaitwatch simulate OUT_DIR``: write a simulated study (see :mod:`gaitwatch_lib.simulate`).

Usage::

    gaitwatch simulate OUT_DIR [--seed N] [--subjects N] [--trials-per-experiment N]
                               [--noise-scale X] [--realism {lab,classic}] [--overwrite]

The default study (``data/default_study``) is ``gaitwatch simulate
data/default_study --subjects 3 --trials-per-experiment 2`` with the default
seed 20131210 and the default realism ``lab`` (trials as hard as the lab's real ones: overground with turns, a
random heading in the lab, short captures, two-marker thighs, clocks
seconds apart; ``classic``: the treadmill trials, see
:mod:`gaitwatch_lib.simulate.variants`). Bad arguments are
refused before anything is simulated or written, with a message naming the
option or the path (exit status 2 from ``gaitwatch``): a negative seed, no
subject or trial, a noise scale that is negative or not finite, an
``OUT_DIR`` (or a folder above it) that is a file, an existing study without
``--overwrite``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from gaitwatch_lib.simulate.study import DEFAULT_SEED, simulate_study
from gaitwatch_lib.simulate.variants import REALISM
from gaitwatch_lib.cli._help import plain


def _check_arguments(args) -> None:
    """ValueError naming the option (and the simulator's argument) for a value out of range."""
    for option, name, value, minimum in (("--seed", "seed", args.seed, 0), ("--subjects", "n_subjects", args.subjects, 1),
                                         ("--trials-per-experiment", "trials_per_experiment",
                                          args.trials_per_experiment, 1)):
        if value < minimum:
            raise ValueError(f"{option} {value}: {name} must be a whole number >= {minimum}")
    if not (math.isfinite(args.noise_scale) and args.noise_scale >= 0):
        raise ValueError(f"--noise-scale {args.noise_scale}: noise_scale must be a finite number >= 0")


def _check_out_dir(out_dir: str, overwrite: bool) -> Path:
    """``OUT_DIR`` as a Path if a study can be written there; ValueError or FileExistsError naming it."""
    out = Path(out_dir)
    for p in [out, *out.parents]:
        if p.exists() and not p.is_dir():
            what = "OUT_DIR" if p == out else f"{p}, a folder above OUT_DIR,"
            raise ValueError(f"{out_dir}: {what} exists and is not a folder (a study is a folder of files)")
    manifest = out / "study.toml"
    if manifest.exists() and not overwrite:
        raise FileExistsError(f"{manifest}: exists; pass --overwrite to replace the study")
    return out


def main(argv=None) -> int:
    """Run the command; returns the exit status (0 on success, 2 when the study cannot be written).

    Raises
    ------
    ValueError, FileExistsError
        An option out of range or an ``OUT_DIR`` that cannot hold a study
        (``gaitwatch`` prints the message and exits with status 2).
    """
    ap = argparse.ArgumentParser(prog="gaitwatch simulate", description=plain(__doc__.splitlines()[0]),
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out_dir", metavar="OUT_DIR", help="study folder to write (study.toml and data)")
    ap.add_argument("--seed", type=int, default=DEFAULT_SEED, help=f"seed (default {DEFAULT_SEED})")
    ap.add_argument("--subjects", type=int, default=1, help="number of subjects (default 1)")
    ap.add_argument("--trials-per-experiment", type=int, default=1,
                    help="trials of each chapter-5 experiment per subject (default 1)")
    ap.add_argument("--noise-scale", type=float, default=1.0,
                    help="multiplies every sensor noise and bias level (default 1)")
    ap.add_argument("--realism", choices=REALISM, default="lab",
                    help="lab: trials as hard as the lab's real ones (turns, short captures, two-marker "
                         "thighs, ...); classic: treadmill trials (default lab)")
    ap.add_argument("--overwrite", action="store_true", help="replace existing files")
    args = ap.parse_args(argv)
    _check_arguments(args)
    _check_out_dir(args.out_dir, args.overwrite)
    t0 = time.perf_counter()
    try:
        study = simulate_study(args.out_dir, seed=args.seed, n_subjects=args.subjects,
                               trials_per_experiment=args.trials_per_experiment,
                               noise_scale=args.noise_scale, overwrite=args.overwrite, realism=args.realism)
    except OSError as exc:  # a folder that cannot be written (permissions, a full disk)
        if isinstance(exc, FileExistsError):
            raise
        print(f"gaitwatch simulate: error: {args.out_dir}: cannot write the study ({exc})", file=sys.stderr)
        return 2
    dt = time.perf_counter() - t0
    print(f"wrote {study.path}: {len(study.recordings)} manoeuvre recordings, {len(study.trials)} trials "
          f"of {len(study.subjects)} subject(s), seed {args.seed}, realism {args.realism}, in {dt:.1f} s")
    return 0
