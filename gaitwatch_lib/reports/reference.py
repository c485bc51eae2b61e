"""The reports' reference outputs: a regression check of every report's key numbers.

Each report prints its key numbers in cells marked ``# NBVAL_CHECK_OUTPUT``
(fixed-format text) and publishes the numbers its index row shows. nbval
re-executes a report and compares those cells with the run just made, which
catches non-determinism but never a change of results. This module keeps the
*reference* outputs in the repository (``tests/reference/``, one text file per
report, and the default study's ``summary.csv``), so that a fresh build is
compared with what was reviewed and committed:

- ``gaitwatch reference check [--reports DIR]`` compares a built study
  (default: ``reports/``, as ``gaitwatch reports`` writes it) with the
  reference and prints a unified diff of every difference (exit 1 if any);
- ``gaitwatch reference update [--reports DIR]`` prints the same diff and
  then writes the built outputs as the new reference, so that an intended
  change of results is a reviewed commit of ``tests/reference/``.

The test suite runs the same comparison on its own fresh build.
"""

from __future__ import annotations

import difflib
import json
from pathlib import Path

from gaitwatch_lib.atomic import write_text_atomic
from gaitwatch_lib.paths import REPO_ROOT

#: Where the reference outputs live in the repository.
REFERENCE_DIR = REPO_ROOT / "tests" / "reference"
CHECK_MARK = "# NBVAL_CHECK_OUTPUT"
SUMMARY_MIME = "application/vnd.gaitwatch.summary+json"  # as reports.publish_summary writes it


def _text(output: dict) -> str:
    """The text an output shows (stream text, or the ``text/plain`` of a result)."""
    if output.get("output_type") == "stream":
        t = output.get("text", "")
    else:
        t = output.get("data", {}).get("text/plain", "")
    return "".join(t) if isinstance(t, list) else str(t)


def checked_outputs_text(nb: dict) -> str:
    """The checked outputs of one executed notebook (a JSON dict) as reviewable text.

    One block per ``# NBVAL_CHECK_OUTPUT`` cell, headed by its ordinal and its
    first line of code, then the index numbers the notebook published.
    """
    blocks, summary = [], {}
    n = 0
    for cell in nb.get("cells", []):
        if cell.get("cell_type") != "code":
            continue
        src = "".join(cell.get("source", ""))
        for o in cell.get("outputs", []):
            if SUMMARY_MIME in o.get("data", {}):
                summary.update(o["data"][SUMMARY_MIME])
        if not src.startswith(CHECK_MARK):
            continue
        n += 1
        code = [ln for ln in src.splitlines()[1:] if ln.strip() and not ln.lstrip().startswith("#")]
        head = code[0].strip() if code else ""
        text = "".join(_text(o) for o in cell.get("outputs", []) if SUMMARY_MIME not in o.get("data", {}))
        blocks.append(f"## check {n}: {head}\n{text.rstrip()}\n")
    if summary:
        blocks.append("## index numbers\n" + "".join(f"{k}: {summary[k]}\n" for k in sorted(summary)))
    return "\n".join(blocks)


def built_outputs(reports_dir) -> dict[str, str]:
    """``{file name: text}`` of a built study: every report's checked outputs and ``summary.csv``.

    Parameters
    ----------
    reports_dir : path-like
        A folder written by ``gaitwatch reports`` (``<name>.ipynb`` per report).

    Raises
    ------
    FileNotFoundError
        If the folder holds no executed report.
    """
    d = Path(reports_dir)
    out = {}
    for p in sorted(d.glob("*.ipynb")):
        out[f"outputs/{p.stem}.txt"] = checked_outputs_text(json.loads(p.read_text()))
    if not out:
        raise FileNotFoundError(f"{d}: no executed reports (*.ipynb); build them with `gaitwatch reports`")
    if (d / "summary.csv").exists():
        out["summary.csv"] = (d / "summary.csv").read_text()
    return out


def reference_outputs(reference_dir=REFERENCE_DIR) -> dict[str, str]:
    """``{file name: text}`` of the committed reference (empty if there is none)."""
    d = Path(reference_dir)
    files = sorted(d.glob("outputs/*.txt")) + ([d / "summary.csv"] if (d / "summary.csv").exists() else [])
    return {str(p.relative_to(d)): p.read_text() for p in files}


def diff_outputs(built: dict[str, str], reference: dict[str, str]) -> list[str]:
    """Unified diffs (reference -> built), one string per file that differs, missing or extra."""
    diffs = []
    for name in sorted(set(built) | set(reference)):
        a, b = reference.get(name), built.get(name)
        if a == b:
            continue
        if a is None:
            diffs.append(f"+++ {name}: built, not in the reference\n")
        elif b is None:
            diffs.append(f"--- {name}: in the reference, not built\n")
        else:
            diffs.append("".join(difflib.unified_diff(a.splitlines(True), b.splitlines(True),
                                                      f"reference/{name}", f"built/{name}", n=1)))
    return diffs


def update_reference(built: dict[str, str], reference_dir=REFERENCE_DIR) -> list[Path]:
    """Write ``built`` as the new reference (atomically); remove reference files no longer built."""
    d = Path(reference_dir)
    written = [write_text_atomic(d / name, text, overwrite=True) for name, text in sorted(built.items())]
    for name in set(reference_outputs(d)) - set(built):
        (d / name).unlink()
    return written

