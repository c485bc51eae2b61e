"""How a whole study run scales with the number of trials (issue 14's measurement).

For each size (5, 10, 20, 40 trials: 1 subject x 1 trial per experiment, 1 x 2,
2 x 2, 4 x 2; or ``default``, the default study), :func:`bench_study`
simulates a study (seed 5 by default, ``realism="lab"``) into a temporary
folder and times ``gaitwatch study run --force`` on it in a fresh process,
with the workers asked for and, side by side in the same run, with one worker
and (``against``) with the library and notebooks of an older git revision
(a temporary worktree first on ``PYTHONPATH``; its ``summary.csv`` is
compared byte for byte with this checkout's): the wall time, the trials per
minute and the peak memory of the whole process tree (the command, its
workers and their kernels: the sum of their proportional set sizes, each
shared page counted once; read from ``/proc`` every 0.5 s, so on Linux
only: elsewhere it is not reported). Simulating is not timed. The machine is
shared and noisy: compare the columns of one run (the ratios), not runs of
different days. Before the timed runs, each library (this checkout's and
the older revision's, whose worktree gets its bytecode compiled first) runs
the 5-trial study once untimed, so that every timed run finds its numba
functions compiled and cached, as a lab's second run does (``warm=False``:
no warm-up).

Commands (:mod:`gaitwatch_lib.cli.bench.study`)::

    gaitwatch bench study --trials 5,10,20,40 --workers 2
    gaitwatch bench study --trials default,40 --baseline-workers 0 --against 73bb6ce
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

#: Trials per study size -> (subjects, trials per experiment); 5 experiments each.
SIZES = {5: (1, 1), 10: (1, 2), 20: (2, 2), 40: (4, 2)}


def study_shape(n_trials: int) -> tuple[int, int]:
    """(subjects, trials per experiment) of a study of ``n_trials`` trials (a multiple of 5)."""
    if n_trials in SIZES:
        return SIZES[n_trials]
    if n_trials < 5 or n_trials % 5:
        raise ValueError(f"trials={n_trials!r}: must be a multiple of 5 (5 experiments per subject and repetition)")
    reps = n_trials // 5
    return (reps // 2, 2) if reps % 2 == 0 else (reps, 1)


def _children(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as fh:
            return [int(p) for p in fh.read().split()]
    except OSError:
        return []


def _pss_kb(pid: int) -> int | None:
    try:
        with open(f"/proc/{pid}/smaps_rollup") as fh:
            for line in fh:
                if line.startswith("Pss:"):
                    return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        return None
    return None


def tree_rss_mb(pid: int, pss: bool = True) -> float | None:
    """Memory (MB) of a process and all its descendants, from ``/proc``; None where there is none.

    With ``pss`` (default) the proportional set size: a page shared by k
    processes (the libraries every worker and kernel maps: numpy, scipy,
    llvmlite, ...) counts 1/k in each, so the sum is the memory the tree
    holds; the plain sum of resident sizes would count those pages once per
    process. Falls back to the resident size where ``smaps_rollup`` is
    missing (Linux before 4.14).
    """
    if not Path("/proc").is_dir():
        return None
    total, todo = 0, [pid]
    while todo:
        p = todo.pop()
        kb = _pss_kb(p) if pss else None
        if kb is not None:
            total += kb * 1024
        else:
            try:
                with open(f"/proc/{p}/statm") as fh:
                    total += int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
            except (OSError, ValueError, IndexError):
                continue
        todo += _children(p)
    return total / 1e6


def run_timed(manifest, out_dir, workers: int, sample_s: float = 0.5, pythonpath: str | None = None) -> dict:
    """``gaitwatch study run MANIFEST --out OUT --workers W --force`` in a fresh process: seconds, peak MB, status.

    ``pythonpath``: a library checkout to run instead of this one (put first
    on ``PYTHONPATH``; the notebooks' kernels inherit it).
    """
    cmd = [sys.executable, "-m", "gaitwatch_lib", "study", "run", str(manifest), "--out", str(out_dir),
           "--workers", str(workers), "--force"]
    env = dict(os.environ)
    if pythonpath:
        env["PYTHONPATH"] = str(pythonpath) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env,
                            cwd=str(pythonpath) if pythonpath else None)
    peak = [0.0]
    done = threading.Event()

    def sample():
        while not done.is_set():
            mb = tree_rss_mb(proc.pid)
            if mb is not None:
                peak[0] = max(peak[0], mb)
            done.wait(sample_s)

    th = threading.Thread(target=sample, daemon=True)
    th.start()
    _, err = proc.communicate()
    seconds = time.perf_counter() - t0
    done.set()
    th.join()
    return {"seconds": seconds, "peak_mb": peak[0] if Path("/proc").is_dir() else None,
            "exit": proc.returncode, "stderr_tail": err[-500:] if proc.returncode else ""}


@contextlib.contextmanager
def checkout(rev: str):
    """A temporary git worktree of ``rev`` of this repository (removed afterwards); yields ``(path, commit)``.

    Raises
    ------
    ValueError
        ``rev`` is not a commit of this repository.
    """
    from gaitwatch_lib.paths import REPO_ROOT

    found = subprocess.run(["git", "rev-parse", "--verify", "--quiet", f"{rev}^{{commit}}"], cwd=REPO_ROOT,
                           capture_output=True, text=True)
    if found.returncode:
        raise ValueError(f"against={rev!r}: not a commit of {REPO_ROOT}")
    commit = found.stdout.strip()
    with tempfile.TemporaryDirectory(prefix="gaitwatch-bench-rev-") as tmp:
        path = Path(tmp) / "checkout"
        subprocess.run(["git", "worktree", "add", "--detach", "--quiet", str(path), commit], cwd=REPO_ROOT,
                       check=True, capture_output=True)
        try:  # its bytecode, as bootstrap.py compiles this checkout's (no process writes it where
            # PYTHONDONTWRITEBYTECODE is set)
            subprocess.run([sys.executable, "-m", "compileall", "-q", "-j", "0", str(path / "gaitwatch_lib")],
                           check=True, capture_output=True)
            yield path, commit
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(path)], cwd=REPO_ROOT, capture_output=True)


def _study_of(n, base: Path, seed: int):
    from gaitwatch_lib.paths import default_study_manifest
    from gaitwatch_lib.simulate.study import simulate_study
    from gaitwatch_lib.study_manifest import load_study

    if n == "default":
        return load_study(default_study_manifest())
    subjects, tpe = study_shape(int(n))
    return simulate_study(base / f"study_{n}", seed=seed, n_subjects=subjects, trials_per_experiment=tpe)


def bench_study(trials=(5, 10, 20, 40), workers: int = 2, seed: int = 5, baseline_workers: int | None = 1,
                work_dir=None, against: str | None = None, warm: bool = True) -> list[dict]:
    """Time a study run per size with ``workers``, and side by side ``baseline_workers`` and an older revision.

    Parameters
    ----------
    trials : sequence of int or "default", default (5, 10, 20, 40)
        Study sizes (multiples of 5), or ``"default"``: the default study
        (``data/default_study``, what ``gaitwatch reports`` builds).
    workers : int, default 2
    seed : int, default 5
        Seed of the simulated studies.
    baseline_workers : int or None, default 1
        A comparison column with this many workers; None: none.
    work_dir : path, optional
        Where the studies and outputs go (default: a temporary folder, removed).
    against : str, optional
        A git revision of this repository (e.g. the commit before a change):
        the same command, with ``workers``, run with that revision's library
        and notebooks (a temporary worktree), and its ``summary.csv``
        compared byte for byte with this checkout's.
    warm : bool, default True
        Run each library once, untimed, on the 5-trial study first (its numba
        cache filled; see the module docstring).

    Returns
    -------
    list of dict
        Per size and run: ``trials``, ``run`` (``"workers"``, ``"baseline"``,
        ``"against"``), ``workers``, ``seconds``, ``trials_per_min``,
        ``peak_mb``, ``exit``, ``stderr_tail``, and for ``"against"``
        ``summary_identical`` (bool) and ``commit``.
    """
    rows = []
    with contextlib.ExitStack() as stack:
        tmp = stack.enter_context(tempfile.TemporaryDirectory(prefix="gaitwatch-bench-study-"))
        base = Path(work_dir) if work_dir else Path(tmp)
        old = stack.enter_context(checkout(against)) if against else None
        if warm:
            small = _study_of(5, base / "warm-up", seed)  # its own folder: a timed size 5 simulates its own
            for path in [None] + ([old[0]] if old else []):
                run_timed(small.path, base / "warm-up" / "out", workers, pythonpath=path)
        for n in trials:
            study = _study_of(n, base, seed)
            runs = [("workers", workers, None)] + ([("baseline", baseline_workers, None)] if baseline_workers else [])
            runs += [("against", workers, old[0])] if old else []
            for kind, w, path in runs:
                out = base / f"out_{n}_{kind}"
                r = run_timed(study.path, out, w, pythonpath=path)
                row = {"trials": len(study.trials), "size": n, "run": kind, "workers": w, "seconds": r["seconds"],
                       "trials_per_min": 60.0 * len(study.trials) / r["seconds"], "peak_mb": r["peak_mb"],
                       "exit": r["exit"], "stderr_tail": r["stderr_tail"]}
                if kind == "against":
                    mine, theirs = base / f"out_{n}_workers" / "summary.csv", out / "summary.csv"
                    row.update(commit=old[1][:10], summary_identical=mine.exists() and theirs.exists()
                               and mine.read_bytes() == theirs.read_bytes())
                rows.append(row)
    return rows


def format_table(rows) -> str:
    """Time, trials per minute and peak memory per size and run, side by side, with the ratios.

    Examples
    --------
    >>> rows = [dict(trials=5, size=5, run="workers", workers=2, seconds=60.0, trials_per_min=5.0, peak_mb=400.0,
    ...              exit=0),
    ...         dict(trials=5, size=5, run="baseline", workers=1, seconds=90.0, trials_per_min=3.3, peak_mb=380.0,
    ...              exit=0)]
    >>> print(format_table(rows).splitlines()[3])
         5     60.0         5.0      400     90.0         3.3      380    1.50x
    """
    def cell(r):
        if r is None:
            return f"{'-':>9s}{'-':>12s}{'-':>9s}"
        mb = f"{r['peak_mb']:.0f}" if r["peak_mb"] is not None else "-"
        flag = "" if r["exit"] == 0 else f" (exit {r['exit']})"
        return f"{r['seconds']:9.1f}{r['trials_per_min']:12.1f}{mb:>9s}{flag}"

    kinds = [k for k in ("workers", "baseline", "against") if any(r["run"] == k for r in rows)]
    first = {k: next(r for r in rows if r["run"] == k) for k in kinds}
    names = {"workers": f"this checkout, {first['workers']['workers']} worker(s)" if "workers" in first else "",
             "baseline": f"this checkout, {first['baseline']['workers']} worker(s)" if "baseline" in first else "",
             "against": (f"commit {first['against']['commit']}, {first['against']['workers']} worker(s)"
                         if "against" in first else "")}
    cols = f"{'s':>9s}{'trials/min':>12s}{'peak MB':>9s}"
    head = f"{'trials':>6s}" + cols + "".join(cols + f"{'ratio':>9s}" for _ in kinds[1:])
    if "against" in kinds:
        head += "  summary.csv"
    lines = ["gaitwatch study run --force (simulating not timed); ratio = its seconds / the first column's; "
             "peak MB: the process tree's proportional set size (shared pages counted once)",
             "columns: " + " | ".join(names[k] for k in kinds), head]
    sizes = list(dict.fromkeys(r["size"] for r in rows))
    for n in sizes:
        get = {k: next((r for r in rows if r["size"] == n and r["run"] == k), None) for k in kinds}
        a = get[kinds[0]]
        line = f"{(a or {}).get('trials', 0):6d}{cell(a)}"
        for k in kinds[1:]:
            b = get[k]
            ratio = f"{b['seconds'] / a['seconds']:.2f}x" if a and b else "-"
            line += f"{cell(b)}{ratio:>9s}"
        if "against" in kinds and get["against"] is not None:
            line += "  identical" if get["against"].get("summary_identical") else "  DIFFERS"
        lines.append(line + ("  (default study)" if n == "default" else ""))
    numeric = [n for n in sizes if n != "default"]
    if len(numeric) >= 2 and "workers" in kinds:
        f = next(r for r in rows if r["size"] == numeric[0] and r["run"] == "workers")
        la = next(r for r in rows if r["size"] == numeric[-1] and r["run"] == "workers")
        lines.append(f"growth {f['trials']} -> {la['trials']} trials ({f['workers']} workers): time x"
                     f"{la['seconds'] / f['seconds']:.2f} for trials x{la['trials'] / f['trials']:.0f}")
    return "\n".join(lines) + "\n"
