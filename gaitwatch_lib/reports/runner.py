"""Executing the parameterised notebooks into self-contained HTML reports.

A report is a notebook from ``notebooks/`` executed by papermill with a set
of parameters, then exported to one HTML file that needs nothing from the
internet to display: figures are embedded PNG, equations are converted from
LaTeX to MathML (which browsers render natively) instead of MathJax, and the
template's remote scripts (require.js, MathJax, mermaid) are removed.

Many notebooks run in one Python process (papermill's API, about 4x faster
than one CLI call per notebook), in parallel threads (each notebook runs in
its own kernel process, so two workers use both cores). A report whose
notebook, parameters, input files and library source are unchanged since its
last build is skipped, unless ``force=True``.

``gaitwatch reports`` (and the README's first Quick start command) builds
every report of the default study; ``reports/index.html`` links them.
"""

from __future__ import annotations

import copy
import hashlib
import html
import json
import re
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from gaitwatch_lib.atomic import write_text_atomic
from gaitwatch_lib.paths import notebooks_dir, reports_dir
from gaitwatch_lib.reports.provenance import environment_fingerprint, record, sha256_file, source_fingerprint

KERNEL_NAME = "gaitwatch"


@dataclass(frozen=True)
class ReportJob:
    """One report to build.

    Attributes
    ----------
    notebook : str
        File name in ``notebooks/`` (e.g. ``"device.ipynb"``).
    name : str
        Output name: ``reports/<name>.html`` (and the executed ``.ipynb``).
    parameters : dict
        Papermill parameters (JSON-able: str, int, float, bool, lists).
    inputs : tuple of Path
        Files the report reads (hashed for provenance and for skipping).
    title : str
        Link text in the index.
    group : str
        Section of the index ("Chapters", "Experiments", ...).
    summary : dict
        Key numbers shown in the index (filled from the executed notebook's
        ``gaitwatch-summary`` output, see :func:`publish_summary`).
    """

    notebook: str
    name: str
    parameters: dict = field(default_factory=dict)
    inputs: tuple = ()
    title: str = ""
    group: str = "Reports"


@dataclass(frozen=True)
class ReportResult:
    job: ReportJob
    html_path: Path
    status: str  # "built", "skipped", "failed"
    seconds: float = 0.0
    error: str = ""
    summary: dict = field(default_factory=dict)


# --------------------------------------------------------------------------
# HTML export
# --------------------------------------------------------------------------

_CODE_SPAN = re.compile(r"(`+)(.+?)\1", re.S)
_DISPLAY_MATH = re.compile(r"\$\$(.+?)\$\$", re.S)
_INLINE_MATH = re.compile(r"(?<![\\$])\$(?!\s)([^$\n]+?)(?<!\s)\$(?!\$)")
_REMOTE_SCRIPT = re.compile(r"<script\b[^>]*>(?:(?!</script>).)*?https?://(?:(?!</script>).)*?</script>"
                            r"|<script\b[^>]*\bsrc=[\"']https?://[^>]*>\s*</script>", re.S | re.I)


def latex_to_mathml(markdown: str) -> str:
    """Replace ``$$...$$`` and ``$...$`` in Markdown by MathML (code spans untouched)."""
    from latex2mathml.converter import convert

    def conv(tex, display):
        try:
            ml = convert(tex.strip(), display="block" if display else "inline")
        except Exception:  # keep the source visible rather than lose the equation
            return f"<code>{html.escape(tex)}</code>"
        return f"\n\n<div class='gw-eq'>{ml}</div>\n\n" if display else ml

    parts, last = [], 0
    for m in _CODE_SPAN.finditer(markdown):
        parts.append((markdown[last:m.start()], True))
        parts.append((m.group(0), False))
        last = m.end()
    parts.append((markdown[last:], True))
    out = []
    for text, is_prose in parts:
        if is_prose:
            text = _DISPLAY_MATH.sub(lambda m: conv(m.group(1), True), text)
            text = _INLINE_MATH.sub(lambda m: conv(m.group(1), False), text)
        out.append(text)
    return "".join(out)


