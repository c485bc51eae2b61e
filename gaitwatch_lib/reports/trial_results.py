"""Each trial's validation computed once, stored, and used by every report and the summary.

:func:`~gaitwatch_lib.validation.trial.validate_trial` is the work of a trial
(reading, calibration, marker pitch, synchronisation, every method). A study
run computes it once per trial, in a worker process that imported the library
once, and stores the result under ``<out>/.results/<trial id>.pkl`` with a key:
the SHA-256 of the library's source, the installed packages, the trial's files
(GaitWatch, Qualisys, truth, device profile), its marker set and the options.
The trial's report, the chapter reports that show it, and ``summary.csv`` then
load it instead of computing it again.

A notebook opened by hand (JupyterLab, teaching) has no stored result: it
computes the validation itself, with the same function and the same numbers.
A stored result whose key does not match (a file, the library or an option
changed) is never used: it is computed afresh. The store is a cache written by
this library and read only by it (pickle); it can be deleted at any time.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import pickle
from pathlib import Path

from gaitwatch_lib.atomic import atomic_path
from gaitwatch_lib.reports.provenance import environment_fingerprint, sha256_file, source_fingerprint

#: Folder of the stored results, inside a study's output folder.
RESULTS_DIR = ".results"
_FORMAT = 1


def _every_method() -> tuple:
    """Every leg method (imported here: the study run's main process imports this module for RESULTS_DIR)."""
    from gaitwatch_lib.orientation.leg_pitch import METHODS

    return tuple(METHODS)


def trial_files(trial, profile=None) -> list[Path]:
    """The files a trial's validation reads: GaitWatch, Qualisys, truth, and the profile's file if any."""
    files = [trial.gaitwatch, trial.qualisys] + ([trial.truth] if trial.truth is not None else [])
    path = getattr(profile, "path", None)
    if path:
        files.append(Path(path))
    return files


def _default_options() -> dict:
    import inspect

    from gaitwatch_lib.validation.trial import validate_trial

    return {name: p.default for name, p in inspect.signature(validate_trial).parameters.items()
            if p.kind is inspect.Parameter.KEYWORD_ONLY}


def results_key(trial, profile, methods=None, **options) -> str:
    """The key of one trial's validation: everything that changes its numbers (see the module docstring).

    Parameters
    ----------
    trial : study_manifest.Trial
    profile : DeviceProfile
    methods : sequence of str, optional
        Default (None): every leg method.
    **options
        Keyword options of :func:`~gaitwatch_lib.validation.trial.validate_trial` (``max_gap_s``, ...).

    Returns
    -------
    str
        Hex SHA-256.
    """
    methods = _every_method() if methods is None else methods
    options = {**_default_options(), **options}  # max_gap_s=0.1 given or not: the same result, the same key
    h = hashlib.sha256(f"gaitwatch-trial-results-{_FORMAT}".encode())
    h.update(source_fingerprint().encode())
    h.update(environment_fingerprint().encode())
    ident = {"id": trial.id, "subject": trial.subject, "experiment": trial.experiment,
             "markers": repr(getattr(trial, "markers", None)), "profile": getattr(profile, "name", ""),
             "methods": list(methods), "options": {k: repr(v) for k, v in sorted(options.items())}}
    h.update(json.dumps(ident, sort_keys=True).encode())
    for p in trial_files(trial, profile):
        h.update(Path(p).name.encode())
        h.update(sha256_file(p).encode())
    return h.hexdigest()


def results_path(results_dir, trial_id: str) -> Path:
    """``<results_dir>/<trial id>.pkl``."""
    return Path(results_dir) / f"{trial_id}.pkl"


def store_results(tv, key: str, path) -> Path:
    """Write a TrialValidation with its key, atomically (replacing an older one).

    The file holds two pickles: a small header (format, key), then the
    result, so that a key is checked without reading the arrays.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path, overwrite=True) as tmp:
        with open(tmp, "wb") as fh:
            pickle.dump({"format": _FORMAT, "key": key}, fh, protocol=pickle.HIGHEST_PROTOCOL)
            pickle.dump(tv, fh, protocol=pickle.HIGHEST_PROTOCOL)
    return path


_UNREADABLE = (OSError, EOFError, pickle.UnpicklingError, AttributeError, ImportError, TypeError, ValueError)


def stored_key(path) -> str | None:
    """The key of the result stored at ``path``, or None (no file, or not one of ours)."""
    try:
        with open(path, "rb") as fh:
            head = pickle.load(fh)
    except _UNREADABLE:
        return None
    if not isinstance(head, dict) or head.get("format") != _FORMAT:
        return None
    return head.get("key")


def load_results(path, key: str | None = None):
    """The stored TrialValidation at ``path`` if its key is ``key`` (any key if None); else None.

    An unreadable, truncated or foreign file counts as absent (it is a cache).
    """
    try:
        with open(path, "rb") as fh:
            head = pickle.load(fh)
            if not isinstance(head, dict) or head.get("format") != _FORMAT:
                return None
            if key is not None and head.get("key") != key:
                return None
            return pickle.load(fh)
    except _UNREADABLE:
        return None


def compute_results(trial, profile, results_dir, methods=None, force: bool = False, **options):
    """Validate a trial and store the result, unless a stored one has the same key.

    Returns
    -------
    tv : TrialValidation or None
        The result computed now; None when the stored one was kept (not read).
    computed : bool
    """
    from gaitwatch_lib.validation.trial import validate_trial_flagged

    methods = _every_method() if methods is None else methods
    key = results_key(trial, profile, methods, **options)
    path = results_path(results_dir, trial.id)
    if not force and stored_key(path) == key:
        return None, False
    tv = validate_trial_flagged(trial, profile, list(methods), **options)
    store_results(tv, key, path)
    return tv, True


def _only_methods(tv, methods):
    """``tv`` with each segment's estimates restricted to ``methods`` (in that order)."""
    segs = {}
    for seg, sv in tv.segments.items():
        segs[seg] = dataclasses.replace(sv, estimates_deg={m: sv.estimates_deg[m] for m in methods},
                                        static_offsets_deg={m: sv.static_offsets_deg[m] for m in methods})
    return dataclasses.replace(tv, segments=segs)


def trial_validation(trial, profile, methods=None, results: str = "", **options):
    """A trial's validation: the stored result when ``results`` names a folder holding it, else computed.

    Parameters
    ----------
    trial : study_manifest.Trial
    profile : DeviceProfile
    methods : sequence of str, optional
        The methods wanted (default None: every leg method); a stored result of every method serves any subset
        (each method is computed independently, so the numbers are the same).
    results : str or path, default ""
        Folder of stored results (``gaitwatch study run`` passes
        ``<out>/.results``); empty: compute.
    **options
        As :func:`~gaitwatch_lib.validation.trial.validate_trial`.

    Returns
    -------
    TrialValidation
        As :func:`~gaitwatch_lib.validation.trial.validate_trial_flagged` returns it.
    """
    from gaitwatch_lib.validation.trial import validate_trial_flagged

    methods = list(_every_method() if methods is None else methods)
    if results:
        for stored_methods in (methods, list(_every_method())):
            if not set(methods) <= set(stored_methods):
                continue
            tv = load_results(results_path(results, trial.id), results_key(trial, profile, stored_methods, **options))
            if tv is not None:
                return tv if stored_methods == methods else _only_methods(tv, methods)
    return validate_trial_flagged(trial, profile, methods, **options)
