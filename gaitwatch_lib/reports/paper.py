"""The paper outputs of a study: agreement table, cycle-normalised curves, Bland-Altman, RMSE and sync tables.

Written by ``gaitwatch study run`` (and ``gaitwatch reports``) under
``<out>/paper/`` from the same validations as ``summary.csv`` and
``strides.csv``:

- ``table_agreement`` (CSV and LaTeX): per experiment x segment x method,
  the bias and limits of agreement of the pitch with their confidence
  intervals (repeated measures, Bland & Altman 2007: subjects, or trials
  in a one-subject study, are the individuals; every sample of a trial is
  one of its observations), the ICC(A,1) of the stride range of motion
  (two-way, absolute agreement, single measure; McGraw & Wong 1996), the
  CMC of the cycle-normalised curves (Ferrari et al. 2010; per subject, the
  mean over subjects) and the ROM error per stride (mean and SD);
- ``fig_cycles_<experiment>``: per segment the pitch over 0-100 % of the
  cycle, mean +- SD of both systems, and their difference;
- ``fig_bland_altman``: per method and experiment, the differences against
  the means with the repeated-measures bias and limits and their intervals;
- ``fig_pitch_<experiment>``, ``fig_rmse_by_experiment``, ``table_rmse``,
  ``table_rmse_truth``, ``table_sync``.

The methods of the agreement table and the figures are chosen by parameter
(:data:`PAPER_METHODS`): by default the best frozen method (the frozen
method with the lowest mean RMSE on the training study its parameters were
tuned on, never on the study scored), the lab's fixed KF and vqf. LaTeX
tables need ``\\usepackage{booktabs, siunitx}``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gaitwatch_lib.atomic import write_text_atomic
from gaitwatch_lib.figures import SEGMENT_TITLES, new_figure, save_figure
from gaitwatch_lib.orientation.leg_pitch import LEGS_PARAMS
from gaitwatch_lib.validation import agreement as agr
from gaitwatch_lib.validation.figures import METHOD_COLORS, SEGMENT_ORDER, plot_all_segments
from gaitwatch_lib.validation.metrics import agreement
from gaitwatch_lib.study_manifest import EXPERIMENTS
from gaitwatch_lib.validation.strides import cycle_curves

EXPERIMENT_ORDER = EXPERIMENTS  # the manual's chapter-5 order, as the manifest lists them
#: The frozen methods the "best-frozen" choice is made among (not the teaching baselines acc and gyro,
#: not the reproduction of the lab's filter, not vqf).
FROZEN_METHODS = ("kf", "gated-kf", "smoother", "inertial", "mekf")
#: Default methods of the agreement table and the paper's figures.
PAPER_METHODS = ("best-frozen", "lab-kf", "vqf")
#: What every method is called in the paper's tables, with how its parameters were chosen.
METHOD_LABELS = {
    "acc": "Accelerometer angle (eq. 4.3)",
    "gyro": "Gyroscope integration (eq. 4.1)",
    "lab-kf": "Lab's KF (fixed parameters)",
    "kf": "KF (frozen)",
    "gated-kf": "Gated KF (frozen)",
    "smoother": "RTS smoother (frozen)",
    "inertial": "Inertial (frozen)",
    "mekf": "MEKF (frozen)",
    "vqf": "VQF (defaults)",
    "kf-loo": "KF (tuned leave-one-out)",
    "smoother-loo": "RTS smoother (tuned leave-one-out)",
    "kf-per-trial": "KF (optimised on the scored trial)",
}
PARAMETER_NOTE = ("Frozen: parameters tuned once on a simulated training study (seed 1), never on the trials "
                  "scored; leave-one-out: tuned on the other subjects (one-subject studies: the other trials); "
                  "optimised on the scored trial: the lab's way, optimistic by construction; the lab's KF: its "
                  "fixed alpha and beta; VQF: its published defaults.")
SEGMENT_LABELS = {s: SEGMENT_TITLES[s] for s in SEGMENT_ORDER}


def label(method: str) -> str:
    """The readable name of a method (its id when unknown)."""
    return METHOD_LABELS.get(method, method)


def check_methods(methods, where: str = "paper_methods") -> tuple:
    """``methods`` if every name is a leg method, a tuned variant or ``"best-frozen"``; else ValueError.

    Parameters
    ----------
    methods : sequence of str
    where : str, default "paper_methods"
        Named in the error (e.g. the manifest's path and field).
    """
    from gaitwatch_lib.orientation.leg_pitch import METHODS

    allowed = ("best-frozen",) + tuple(METHODS) + ("kf-loo", "smoother-loo", "kf-per-trial")
    for m in methods:
        if m not in allowed:
            raise ValueError(f"{where}: unknown method {m!r}; allowed: {list(allowed)}")
    return tuple(methods)


def resolve_methods(methods=PAPER_METHODS) -> list[str]:
    """The method ids of ``methods``, ``"best-frozen"`` replaced by the frozen method best on the training study.

    Parameters
    ----------
    methods : sequence of str, default :data:`PAPER_METHODS`
        Method ids of :data:`~gaitwatch_lib.orientation.leg_pitch.METHODS` (or
        their ``-loo`` / ``-per-trial`` variants) and ``"best-frozen"``.

    Returns
    -------
    list of str
        Without repetitions, in the order given.

    Examples
    --------
    >>> print(resolve_methods())
    ['inertial', 'lab-kf', 'vqf']
    """
    check_methods(methods)
    scores = {m: s for m, s in LEGS_PARAMS.training_mean_rmse_deg.items() if m in FROZEN_METHODS}
    best = min(scores, key=scores.get) if scores else "kf"
    out = []
    for m in methods:
        m = best if m == "best-frozen" else m
        if m not in out:
            out.append(m)
    return out


def _clusters(vals):
    """Who the individuals of the repeated-measures statistics are: subjects, else trials."""
    if len({v.subject for v in vals}) >= 2:
        return "subject", (lambda v: v.subject)
    return "trial", (lambda v: v.trial_id)


def agreement_rows(validations, strides, methods) -> list[dict]:
    """The agreement table's rows: per experiment x segment x method (see the module docstring).

    Parameters
    ----------
    validations : sequence of TrialValidation
        The study's validated trials (with the estimates of ``methods``).
    strides : pandas.DataFrame
        ``strides.csv``'s frame (:func:`gaitwatch_lib.validation.strides.stride_rows`).
    methods : sequence of str
        Method ids (see :func:`resolve_methods`).

    Returns
    -------
    list of dict
        ``experiment, segment, method, individuals`` ("subject" or "trial"),
        ``n_individuals, n_trials, n_samples, bias_deg, bias_ci_low_deg,
        bias_ci_high_deg, loa_low_deg, loa_low_ci_low_deg, loa_low_ci_high_deg,
        loa_high_deg, loa_high_ci_low_deg, loa_high_ci_high_deg,
        n_strides, icc_rom, icc_rom_ci_low, icc_rom_ci_high, cmc, n_cmc_individuals,
        rom_error_mean_deg, rom_error_sd_deg, loa_method``; NaN where a
        statistic cannot be computed (too few strides or individuals). With a
        single individual the limits are those of independent pairs
        (``loa_method`` says so): their intervals are then far too narrow.
    """
    vals = [v for v in validations if v.segments]
    kind, who = _clusters(vals)
    rows = []
    for exp in [e for e in EXPERIMENT_ORDER if any(v.experiment == e for v in vals)]:
        ev = [v for v in vals if v.experiment == exp]
        for seg in [s for s in SEGMENT_ORDER if any(s in v.segments for v in ev)]:
            for m in methods:
                tvs = [v for v in ev if seg in v.segments and m in v.segments[seg].estimates_deg]
                if not tvs:
                    continue
                rows.append(_agreement_row(exp, seg, m, tvs, strides, kind, who))
    return rows


def _nan_ba():
    nan = float("nan")
    return dict(bias_deg=nan, bias_ci_low_deg=nan, bias_ci_high_deg=nan, loa_low_deg=nan, loa_low_ci_low_deg=nan,
                loa_low_ci_high_deg=nan, loa_high_deg=nan, loa_high_ci_low_deg=nan, loa_high_ci_high_deg=nan)


def _agreement_row(exp, seg, m, tvs, strides, kind, who) -> dict:
    est = np.concatenate([np.asarray(v.segments[seg].estimates_deg[m], float) for v in tvs])
    ref = np.concatenate([np.asarray(v.segments[seg].reference_deg, float) for v in tvs])
    ind = np.concatenate([np.full(v.segments[seg].reference_deg.size, who(v), dtype=object) for v in tvs])
    ok = np.isfinite(est) & np.isfinite(ref)
    n_ind = len(set(ind[ok]))
    row = {"experiment": exp, "segment": seg, "method": m, "individuals": kind, "n_individuals": n_ind,
           "n_trials": len(tvs), "n_samples": int(ok.sum())}
    ba = None
    if ok.sum() >= 3:
        ba = (agr.repeated_measures_loa(est[ok], ref[ok], ind[ok].astype(str)) if n_ind >= 2
              else agr.bland_altman(est[ok], ref[ok]))
    row["loa_method"] = "" if ba is None else ba.method
    if ba is None:
        row.update(_nan_ba())
    else:
        row.update(bias_deg=ba.bias, bias_ci_low_deg=ba.bias_ci[0], bias_ci_high_deg=ba.bias_ci[1],
                   loa_low_deg=ba.loa_low, loa_low_ci_low_deg=ba.loa_low_ci[0], loa_low_ci_high_deg=ba.loa_low_ci[1],
                   loa_high_deg=ba.loa_high, loa_high_ci_low_deg=ba.loa_high_ci[0],
                   loa_high_ci_high_deg=ba.loa_high_ci[1])
    s = strides[(strides["experiment"] == exp) & (strides["segment"] == seg) & (strides["method"] == m)
                & strides["scored"].astype(bool)] if len(strides) else strides
    row["n_strides"] = int(len(s))
    nan = float("nan")
    row.update(icc_rom=nan, icc_rom_ci_low=nan, icc_rom_ci_high=nan)
    if len(s) >= 3:
        r = agr.icc(s[["rom_gaitwatch_deg", "rom_qualisys_deg"]].to_numpy(float), "A,1")
        row.update(icc_rom=r.value, icc_rom_ci_low=r.ci[0], icc_rom_ci_high=r.ci[1])
    # CMC per individual over its cycles, the mean over individuals (Ferrari et al. 2010)
    per = {}
    for v in tvs:
        c = cycle_curves(v, seg, m)
        if len(c["gaitwatch"]):
            per.setdefault(who(v), []).append(np.stack([c["gaitwatch"], c["qualisys"]], axis=1))
    cm = [agr.cmc(np.concatenate(x)) for x in per.values()]
    cm = [c for c in cm if np.isfinite(c)]
    row["cmc"] = float(np.mean(cm)) if cm else nan
    row["n_cmc_individuals"] = len(cm)
    err = s["rom_error_deg"].to_numpy(float) if len(s) else np.zeros(0)
    row["rom_error_mean_deg"] = float(err.mean()) if err.size else nan
    row["rom_error_sd_deg"] = float(err.std(ddof=1)) if err.size >= 2 else nan
    return row


# ---------------------------------------------------------------- LaTeX and CSV tables


_TEX_SPECIAL = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "_": r"\_", "#": r"\#", "$": r"\$",
                "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}"}


def _tex_escape(text: str) -> str:
    """``text`` with LaTeX's special characters escaped."""
    return "".join(_TEX_SPECIAL.get(ch, ch) for ch in str(text))


def _num(x, digits: int = 2) -> str:
    return "{--}" if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


def latex_table(header, rows, caption: str, label: str, align: str, notes: str = "") -> str:
    """A booktabs table: ``header`` and ``rows`` are lists of cells already in LaTeX (escape text first).

    Parameters
    ----------
    header : list of str
        Column headings; a heading of a siunitx ``S`` column goes in braces.
    rows : list of list of str
    caption, label : str
        ``\\caption`` (LaTeX) and ``\\label`` of the table.
    align : str
        The tabular's column specification, e.g. ``"llS[table-format=-1.2]"``.
    notes : str, default ""
        A paragraph under the table (LaTeX), e.g. how parameters were chosen.

    Returns
    -------
    str
        ``\\begin{table} ... \\end{table}`` with ``\\toprule``, ``\\midrule``,
        ``\\bottomrule``; needs ``\\usepackage{booktabs, siunitx}``.
    """
    lines = ["% needs \\usepackage{booktabs, siunitx}", "\\begin{table}", "\\centering", "\\small",
             f"\\caption{{{caption}}}", f"\\label{{{label}}}", f"\\begin{{tabular}}{{{align}}}", "\\toprule",
             " & ".join(header) + " \\\\", "\\midrule"]
    lines += [" & ".join(r) + " \\\\" for r in rows]
    lines += ["\\bottomrule", "\\end{tabular}"]
    if notes:
        lines += ["\\par\\smallskip", f"\\parbox{{\\linewidth}}{{\\footnotesize {notes}}}"]
    lines.append("\\end{table}")
    return "\n".join(lines) + "\n"


def _ci(v, lo, hi) -> str:
    return f"{_num(v)} [{_num(lo)}, {_num(hi)}]"


def agreement_frame(rows):
    """The agreement rows with readable headers and units (the CSV written to ``paper/``)."""
    import pandas as pd

    cols = {"experiment": "Experiment", "segment": "Segment", "method": "Method", "individuals": "Individuals",
            "n_individuals": "N individuals", "n_trials": "N trials", "n_samples": "N samples",
            "bias_deg": "Bias (deg)", "bias_ci_low_deg": "Bias 95% CI low (deg)",
            "bias_ci_high_deg": "Bias 95% CI high (deg)", "loa_low_deg": "Lower LoA (deg)",
            "loa_low_ci_low_deg": "Lower LoA 95% CI low (deg)", "loa_low_ci_high_deg": "Lower LoA 95% CI high (deg)",
            "loa_high_deg": "Upper LoA (deg)", "loa_high_ci_low_deg": "Upper LoA 95% CI low (deg)",
            "loa_high_ci_high_deg": "Upper LoA 95% CI high (deg)", "n_strides": "N cycles",
            "icc_rom": "ICC(A,1) of cycle ROM", "icc_rom_ci_low": "ICC 95% CI low", "icc_rom_ci_high": "ICC 95% CI high",
            "cmc": "CMC", "n_cmc_individuals": "N individuals in CMC",
            "rom_error_mean_deg": "ROM error mean (deg)", "rom_error_sd_deg": "ROM error SD (deg)",
            "loa_method": "LoA method"}
    df = pd.DataFrame(rows, columns=list(cols))
    df["experiment"] = df["experiment"].str.replace("_", " ")
    df["segment"] = df["segment"].map(lambda s: SEGMENT_LABELS.get(s, s))
    df["method"] = df["method"].map(label)
    return df.rename(columns=cols)


def agreement_caption(rows) -> str:
    kind = rows[0]["individuals"] if rows else "subject"
    single = any(r.get("loa_method") == "independent pairs" for r in rows)
    warn = (" Rows with a single individual give the limits of independent pairs, whose intervals ignore the "
            "correlation of a trial's samples and are far too narrow." if single else "")
    return ("Agreement of the GaitWatch pitch with Qualisys per experiment and segment. Bias and 95\\,\\% limits "
            "of agreement (LoA) with their 95\\,\\% confidence intervals, for repeated measures "
            f"(Bland \\& Altman 2007; the {kind}s are the individuals, every sample of a trial an observation; "
            "intervals by the MOVER of Zou 2013); ICC(A,1): two-way, absolute agreement, single measure "
            "(McGraw \\& Wong 1996) of the range of motion (ROM) per cycle; CMC of the cycle-normalised curves "
            f"(Ferrari et al. 2010, mean over {kind}s); ROM error: GaitWatch minus Qualisys per cycle, mean (SD). "
            "Cycles: strides between initial contacts from the GaitWatch shank gyroscope (walking), between "
            "angular-rate peaks (jumping, leg swing)." + warn)


def agreement_latex(rows) -> str:
    """The agreement table as LaTeX (booktabs, siunitx), one row per experiment x segment x method."""
    header = ["Experiment", "Segment", "Method", "Bias (\\si{\\degree}) [95\\,\\% CI]",
              "LoA (\\si{\\degree}) [95\\,\\% CI]", "{ICC(A,1) ROM}", "{CMC}", "ROM error (\\si{\\degree})",
              "{Cycles}"]
    body = []
    last = None
    for r in rows:
        exp = r["experiment"].replace("_", " ")
        body.append([exp if exp != last else "", SEGMENT_LABELS.get(r["segment"], r["segment"]),
                     _tex_escape(label(r["method"])),
                     _ci(r["bias_deg"], r["bias_ci_low_deg"], r["bias_ci_high_deg"]),
                     f"{_ci(r['loa_low_deg'], r['loa_low_ci_low_deg'], r['loa_low_ci_high_deg'])} to "
                     f"{_ci(r['loa_high_deg'], r['loa_high_ci_low_deg'], r['loa_high_ci_high_deg'])}",
                     _num(r["icc_rom"]), _num(r["cmc"]),
                     f"{_num(r['rom_error_mean_deg'])} ({_num(r['rom_error_sd_deg'])})", str(r["n_strides"])])
        last = exp
    return latex_table(header, body, agreement_caption(rows), "tab:agreement",
                       "lllllS[table-format=1.2]S[table-format=1.2]lS[table-format=4.0]", _tex_escape(PARAMETER_NOTE))


def frame_latex(df, caption: str, label_: str, digits: int = 2, index_label: str = "") -> str:
    """A frame of numbers (index = first column) as a booktabs table with siunitx columns."""
    header = [_tex_escape(index_label or str(df.index.name or ""))] + ["{" + _tex_escape(str(c)) + "}"
                                                                       for c in df.columns]
    rows = []
    for idx, r in df.iterrows():
        cells = [_tex_escape(str(idx))]
        for v in r.to_numpy():
            if isinstance(v, (bool, np.bool_)):
                cells.append("{yes}" if v else "{no}")
            elif isinstance(v, (int, float, np.floating, np.integer)):
                cells.append(_num(float(v), digits))
            else:
                cells.append("{" + _tex_escape(str(v)) + "}")
        rows.append(cells)
    return latex_table(header, rows, caption, label_, "l" + "S" * len(df.columns), _tex_escape(PARAMETER_NOTE))


def write_table(df, stem: Path, caption: str, overwrite: bool = True, index_label: str = "",
                tex: str | None = None) -> list[Path]:
    """``<stem>.csv`` (readable headers) and ``<stem>.tex`` (booktabs/siunitx, or ``tex`` as given)."""
    csv = stem.with_suffix(".csv")
    out = df.reset_index() if index_label else df
    if index_label:
        out = out.rename(columns={out.columns[0]: index_label})
    write_text_atomic(csv, out.to_csv(index=False, float_format="%.4g"), overwrite=overwrite)
    texp = stem.with_suffix(".tex")
    write_text_atomic(texp, tex if tex is not None else frame_latex(df, caption, f"tab:{stem.name}",
                                                                    index_label=index_label), overwrite=overwrite)
    return [csv, texp]


#: Readable headers of the synchronisation table (index page, ``paper/table_sync``).
SYNC_HEADERS = {"experiment": "Experiment", "trial": "Trial", "offset_s": "Offset (s)", "drift_ppm": "Drift (ppm)",
                "drift_se_ppm": "Drift SE (ppm)", "drift_estimated": "Drift estimated",
                "correlation": "Correlation", "status": "Status", "true_offset_s": "True offset (s)",
                "true_drift_ppm": "True drift (ppm)", "offset_error_samples": "Offset error (samples)",
                "drift_error_ppm": "Drift error (ppm)", "problems": "Problems"}


def readable_sync(sync):
    """:func:`sync_frame` with readable headers and units."""
    out = sync.rename(columns=SYNC_HEADERS)
    if "Experiment" in out:
        out["Experiment"] = out["Experiment"].str.replace("_", " ")
    return out


# ---------------------------------------------------------------- figures


def rmse_by_experiment(summary, value: str = "rmse_deg"):
    """Experiments x methods: mean over trials and segments of ``value``."""
    t = summary.pivot_table(index="experiment", columns="method", values=value, aggfunc="mean")
    order = [e for e in EXPERIMENT_ORDER if e in t.index] + [e for e in t.index if e not in EXPERIMENT_ORDER]
    return t.loc[order]


def readable_rmse(t):
    """:func:`rmse_by_experiment` with readable experiment and method names and no header row of names."""
    t = t.copy()
    t.index = [str(e).replace("_", " ") for e in t.index]
    t.columns = [label(m) for m in t.columns]
    return t


def fig_rmse_by_experiment(summary, methods=("acc", "lab-kf", "kf", "kf-loo", "smoother", "inertial", "mekf", "vqf")):
    """Grouped bars: mean RMSE against Qualisys per experiment and method."""
    t = rmse_by_experiment(summary)
    methods = [m for m in methods if m in t.columns]
    fig, axes = new_figure(1, 1, 7.0, 2.8)
    ax = axes[0, 0]
    width = 0.8 / max(1, len(methods))
    x = np.arange(len(t.index))
    for i, m in enumerate(methods):
        ax.bar(x + i * width, t[m].to_numpy(), width, label=m, color=METHOD_COLORS.get(m.split("-loo")[0]),
               hatch="//" if m.endswith("-loo") else None, edgecolor="white", lw=0.3)
    ax.set_xticks(x + 0.4 - width / 2, [e.replace("_", " ") for e in t.index])
    ax.set_yscale("log")
    ax.set_ylabel("pitch RMSE vs Qualisys (deg)")
    ax.legend(ncol=4, fontsize=7)
    return fig


def _density_image(ax, x, y, color, bins=(160, 100)):
    """Every (x, y) sample as the shade of a 2-D histogram in ``color``: one small image, not a scatter.

    A scatter of tens of thousands of samples is drawn as overlapping dots,
    and rasterizing it in a PDF or SVG costs a figure-sized raster buffer
    per panel (15 panels at 300 dpi: about 200 MB while saving). The
    histogram shows every sample: a cell's opacity grows with the log of
    its count, from 0.3 for one sample, so single samples stay visible
    beside dense clusters.
    """
    from matplotlib.colors import to_rgb

    x0, x1 = float(np.min(x)), float(np.max(x))
    y0, y1 = float(np.min(y)), float(np.max(y))
    x1, y1 = (x1 if x1 > x0 else x0 + 1.0), (y1 if y1 > y0 else y0 + 1.0)
    h, _, _ = np.histogram2d(x, y, bins=bins, range=((x0, x1), (y0, y1)))
    rgba = np.zeros(h.T.shape + (4,))
    rgba[..., :3] = to_rgb(color)
    # opacity: 0.3 for one sample up to 1 for the densest cell, on a log scale of the count
    rgba[..., 3] = np.where(h.T > 0, 0.3 + 0.7 * np.log1p(h.T) / np.log1p(max(h.max(), 1.0)), 0.0)
    ax.imshow(rgba, extent=(x0, x1, y0, y1), origin="lower", aspect="auto", interpolation="nearest")


def fig_bland_altman(validations, rows, methods):
    """Bland-Altman per method (rows) and experiment (columns), segments pooled, repeated-measures limits.

    Every sample is drawn, as a density image (a cell's opacity grows with
    the log of its count); the lines are the bias and limits of the
    pooled segments (repeated measures:
    :func:`~gaitwatch_lib.validation.agreement.repeated_measures_loa`), the
    shaded bands their 95 % confidence intervals.
    """
    vals = [v for v in validations if v.segments]
    exps = [e for e in EXPERIMENT_ORDER if any(v.experiment == e for v in vals)]
    kind, who = _clusters(vals)
    fig, axes = new_figure(max(1, len(methods)), max(1, len(exps)), 7.0, 1.6 * max(1, len(methods)) + 0.5,
                           sharey="row")
    for i, m in enumerate(methods):
        for j, exp in enumerate(exps):
            ax = axes[i, j]
            e, r, ind = [], [], []
            for v in vals:
                if v.experiment != exp:
                    continue
                for sv in v.segments.values():
                    if m in sv.estimates_deg:
                        e.append(np.asarray(sv.estimates_deg[m], float))
                        r.append(np.asarray(sv.reference_deg, float))
                        ind.append(np.full(sv.reference_deg.size, who(v), dtype=object))
            if not e:
                ax.set_axis_off()
                continue
            e, r, ind = np.concatenate(e), np.concatenate(r), np.concatenate(ind)
            ok = np.isfinite(e) & np.isfinite(r)
            if ok.sum() < 3:
                ax.set_axis_off()
                continue
            _density_image(ax, (0.5 * (e + r))[ok], (e - r)[ok], METHOD_COLORS.get(m, "0.3"))
            ba = (agr.repeated_measures_loa(e[ok], r[ok], ind[ok].astype(str)) if len(set(ind[ok])) >= 2
                  else agr.bland_altman(e[ok], r[ok]))
            for y, ci, ls in ((ba.bias, ba.bias_ci, "-"), (ba.loa_low, ba.loa_low_ci, "--"),
                              (ba.loa_high, ba.loa_high_ci, "--")):
                ax.axhline(y, color="k", lw=0.6, ls=ls)
                ax.axhspan(ci[0], ci[1], color="k", alpha=0.12, lw=0)
            if i == 0:
                ax.set_title(exp.replace("_", " "), fontsize=7)
            ax.text(0.02, 0.98, f"LoA {ba.loa_low:.1f} to {ba.loa_high:.1f}", transform=ax.transAxes, fontsize=6,
                    va="top")
            if j == 0:
                ax.set_ylabel(f"{m} - Qualisys (deg)", fontsize=7)
            if i == len(methods) - 1:
                ax.set_xlabel("mean (deg)", fontsize=7)
    return fig


def fig_cycle_curves(validations, experiment: str, method: str):
    """Per segment: the pitch over 0-100 % of the cycle (mean +- SD, both systems) and their difference."""
    vals = [v for v in validations if v.experiment == experiment and v.segments]
    segs = [s for s in SEGMENT_ORDER if any(s in v.segments for v in vals)]
    fig, axes = new_figure(2, max(1, len(segs)), 7.0, 3.6, sharex=True)
    pct = None
    for j, seg in enumerate(segs):
        parts = [cycle_curves(v, seg, method) for v in vals if seg in v.segments and method in
                 v.segments[seg].estimates_deg]
        g = np.concatenate([p["gaitwatch"] for p in parts]) if parts else np.zeros((0, 101))
        q = np.concatenate([p["qualisys"] for p in parts]) if parts else np.zeros((0, 101))
        ax, axd = axes[0, j], axes[1, j]
        ax.set_title(f"{SEGMENT_LABELS.get(seg, seg)} (n = {len(g)})", fontsize=7)
        if not len(g):
            continue
        pct = np.linspace(0, 100, g.shape[1])
        for y, name, color in ((q, "Qualisys", "k"), (g, label(method), METHOD_COLORS.get(method, "C0"))):
            mu, sd = y.mean(axis=0), y.std(axis=0)
            ax.plot(pct, mu, color=color, lw=1.0, label=name)
            ax.fill_between(pct, mu - sd, mu + sd, color=color, alpha=0.18, lw=0)
        d = g - q
        mu, sd = d.mean(axis=0), d.std(axis=0)
        axd.plot(pct, mu, color=METHOD_COLORS.get(method, "C0"), lw=1.0)
        axd.fill_between(pct, mu - sd, mu + sd, color=METHOD_COLORS.get(method, "C0"), alpha=0.25, lw=0)
        axd.axhline(0, color="k", lw=0.5)
        axd.set_xlabel("% of cycle", fontsize=7)
    if segs:
        axes[0, 0].set_ylabel("pitch (deg)", fontsize=7)
        axes[1, 0].set_ylabel("difference (deg)", fontsize=7)
        axes[0, 0].legend(fontsize=6, loc="best")
    fig.suptitle(f"{experiment.replace('_', ' ').capitalize()}: pitch over the cycle, mean \u00b1 SD", fontsize=8)
    return fig


def _motion_window(tv, length_s: float = 10.0):
    start = tv.quiet.stop / tv.fs_hz if tv.quiet.stop else 0.0
    return (start, start + length_s)


def write_paper(validations, summary, strides, out_dir, sync, methods=PAPER_METHODS,
                overwrite: bool = True) -> tuple[list[Path], list[dict]]:
    """Every paper figure and table under ``out_dir`` (see the module docstring).

    Parameters
    ----------
    validations : sequence of TrialValidation
        The study's trials, with the estimates of ``methods``.
    summary : pandas.DataFrame
        ``summary.csv``'s frame (:func:`gaitwatch_lib.reports.summary.summary_frame`).
    strides : pandas.DataFrame
        ``strides.csv``'s frame (:func:`gaitwatch_lib.reports.summary.stride_frame`).
    out_dir : path
    sync : pandas.DataFrame
        :func:`gaitwatch_lib.reports.summary.sync_frame` of the trials.
    methods : sequence of str, default :data:`PAPER_METHODS`
        See :func:`resolve_methods`.
    overwrite : bool, default True

    Returns
    -------
    (list of Path, list of dict)
        The files written and the agreement table's rows (:func:`agreement_rows`).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ms = resolve_methods(methods)
    files, rows = [], []
    for exp in EXPERIMENT_ORDER:
        tv = next((v for v in validations if v.experiment == exp and v.segments), None)
        if tv is not None:
            shown = tuple(m for m in ms[:2] if all(m in sv.estimates_deg for sv in tv.segments.values()))
            fig = plot_all_segments(tv, shown, window_s=_motion_window(tv))
            fig.axes[0].set_title(f"{exp.replace('_', ' ').capitalize()}: GaitWatch vs. Qualisys ({tv.trial_id})")
            files += save_figure(fig, out / f"fig_pitch_{exp}", overwrite=overwrite)
            files += save_figure(fig_cycle_curves(validations, exp, ms[0]), out / f"fig_cycles_{exp}",
                                 overwrite=overwrite)
    if len(summary):
        rows = agreement_rows(validations, strides, ms)
        files += write_table(agreement_frame(rows), out / "table_agreement", "", overwrite,
                             tex=agreement_latex(rows))
        files += save_figure(fig_rmse_by_experiment(summary), out / "fig_rmse_by_experiment", overwrite=overwrite)
        files += save_figure(fig_bland_altman(validations, rows, ms), out / "fig_bland_altman", overwrite=overwrite)
        files += write_table(readable_rmse(rmse_by_experiment(summary)), out / "table_rmse",
                             "Pitch RMSE (\\si{\\degree}) against Qualisys, mean over trials and the four leg "
                             "segments.", overwrite, index_label="Experiment")
        if "truth_rmse_deg" in summary:
            files += write_table(readable_rmse(rmse_by_experiment(summary, "truth_rmse_deg")), out / "table_rmse_truth",
                                 "Pitch RMSE (\\si{\\degree}) against the simulation's truth.", overwrite,
                                 index_label="Experiment")
    st = readable_sync(sync).set_index("Trial")
    cap = "Synchronisation of GaitWatch and Qualisys per trial (status and problems: table\\_sync.csv)."
    files += write_table(st, out / "table_sync", cap, overwrite, index_label="Trial",
                         tex=frame_latex(st.drop(columns=["Status", "Problems"], errors="ignore"), cap, "tab:table_sync",
                                         index_label="Trial", digits=4))
    return files, rows


def agreement_html(rows) -> str:
    """The agreement table for the index page (bias [CI], LoA [CI], ICC, CMC, ROM error)."""
    import html

    if not rows:
        return ""
    head = ("<tr><th>Experiment</th><th>Segment</th><th>Method</th><th>Bias (deg) [95% CI]</th>"
            "<th>LoA (deg) [95% CI]</th><th>ICC(A,1) of cycle ROM</th><th>CMC</th><th>ROM error (deg), mean (SD)</th>"
            "<th>cycles</th></tr>")
    body = []
    for r in rows:
        body.append("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in (
            r["experiment"].replace("_", " "), SEGMENT_LABELS.get(r["segment"], r["segment"]), label(r["method"]),
            _ci(r["bias_deg"], r["bias_ci_low_deg"], r["bias_ci_high_deg"]).replace("{--}", "-"),
            (f"{_ci(r['loa_low_deg'], r['loa_low_ci_low_deg'], r['loa_low_ci_high_deg'])} to "
             f"{_ci(r['loa_high_deg'], r['loa_high_ci_low_deg'], r['loa_high_ci_high_deg'])}").replace("{--}", "-"),
            _num(r["icc_rom"]).replace("{--}", "-"), _num(r["cmc"]).replace("{--}", "-"),
            f"{_num(r['rom_error_mean_deg'])} ({_num(r['rom_error_sd_deg'])})".replace("{--}", "-"),
            r["n_strides"])) + "</tr>")
    cap = agreement_caption(rows).replace("\\,", " ").replace("\\%", "%").replace("\\&", "&")
    return ("<h2>Agreement with Qualisys</h2><table class='dataframe'>" + head + "".join(body) + "</table>"
            f"<p>{html.escape(cap)} {html.escape(PARAMETER_NOTE)} Table as CSV and LaTeX: "
            "<a href='paper/table_agreement.csv'>table_agreement.csv</a>, "
            "<a href='paper/table_agreement.tex'>table_agreement.tex</a>.</p>")
