"""What a study's summary needs decided before any numerics: whether its outputs are current, and the folds.

The study run's main process (:func:`.pipeline.build`) imports this module,
not :mod:`.summary`, which imports the validation and tuning code and with it
scipy, numba, pandas and matplotlib (about 100 MB the main process would hold
for the whole run while it only schedules). :mod:`.summary` re-exports these
names.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from gaitwatch_lib.reports.provenance import environment_fingerprint, sha256_file, source_fingerprint
from gaitwatch_lib.reports.series import SERIES_DIR
from gaitwatch_lib.study_manifest import study_inputs

#: The methods whose parameters ``summary.csv`` also gives tuned leave-one-out (``<method>-loo``).
LOO_METHODS = ("kf", "smoother")


def loo_folds(validations) -> list[tuple]:
    """The folds of :func:`~gaitwatch_lib.tuning.legs.leave_one_out`: ``(fold, train_ids, test_ids)``.

    Subjects when the study has several, else single trials; the trials keep
    the study's order in both lists (the tuning's mean sums them in that order).
    """
    vals = [v for v in validations if v.segments]
    key = (lambda tv: tv.subject) if len({tv.subject for tv in vals}) > 1 else (lambda tv: tv.trial_id)
    folds = list(dict.fromkeys(key(tv) for tv in vals))
    return [(f, [tv.trial_id for tv in vals if key(tv) != f], [tv.trial_id for tv in vals if key(tv) == f])
            for f in folds]


def outputs_key(study) -> str:
    """The key of a study's summary outputs: the library, the installed packages and every input file."""
    h = hashlib.sha256(source_fingerprint().encode())
    h.update(environment_fingerprint().encode())  # a changed pin recomputes the outputs
    for p in study_inputs(study) + [t.truth for t in study.trials if t.truth is not None]:
        h.update(str(p).encode())
        h.update(sha256_file(p).encode())
    return h.hexdigest()


def stored_outputs_html(study, out_dir) -> str | None:
    """The index HTML of outputs written earlier from the same files and library, or None (recompute)."""
    out = Path(out_dir)
    meta = out / "summary.json"
    if not (meta.exists() and (out / "summary.csv").exists()):
        return None
    try:
        stored = json.loads(meta.read_text())
        if stored.get("cache_key") == outputs_key(study) and all((out / SERIES_DIR / n).exists()
                                                                  for n in stored["series"]):
            return stored["html"]
    except (OSError, ValueError, KeyError):
        pass
    return None
