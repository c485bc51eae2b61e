"""Helpers the notebooks call: set-up, fixed-format numbers, tables.

Numbers a notebook prints for nbval to check go through :func:`print_numbers`
so that their text is the same on every run (a fixed number of decimals);
cells with such output carry the ``# NBVAL_CHECK_OUTPUT`` marker.
"""

from __future__ import annotations

import math

from gaitwatch_lib.figures import PALETTE_KEY, use_style
from gaitwatch_lib.paths import default_study_manifest, resolve
from gaitwatch_lib.study_manifest import load_study, study_inputs  # noqa: F401  (notebook.study_inputs)
from gaitwatch_lib.device.profile import load_profile


def setup() -> None:
    """Figures as embedded PNG at a fixed size and the project style; pandas display options."""
    import pandas as pd

    try:
        from IPython import get_ipython

        ip = get_ipython()
        if ip is not None:
            ip.run_line_magic("matplotlib", "inline")
            ip.run_line_magic("config", "InlineBackend.figure_formats = ['png']")
            ip.run_line_magic("config", "InlineBackend.rc = {}")
            # a 256-colour palette PNG: the report 0.9 -> 0.6 MB, no visible difference (figures.OpaquePngCanvas)
            ip.run_line_magic("config", "InlineBackend.print_figure_kwargs = "
                                        f"{{'bbox_inches': 'tight', 'pil_kwargs': {{'{PALETTE_KEY}': 256}}}}")
    except ImportError:  # pragma: no cover - outside IPython
        pass
    use_style()
    pd.set_option("display.float_format", "{:.6g}".format)
    pd.set_option("display.max_rows", 80)


def fmt_number(v, decimals: int = 3) -> str:
    if isinstance(v, bool) or v is None or isinstance(v, str):
        return str(v)
    if isinstance(v, int):
        return str(v)
    v = float(v)
    if math.isnan(v):
        return "nan"
    s = f"{v:.{decimals}f}"
    return "0." + "0" * decimals if s in ("-0." + "0" * decimals,) else s


def print_numbers(decimals: int = 3, **values) -> None:
    """Print ``name: value`` lines with a fixed number of decimals (stable for nbval)."""
    width = max((len(k) for k in values), default=0)
    for k, v in values.items():
        print(f"{k:<{width}} : {fmt_number(v, decimals)}")


def open_study(study: str = ""):
    """Load a study manifest: ``""`` means the default study; relative paths are from the repo root."""
    return load_study(resolve(study) if study else default_study_manifest())


def open_profile(study, profile: str = ""):
    """The device profile a report uses: ``profile`` if given, else the study's."""
    return load_profile(resolve(profile)) if profile else study.profile()


def trial_validation(trial, profile, methods=None, results: str = "", **options):
    """A trial's validation for a report: loaded from ``results`` when a study run stored it, else computed.

    See :func:`gaitwatch_lib.reports.trial_results.trial_validation` (the same
    numbers either way; a stored result is used only when its key matches).
    """
    from gaitwatch_lib.orientation.leg_pitch import METHODS
    from gaitwatch_lib.reports.trial_results import trial_validation as _trial_validation

    return _trial_validation(trial, profile, METHODS if methods is None else methods, results, **options)
