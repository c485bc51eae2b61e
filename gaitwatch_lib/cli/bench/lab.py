"""``gaitwatch bench lab [--seed N | --seeds N,M,...] [--study STUDY.toml]``: the protocol on lab-like trials.

Simulates a ``realism="lab"`` study of a seed the methods were not tuned on
(turns, any walking direction, two-marker thighs, short mostly-standing
captures, clipped heel strikes, clocks seconds apart) into a temporary
folder, or takes a simulated study, validates every trial and prints: the
marker pitch against the truth through the turns (own sagittal plane beside
the lab's fixed plane), the synchronisation errors, the best frozen method
against vqf, and the robustness rule against the plain KF
(:mod:`~gaitwatch_lib.benchmarks.lab`). Exits 1 if a requirement fails.

--seeds N,M,... runs one study per seed and prints one line per seed (how many
segments, cells and cases meet each requirement) and, per requirement, the
seeds it fails on: whether a result holds beyond the one seed.
"""

from __future__ import annotations

import argparse
import tempfile

from gaitwatch_lib.benchmarks.lab import format_report, format_seed_table, lab_benchmark, requirements
from gaitwatch_lib.cli._help import plain


def _simulated(seed: int, args) -> dict:
    """:func:`lab_benchmark` of a lab study of ``seed`` simulated into a temporary folder."""
    from gaitwatch_lib.simulate.study import simulate_study

    with tempfile.TemporaryDirectory(prefix="gaitwatch-bench-lab-") as tmp:
        study = simulate_study(tmp, seed=seed, n_subjects=args.subjects,
                               trials_per_experiment=args.trials_per_experiment)
        return lab_benchmark(study)


def main(argv=None) -> int:
    """Print the lab benchmark; returns the exit status."""
    parser = argparse.ArgumentParser(prog="gaitwatch bench lab", description=plain(__doc__),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--study", default=None, metavar="STUDY.toml", help="a simulated study (default: simulate one)")
    parser.add_argument("--seed", type=int, default=7, help="seed of the simulated study (default 7; the parameters "
                                                             "were tuned on seed 1)")
    parser.add_argument("--seeds", default=None, metavar="N,M,...",
                        help="several seeds, one study each: a line per seed and the seeds each requirement fails on")
    parser.add_argument("--subjects", type=int, default=1, help="subjects of the simulated study (default 1)")
    parser.add_argument("--trials-per-experiment", type=int, default=2, help="default 2")
    args = parser.parse_args(argv)
    if args.seeds is not None:
        if args.study:
            parser.error("--seeds simulates its studies: give --seeds or --study, not both")
        try:
            seeds = [int(x) for x in args.seeds.split(",") if x.strip()]
        except ValueError:
            parser.error(f"--seeds {args.seeds!r}: comma-separated integers, e.g. 7,31,41")
        if not seeds:
            parser.error("--seeds: give at least one seed")
        rows = [(seed, requirements(_simulated(seed, args))) for seed in seeds]
        print(f"simulated studies: {args.subjects} subject(s), {args.trials_per_experiment} trial(s) per experiment, "
              "realism 'lab'")
        text = format_seed_table(rows)
        print(text, end="")
        return 1 if "FAILS" in text else 0
    if args.study:
        res = lab_benchmark(args.study)
    else:
        res = _simulated(args.seed, args)
        print(f"simulated study: seed {args.seed}, {args.subjects} subject(s), {args.trials_per_experiment} "
              "trial(s) per experiment, realism 'lab'")
    text = format_report(res)
    print(text, end="")
    return 1 if "FAILS" in text else 0