_EXPORTERS = threading.local()


def _exporter():
    """This thread's HTML exporter: made once, so its templates are compiled once (0.4 -> 0.2 s a report)."""
    from nbconvert import HTMLExporter

    ex = getattr(_EXPORTERS, "html", None)
    if ex is None:
        ex = _EXPORTERS.html = HTMLExporter(template_name="lab")
        ex.embed_images = True
    return ex


def notebook_to_html(nb) -> str:
    """Export an executed notebook node to self-contained HTML (see module docstring)."""
    nb = copy.deepcopy(nb)
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            cell.source = latex_to_mathml(cell.source)
    body, _ = _exporter().from_notebook_node(nb)
    body = _REMOTE_SCRIPT.sub("", body)
    style = ("<style>.gw-eq{overflow-x:auto;overflow-y:hidden;margin:0.6em 0} math[display=block]{font-size:1.1em}"
             " .jp-OutputArea-output table{font-size:0.9em}</style></head>")
    return body.replace("</head>", style, 1)


def remote_references(html_text: str) -> list[str]:
    """URLs the page would fetch to display (script/link/img sources): should be empty."""
    return re.findall(r"<(?:script|link|img|iframe)\b[^>]*(?:src|href)=[\"'](https?://[^\"']+)", html_text, re.I)


# --------------------------------------------------------------------------
# Execution
# --------------------------------------------------------------------------

def _cache_key(job: ReportJob) -> str:
    h = hashlib.sha256()
    nb_path = notebooks_dir() / job.notebook
    h.update(nb_path.read_bytes())
    h.update(json.dumps(job.parameters, sort_keys=True, default=str).encode())
    for p in job.inputs:
        h.update(str(p).encode())
        h.update(sha256_file(p).encode())
    h.update(source_fingerprint().encode())
    h.update(environment_fingerprint().encode())  # a changed pin rebuilds the report
    return h.hexdigest()


SUMMARY_MIME = "application/vnd.gaitwatch.summary+json"


def publish_summary(**numbers) -> None:
    """From a notebook: publish key numbers for the index page (not shown in the report)."""
    from IPython.display import publish_display_data

    publish_display_data({SUMMARY_MIME: numbers, "text/plain": ""}, metadata={})


def _extract_summary(nb) -> dict:
    out = {}
    for cell in nb.cells:
        for o in cell.get("outputs", []):
            data = o.get("data", {})
            if SUMMARY_MIME in data:
                out.update(data[SUMMARY_MIME])
    return out


def _strip_summary_outputs(nb) -> None:
    for cell in nb.cells:
        if "outputs" in cell:
            cell.outputs = [o for o in cell.outputs if SUMMARY_MIME not in o.get("data", {})]


def is_current(job: ReportJob, out_dir: Path, key: str | None = None):
    """The report built earlier from the same notebook, parameters, inputs and library, or None.

    ``key``: the job's cache key, if the caller has computed it already.
    """
    out_dir = Path(out_dir)
    html_path, meta_path = out_dir / f"{job.name}.html", out_dir / f"{job.name}.json"
    if not (html_path.exists() and meta_path.exists()):
        return None
    try:
        meta = json.loads(meta_path.read_text())
        if meta.get("cache_key") == (key or _cache_key(job)):
            return ReportResult(job, html_path, "skipped", summary=meta.get("summary", {}))
    except (OSError, ValueError):
        pass
    return None


