"""``gaitwatch bench NAME [ARGS]``: the benchmarks of :mod:`gaitwatch_lib.benchmarks`.

Each benchmark's command line is a module of this package (``cli/bench/NAME.py``,
with ``main(argv) -> int``); the work is done by ``gaitwatch_lib.benchmarks.NAME``.
"""

from __future__ import annotations

import importlib
import sys

#: Every benchmark, with the line ``gaitwatch bench --help`` shows for it.
BENCHMARKS = {
    "wagyromag": "real pitch rig: every pitch method, vqf and the lab's KF against the rig's angle",
    "broad": "BROAD: the quaternion filters against vqf on real trials",
    "gaitmap": "real gait: foot IMUs against foot markers",
    "speed": "samples per second of every estimator against vqf's batch filter",
    "calibration": "recovered against true constants on simulated manoeuvres; the BROAD sphere",
    "realism": "is the simulation as hard as real data: the lab's fixed KF against the truth",
    "lab": "the protocol on trials shaped like real lab recordings (turns, two-marker thighs, short captures)",
    "study": "a whole study run's time, trials per minute and peak memory per study size, against one worker",
    "events": "gait events (IC, FC) of the shank IMUs and of the markers against the simulator's true contacts",
}


def add_study_options(parser, seed: int, subjects: int = 1, trials: int = 2, tuned_on: str = "") -> None:
    """The options of a benchmark on a simulated study: ``--study`` or ``--seed --subjects --trials-per-experiment``."""
    parser.add_argument("--study", default=None, metavar="STUDY.toml", help="a simulated study (default: simulate one)")
    parser.add_argument("--seed", type=int, default=seed, help=f"seed of the simulated study (default {seed}{tuned_on})")
    parser.add_argument("--subjects", type=int, default=subjects, help=f"subjects of the simulated study (default {subjects})")
    parser.add_argument("--trials-per-experiment", type=int, default=trials, help=f"default {trials}")


def on_study(args, run, prefix: str):
    """``run(study)`` on ``args.study``, or on a study of ``args.seed`` simulated into a temporary folder (said on stdout)."""
    if args.study:
        return run(args.study)
    import tempfile

    from gaitwatch_lib.simulate.study import simulate_study

    with tempfile.TemporaryDirectory(prefix=prefix) as tmp:
        out = run(simulate_study(tmp, seed=args.seed, n_subjects=args.subjects,
                                 trials_per_experiment=args.trials_per_experiment))
    print(f"simulated study: seed {args.seed}, {args.subjects} subject(s), {args.trials_per_experiment} "
          "trial(s) per experiment, realism 'lab'")
    return out


def usage() -> str:
    width = max(map(len, BENCHMARKS))
    lines = [f"  {name:<{width}}  {text}" for name, text in BENCHMARKS.items()]
    return ("usage: gaitwatch bench NAME [ARGS]   (gaitwatch bench NAME --help for its options)\n\n"
            "benchmarks (JSON lines or tables on stdout; peers in the same run):\n" + "\n".join(lines))


def main(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        return 0 if argv else 2
    if argv[0] not in BENCHMARKS:
        print(f"gaitwatch bench: unknown benchmark {argv[0]!r}\n" + usage(), file=sys.stderr)
        return 2
    name = argv[0]
    mod = importlib.import_module(f"gaitwatch_lib.cli.bench.{name}")
    return int(mod.main(argv[1:]) or 0)
