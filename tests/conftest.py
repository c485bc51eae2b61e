"""Shared test fixtures.

Real recordings live in ``../shared/data/real`` (never in the repository).
:func:`real_data` returns a path there; when it is missing the test is
skipped on a developer's machine and FAILS on CI (``CI=true``), so that a
green CI run always includes the real-data checks.
"""

import os

import pytest

from gaitwatch_lib.paths import default_study_manifest, shared_dir
from gaitwatch_lib.reports import pipeline
from gaitwatch_lib.reports.jobs import study_jobs
from gaitwatch_lib.study_manifest import load_study


def require_real(relative: str):
    """Path of a file or folder under ``shared/data/real``; skip (fail on CI) if absent."""
    path = shared_dir() / "data" / "real" / relative
    if not path.exists():
        msg = f"real data {path} not present"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(msg + " (CI=true: real-data tests must run)")
        pytest.skip(msg)
    return path


@pytest.fixture
def real_data():
    """The :func:`require_real` function, as a fixture."""
    return require_real


@pytest.fixture(scope="session")
def built_reports(tmp_path_factory):
    """The default study built as `gaitwatch reports` builds it: worker processes, warm kernels, stored results."""
    out = tmp_path_factory.mktemp("reports")
    manifest = default_study_manifest()
    with pipeline.open_executor(2) as (executor, slots):
        outcome = pipeline.build(study_jobs(), out, executor, slots, force=True, study=load_study(manifest),
                                 manifest=manifest)
    assert not outcome.summary_error, outcome.summary_error
    return out, outcome.results
