"""What produced a result: library version, git commit, inputs with SHA-256, parameters.

Every report shows a :class:`Provenance` block (its HTML is the table at the
top of each report) and the report runner stores the same record beside the
report as JSON, which is also how ``gaitwatch study run`` knows that a
trial's inputs and parameters have not changed.
"""

from __future__ import annotations

import datetime as _dt
import functools
import functools
import hashlib
import html
import json
import platform
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

from gaitwatch_lib import __version__
from gaitwatch_lib.paths import PACKAGE_DIR, REPO_ROOT

KEY_PACKAGES = ("numpy", "scipy", "pandas", "matplotlib", "numba", "vqf", "h5py", "papermill")


@functools.lru_cache(maxsize=4096)
def _sha256_cached(path: str, size: int, mtime_ns: int) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def sha256_file(path) -> str:
    """SHA-256 of a file's bytes (cached per path, size and modification time)."""
    p = Path(path)
    st = p.stat()
    return _sha256_cached(str(p.resolve()), st.st_size, st.st_mtime_ns)


@functools.lru_cache(maxsize=1)
def git_commit() -> str:
    """The checkout's commit, with ``+dirty`` when tracked files differ from it; 'unknown' outside git."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO_ROOT, capture_output=True,
                              text=True, timeout=10)
        if head.returncode != 0:
            return "unknown"
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO_ROOT,
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return head.stdout.strip() + ("+dirty" if dirty else "")
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"


@functools.lru_cache(maxsize=1)
def package_versions() -> dict:
    from importlib import metadata

    out = {"python": platform.python_version()}
    for name in KEY_PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return out


def _jsonable(v):
    if isinstance(v, Path):
        return str(v)
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if hasattr(v, "item") and callable(v.item):
        try:
            return v.item()
        except (TypeError, ValueError):
            pass
    if isinstance(v, (str, int, float, bool)) or v is None:
        return v
    return repr(v)


def _display_path(p: Path) -> str:
    try:
        return str(p.resolve().relative_to(REPO_ROOT))
    except ValueError:
        return str(p)


@dataclass(frozen=True)
class Provenance:
    """Provenance of one result. ``inputs`` maps a display path to its SHA-256."""

    library_version: str
    git_commit: str
    inputs: dict
    parameters: dict
    packages: dict = field(default_factory=dict)
    created: str = ""

    def to_dict(self) -> dict:
        return {"library_version": self.library_version, "git_commit": self.git_commit,
                "inputs": dict(self.inputs), "parameters": dict(self.parameters),
                "packages": dict(self.packages), "created": self.created}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    def _repr_html_(self) -> str:
        rows = [("library", f"gaitwatch_lib {self.library_version}"), ("git commit", self.git_commit),
                ("packages", ", ".join(f"{k} {v}" for k, v in self.packages.items())),
                ("created", self.created)]
        rows += [(f"parameter <code>{html.escape(k)}</code>", html.escape(json.dumps(v)))
                 for k, v in self.parameters.items()]
        rows += [(f"input <code>{html.escape(k)}</code>", f"sha256 <code>{v}</code>")
                 for k, v in self.inputs.items()]
        body = "".join(f"<tr><th style='text-align:left'>{k}</th><td style='text-align:left'>{v}</td></tr>"
                       for k, v in rows)
        return f"<details open><summary><b>Provenance</b></summary><table>{body}</table></details>"

    def __str__(self) -> str:
        lines = [f"gaitwatch_lib {self.library_version}, commit {self.git_commit}"]
        lines += [f"  {k} = {json.dumps(v)}" for k, v in self.parameters.items()]
        lines += [f"  {k}  sha256 {v}" for k, v in self.inputs.items()]
        return "\n".join(lines)


def record(inputs=(), parameters=None, timestamp: bool = True) -> Provenance:
    """Provenance of a computation on ``inputs`` (files) with ``parameters``.

    Parameters
    ----------
    inputs : iterable of path-like
        Every file the result was computed from. Missing files raise
        FileNotFoundError (a report on absent data is not a report).
    parameters : dict, optional
        Every parameter that changes the result.
    timestamp : bool, default True
        Include the creation time (off for cache keys).
    """
    files = {}
    for p in inputs:
        p = Path(p)
        files[_display_path(p)] = sha256_file(p)
    return Provenance(
        library_version=__version__, git_commit=git_commit(), inputs=files,
        parameters=_jsonable(dict(parameters or {})), packages=package_versions(),
        created=_dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat() if timestamp else "")


@functools.lru_cache(maxsize=1)
def environment_fingerprint() -> str:
    """SHA-256 over the Python version and every installed distribution with its version.

    Part of the cache key of results, beside :func:`source_fingerprint`: a
    report computed with other package versions (a changed pin of
    ``environment.toml``) is rebuilt, not kept.
    """
    from importlib import metadata

    dists = sorted({(d.metadata["Name"] or "").lower().replace("_", "-") + "==" + d.version
                    for d in metadata.distributions()})
    h = hashlib.sha256(platform.python_version().encode())
    h.update("\n".join(dists).encode())
    return h.hexdigest()


def source_fingerprint() -> str:
    """SHA-256 over the library's own source files (part of the cache key of results)."""
    h = hashlib.sha256()
    pkg = PACKAGE_DIR
    for p in sorted(pkg.rglob("*")):
        if p.suffix in (".py", ".toml") and "__pycache__" not in p.parts:
            h.update(str(p.relative_to(pkg)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()

