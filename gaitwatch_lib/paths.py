"""Where things are: repository root, the default study, reports.

Paths are resolved here, in the library, and never relative to the current
working directory, because papermill, nbval and the command line each start
notebooks from a different one.
"""

from __future__ import annotations

import os
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
#: The repository checkout this package lives in (editable install).
REPO_ROOT = PACKAGE_DIR.parent
PROFILES_DIR = PACKAGE_DIR / "profiles"


def data_dir() -> Path:
    """The studies folder: ``$GAITWATCH_DATA`` if set, else ``<repo>/data``."""
    return Path(os.environ.get("GAITWATCH_DATA", REPO_ROOT / "data")).resolve()


def default_study_manifest() -> Path:
    """Manifest of the default simulated study."""
    return data_dir() / "default_study" / "study.toml"


def reports_dir() -> Path:
    """Where reports are written: ``$GAITWATCH_REPORTS`` or ``<repo>/reports``."""
    return Path(os.environ.get("GAITWATCH_REPORTS", REPO_ROOT / "reports")).resolve()


def notebooks_dir() -> Path:
    return REPO_ROOT / "notebooks"


def shared_dir() -> Path:
    """The read-only ``shared`` folder beside the repository (the real recordings the tests read)."""
    return Path(os.environ.get("GAITWATCH_SHARED", REPO_ROOT.parent / "shared")).resolve()


def resolve(path, base: Path | None = None) -> Path:
    """Resolve ``path``: absolute as is; relative against ``base`` (default: the repo root)."""
    p = Path(path).expanduser()
    if p.is_absolute():
        return p
    return ((base or REPO_ROOT) / p).resolve()
