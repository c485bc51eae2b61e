"""``gaitwatch bench wagyromag DIR``: pitch RMSE on the lab's Wagyromag rig (every rig method, vqf, the lab's KF).

Usage::

    gaitwatch bench wagyromag DIR [--methods A,B] [--no-lab]
    gaitwatch bench wagyromag DIR --tune [--train 01,...] [--write [PATH] [--overwrite]]

DIR holds pitch_fast_slow_*.CSV and the two calibration files. One JSON line
per trial and method, then one per method with "trial": "mean" (its sd_deg
and n_trials); RMSE from sample 300 on against the rig's absolute angle
(:mod:`~gaitwatch_lib.benchmarks.wagyromag`). The methods run with the
parameters frozen in gaitwatch_lib/params/wagyromag.toml; the lab's filters
(lab-...-optimised-per-trial) are optimised on each scored trial.

--tune tunes every method with frozen parameters on the --train trials
(default 01-08) and prints one JSON line per method; --write also writes the
parameter file (default the library's gaitwatch_lib/params/wagyromag.toml),
atomically, replacing an existing file only with --overwrite.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from gaitwatch_lib.benchmarks.wagyromag import TRAIN_DEFAULT, params_file, run, select, tune_all, tune_records
from gaitwatch_lib.cli._help import plain
from gaitwatch_lib.datasets.wagyromag import TUNED, WAGYROMAG_PARAMS_FILE, load_wagyromag_trials
from gaitwatch_lib.orientation.params import write_params_file


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="gaitwatch bench wagyromag", description=plain(__doc__).replace("::\n", ":\n"),
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dir", help="folder with pitch_fast_slow_*.CSV and the calibration files")
    p.add_argument("--tune", action="store_true",
                   help="tune every method's parameters on the --train trials and print them")
    p.add_argument("--train", default=",".join(TRAIN_DEFAULT),
                   help="comma-separated trial names used by --tune (default 01-08)")
    p.add_argument("--write", nargs="?", const=str(WAGYROMAG_PARAMS_FILE), default=None, metavar="PATH",
                   help="with --tune: write the parameter file (default: the library's wagyromag.toml)")
    p.add_argument("--overwrite", action="store_true", help="with --write: replace an existing file")
    p.add_argument("--methods", default=None, help="comma-separated subset of methods (default: all)")
    p.add_argument("--no-lab", action="store_true", help="skip the lab's per-trial optimised filters")
    return p


def main(argv=None) -> int:
    """Run the benchmark (or the tuning); returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    wanted = set(args.methods.split(",")) if args.methods else None
    select(wanted)  # unknown names are refused before anything is loaded
    if args.write is not None and not args.tune:
        parser.error("--write needs --tune")
    if args.write is not None and wanted and set(TUNED) - wanted:
        parser.error(f"--write needs every tuned method; leave out --methods (tuned: {', '.join(TUNED)})")
    if args.write is not None and Path(args.write).exists() and not args.overwrite:
        raise FileExistsError(f"{args.write}: exists; pass --overwrite to replace it")  # before the tuning
    trials = load_wagyromag_trials(args.dir)
    if not args.tune:
        run(trials, wanted, lab=not args.no_lab)
        return 0
    names = [s.strip() for s in args.train.split(",") if s.strip()]
    train = [t for t in trials if t.name in names]
    missing = set(names) - {t.name for t in train}
    if missing:
        raise ValueError(f"--train: trials {sorted(missing)} not found in {args.dir}")
    tuned = list(tune_records(tune_all(train, wanted), [t.name for t in train], names))
    if args.write is not None:
        argv = sys.argv[1:] if argv is None else argv
        command = "gaitwatch bench wagyromag " + " ".join(shlex.quote(str(a)) for a in argv)
        path = write_params_file(args.write, params_file(tuned, [t.name for t in train], command),
                                 overwrite=args.overwrite)
        print(f"gaitwatch bench wagyromag: wrote {path}", file=sys.stderr)
    return 0