def run_job(job: ReportJob, out_dir: Path, force: bool = False, timeout_s: int = 600, kernel=None) -> ReportResult:
    """Execute one notebook and write ``<name>.ipynb``, ``<name>.html`` and ``<name>.json``.

    ``kernel``: a :class:`~gaitwatch_lib.reports.kernels.WarmKernel` to run it
    in (the study run's workers pass theirs); default a fresh kernel.
    """
    import nbformat
    import papermill

    out_dir = Path(out_dir)
    html_path = out_dir / f"{job.name}.html"
    meta_path = out_dir / f"{job.name}.json"
    key = _cache_key(job)
    if not force:
        kept = is_current(job, out_dir, key)
        if kept is not None:
            return kept
    t0 = time.perf_counter()
    nb_in = notebooks_dir() / job.notebook
    try:
        if kernel is not None:
            nb = kernel.execute(nb_in, job.parameters, timeout_s)
        else:
            nb = papermill.execute_notebook(
                str(nb_in), None, parameters=dict(job.parameters), kernel_name=KERNEL_NAME,
                cwd=str(notebooks_dir()), progress_bar=False, log_output=False,
                execution_timeout=timeout_s, report_mode=False)
    except Exception as exc:  # papermill raises PapermillExecutionError with the cell's traceback
        return ReportResult(job, html_path, "failed", time.perf_counter() - t0, error=str(exc)[-4000:])
    summary = _extract_summary(nb)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out_dir / f"{job.name}.ipynb", nbformat.writes(nb), overwrite=True)
    shown = copy.deepcopy(nb)
    _strip_summary_outputs(shown)  # index numbers are not part of the page
    write_text_atomic(html_path, notebook_to_html(shown), overwrite=True)
    prov = record(job.inputs, job.parameters)
    meta = {"cache_key": key, "notebook": job.notebook, "title": job.title, "group": job.group,
            "summary": summary, "provenance": prov.to_dict(),
            "seconds": round(time.perf_counter() - t0, 2)}
    write_text_atomic(meta_path, json.dumps(meta, indent=2, default=str), overwrite=True)
    return ReportResult(job, html_path, "built", time.perf_counter() - t0, summary=summary)


def kept_result(job: ReportJob, out_dir) -> ReportResult | None:
    """A report built earlier and not rebuilt now (for the index), or None if there is none."""
    out_dir = Path(out_dir)
    html_path, meta_path = out_dir / f"{job.name}.html", out_dir / f"{job.name}.json"
    if not (html_path.exists() and meta_path.exists()):
        return None
    try:
        summary = json.loads(meta_path.read_text()).get("summary", {})
    except (OSError, ValueError):
        summary = {}
    return ReportResult(job, html_path, "kept", summary=summary)


class BuildInterrupted(KeyboardInterrupt):
    """A build stopped by Ctrl-C; ``results`` holds the reports that finished before it."""

    def __init__(self, results):
        super().__init__("interrupted")
        self.results = results


# --------------------------------------------------------------------------
# Index
# --------------------------------------------------------------------------

def write_index(results, out_dir=None, title: str = "GaitWatch validation reports",
                extra_html: str = "") -> Path:
    """Write ``index.html`` linking every report, grouped, with their key numbers."""
    out_dir = Path(out_dir) if out_dir else reports_dir()
    groups: dict[str, list[ReportResult]] = {}
    for r in results:
        groups.setdefault(r.job.group, []).append(r)
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>",
             "<style>body{font-family:sans-serif;max-width:70em;margin:2em auto;padding:0 1em}"
             "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:0.25em 0.6em;text-align:left}"
             ".failed{color:#b00}</style></head><body>", f"<h1>{html.escape(title)}</h1>"]
    for group, rs in groups.items():
        parts.append(f"<h2>{html.escape(group)}</h2><table><tr><th>report</th><th>status</th>"
                     "<th>key numbers</th></tr>")
        for r in rs:
            link = f"<a href='{html.escape(r.html_path.name)}'>{html.escape(r.job.title or r.job.name)}</a>"
            nums = ", ".join(f"{html.escape(str(k))}: {html.escape(str(v))}" for k, v in r.summary.items())
            status = r.status if r.status != "failed" else f"<span class='failed'>failed</span>"
            if r.status == "failed":
                nums = f"<pre class='failed'>{html.escape(r.error[-1500:])}</pre>"
            parts.append(f"<tr><td>{link}</td><td>{status}</td><td>{nums}</td></tr>")
        parts.append("</table>")
    parts.append(extra_html)
    parts.append("</body></html>")
    return write_text_atomic(out_dir / "index.html", "\n".join(parts), overwrite=True)
