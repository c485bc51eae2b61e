"""A whole simulated study on disk: manoeuvres, trials, ground truth and ``study.toml``.

Layout of the study folder written by :func:`simulate_study`::

    study.toml                      the manifest (gaitwatch_lib.study_manifest)
    manoeuvres/<name>.mat           chapter 2 and 3 recordings (GaitWatch .mat)
    gaitwatch/GaitWatch_<NNNN>.mat  trial recordings (file number = Qualisys file's)
    qualisys/<trial id>.mat         QTM MAT exports (and one .tsv copy per subject)
    truth/device_true.toml          the simulated device's TRUE constants
    truth/<id>.toml, truth/<id>.npz ground truth of every recording

The manifest names the manual's device profile (``"default"``), as the lab
would use it. Truth is for tests and for report sections that compare
against it; the processing never reads it. Every file is byte-identical for
the same arguments (fixed MAT header dates, fixed zip entry dates).

``realism="lab"`` (the default) gives every trial a "lab" variant
(:func:`~gaitwatch_lib.simulate.variants.study_variant`: overground with
turns or facing a random direction, wand markers, clipped heel strikes,
clocks seconds apart, and by turns a short capture, a two-marker thigh or a
thigh marker lost); ``realism="classic"`` the classic treadmill trials. Each
trial's truth file records its variant (``[variant]``) and the manifest's
trial ``notes`` say it in words.
"""

from __future__ import annotations

import datetime as _dt
import io
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from gaitwatch_lib.atomic import atomic_path, write_text_atomic
from gaitwatch_lib.device.profile import write_profile
from gaitwatch_lib.io.markers import MarkerData
from gaitwatch_lib.io.qtm_mat import write_qtm_mat
from gaitwatch_lib.io.qtm_tsv import write_qtm_tsv
from gaitwatch_lib.io.recording import make_header, write_gaitwatch_mat
from gaitwatch_lib.io.toml_out import toml_comment_lines, toml_key, toml_string
from gaitwatch_lib.io.truth import TRUTH_FORMAT, load_truth  # noqa: F401 (load_truth: the reader of what this writes)
from gaitwatch_lib.study_manifest import (EXPERIMENTS, ManoeuvreRecording, SimulationInfo, Study, Subject, Trial,
                                          load_study, write_study)
from gaitwatch_lib.simulate.body import Anthropometry
from gaitwatch_lib.simulate.device import true_device_profile
from gaitwatch_lib.simulate.manoeuvres import MANOEUVRE_INFO, MANOEUVRES, simulate_manoeuvre
from gaitwatch_lib.simulate.trials import STUDY_START, _rng, simulate_trial
from gaitwatch_lib.simulate.variants import REALISM, study_variant

#: Version of the generator, written to the manifest's [simulation] table.
GENERATOR_VERSION = "gaitwatch_lib.simulate 2"
#: Seed of the committed default study.
DEFAULT_SEED = 20131210


def write_npz(path, arrays: dict, overwrite: bool = False) -> Path:
    """Write ``arrays`` as a compressed ``.npz`` with fixed zip dates (byte-identical output).

    :func:`numpy.savez_compressed` stamps each entry with the current time;
    this writes the same format (readable by :func:`numpy.load`) without it.
    """
    path = Path(path)
    with atomic_path(path, overwrite) as tmp:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            for name in sorted(arrays):
                buf = io.BytesIO()
                np.lib.format.write_array(buf, np.ascontiguousarray(arrays[name]), allow_pickle=False)
                info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                zf.writestr(info, buf.getvalue())
    return path


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, str):
        return toml_string(v)
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _toml(doc: dict, comment: str) -> str:
    """Small TOML writer: scalars and arrays first, then one level of tables (strings and keys escaped
    by :mod:`gaitwatch_lib.io.toml_out`, the project's one TOML escaper)."""
    out = toml_comment_lines(comment) + [""]
    tables = {k: v for k, v in doc.items() if isinstance(v, dict)}
    for k, v in doc.items():
        if k not in tables:
            out.append(f"{toml_key(k)} = {_toml_value(v)}")
    for k, v in tables.items():
        out += ["", f"[{toml_key(k)}]"] + [f"{toml_key(kk)} = {_toml_value(vv)}" for kk, vv in v.items()]
    return "\n".join(out) + "\n"


def _f32(x, step=1.0 / 1024):
    """float32 rounded to multiples of ``step`` (1/1024: about 0.001 deg), so the files compress."""
    return (np.round(np.asarray(x, dtype=float) / step) * step).astype(np.float32)


#: Biases are stored at 2 Hz (every 100th sample): they drift over seconds, not samples.
BIAS_STEP = 100


def _bias_2hz(b: np.ndarray) -> np.ndarray:
    return _f32(b[::BIAS_STEP], step=1.0 / 65536)


def write_trial_truth(truth: dict, stem: Path, overwrite: bool = False) -> Path:
    """Write a trial's truth as ``<stem>.toml`` (scalars) and ``<stem>.npz`` (arrays)."""
    stem = Path(stem)
    arrays = {"time_s": np.asarray(truth["time_s"], dtype=np.float64)}
    for u, p in truth["pitch_deg"].items():
        arrays[f"pitch_deg/{u}"] = _f32(p)
    for u, p in truth["marker_axis_pitch_deg"].items():
        arrays[f"marker_axis_pitch_deg/{u}"] = _f32(p)
    arrays["trunk_roll_deg"] = _f32(truth["trunk_roll_deg"])
    arrays["trunk_yaw_deg"] = _f32(truth["trunk_yaw_deg"])
    arrays["bias_time_s"] = np.asarray(truth["time_s"][::BIAS_STEP], dtype=np.float64)
    for u, b in truth["gyro_bias_dps"].items():
        arrays[f"gyro_bias_dps/{u}"] = _bias_2hz(b)
    for u, b in truth["acc_bias_g"].items():
        arrays[f"acc_bias_g/{u}"] = _bias_2hz(b)
    for k, v in truth["saturated"].items():
        arrays[f"saturated/{k}"] = np.asarray(v, dtype=bool)
    if "path_time_s" in truth:
        arrays["path_time_s"] = np.asarray(truth["path_time_s"], dtype=np.float64)
        arrays["pelvis_lab_mm"] = _f32(truth["pelvis_lab_mm"], step=1.0 / 16)
        arrays["pelvis_heading_lab_deg"] = _f32(truth["pelvis_heading_lab_deg"])
    npz = write_npz(stem.with_suffix(".npz"), arrays, overwrite)
    doc = {
        "format": TRUTH_FORMAT, "kind": "trial", "experiment": truth["experiment"],
        "subject": truth["subject"], "index": truth["index"], "seed": truth["seed"],
        "noise_scale": truth["noise_scale"], "arrays": npz.name, "device_profile": "device_true.toml",
        "quiet_standing_s": truth["quiet_standing_s"], "heading_deg": truth["heading_deg"],
        "qualisys_clock": {
            "offset_s": truth["qualisys_offset_s"], "drift_ppm": truth["qualisys_drift_ppm"],
            "rate_hz": truth["qualisys_rate_hz"],
            "definition": "Qualisys frame k (0-based) is at GaitWatch time "
                          "offset_s + k * (1 + drift_ppm * 1e-6) / rate_hz"},
        "imu_marker_misalignment_deg": truth["imu_marker_misalignment_deg"],
        "imu_mount_pitch_deg": truth["imu_mount_pitch_deg"],
        "saturated_samples": {k: int(np.sum(v)) for k, v in truth["saturated"].items()},
        "clip_levels": truth["clip_levels"],
        "events": {"t_s": [e[0] for e in truth["events"]], "label": [e[1] for e in truth["events"]]},
        "heel_strikes_s": truth["heel_strikes_s"],
    }
    if "toe_offs_s" in truth:  # final contacts (gaitwatch_lib.simulate.body.TOE_OFF_PHASE)
        doc["toe_offs_s"] = truth["toe_offs_s"]
    for key in ("qualisys_timestamp_error_s", "lab_heading_deg", "lab_origin_mm", "walkway_m", "markers_absent",
                "markers_missing", "variant"):
        if key in truth:
            doc[key] = truth[key]
    if "qualisys_timestamp_error_s" in truth:
        doc["qualisys_clock"]["timestamp_error_s"] = truth["qualisys_timestamp_error_s"]
    return write_text_atomic(stem.with_suffix(".toml"), _toml(
        doc, "Ground truth of a simulated trial (gaitwatch_lib.simulate). The processing never reads it.\n"
             "Arrays (pitch_deg/<unit>, marker_axis_pitch_deg/<unit>, ...) are in the .npz named below,\n"
             "on the GaitWatch time axis time_s; biases at 2 Hz on bias_time_s. A bias is in physical units\n"
             "(deg/s, g) on top of the TRUE constants of device_true.toml: the raw count offset is k * bias.\n"
             "pelvis_lab_mm and pelvis_heading_lab_deg (deg from the lab's +X towards +Y) at 20 Hz on\n"
             "path_time_s. qualisys_clock.timestamp_error_s: the QTM header's start minus the true one.\n"
             "heel_strikes_s and toe_offs_s: each leg's true initial and final contacts (GaitWatch clock, s)."),
        overwrite)


def write_manoeuvre_truth(truth: dict, stem: Path, overwrite: bool = False) -> Path:
    """Write a manoeuvre's truth as ``<stem>.toml`` and ``<stem>.npz``."""
    stem = Path(stem)
    arrays = {"quat_time_s": np.asarray(truth["time_s"][::10]),
              "quat": _f32(truth["quat"][::10], step=1.0 / 65536),
              "bias_time_s": np.asarray(truth["time_s"][::BIAS_STEP])}
    for u, b in truth["gyro_bias_dps"].items():
        arrays[f"gyro_bias_dps/{u}"] = _bias_2hz(b)
    for u, b in truth["acc_bias_g"].items():
        arrays[f"acc_bias_g/{u}"] = _bias_2hz(b)
    npz = write_npz(stem.with_suffix(".npz"), arrays, overwrite)
    turns = truth["turns"]
    doc = {
        "format": TRUTH_FORMAT, "kind": "manoeuvre", "name": truth["name"], "chapter": truth["chapter"],
        "unit": truth["unit"], "sensor": truth["sensor"], "axis": truth["axis"], "seed": truth["seed"],
        "noise_scale": truth["noise_scale"], "arrays": npz.name, "device_profile": "device_true.toml",
        "heading_deg": truth["heading_deg"],
        "static_intervals_s": [list(x) for x in truth["static_intervals_s"]],
        "turns": {"t0_s": [t[0] for t in turns], "t1_s": [t[1] for t in turns],
                  "label": [t[2] for t in turns], "angle_deg": [t[3] for t in turns]},
        "gyro_bias_dps_mean": {u: [float(x) for x in np.mean(b, axis=0)]
                               for u, b in truth["gyro_bias_dps"].items()},
        "saturated_samples": {k: int(np.sum(v)) for k, v in truth["saturated"].items()},
    }
    return write_text_atomic(stem.with_suffix(".toml"), _toml(
        doc, "Ground truth of a simulated manoeuvre (gaitwatch_lib.simulate). The processing never reads it.\n"
             "Arrays in the .npz: quat (body to navigation, w x y z) at 20 Hz on quat_time_s; biases at\n"
             "2 Hz on bias_time_s."),
        overwrite)


def _quantise_markers(mk: MarkerData) -> MarkerData:
    """Round coordinates to 1/64 mm and residuals to 1/16 mm (far below the noise): files compress."""
    pos = np.round(np.asarray(mk.positions_mm) * 64.0) / 64.0
    res = None if mk.residuals_mm is None else np.round(np.asarray(mk.residuals_mm) * 16.0) / 16.0
    return replace(mk, positions_mm=pos, residuals_mm=res)


def subject_anthropometry(seed: int, subject: str) -> tuple[float, Anthropometry]:
    """Height (m) and segment lengths of a simulated subject (thigh 0.245, shank 0.240 of height)."""
    srng = _rng(seed, "subject", subject)
    height = float(np.round(srng.uniform(1.62, 1.90), 3))
    return height, Anthropometry(thigh_m=float(np.round(0.245 * height + srng.normal(0, 0.01), 3)),
                                 shank_m=float(np.round(0.240 * height + srng.normal(0, 0.01), 3)))


def trial_start(subject_number: int, k: int) -> _dt.datetime:
    """GaitWatch start time of trial ``k`` (1-based, study order) of subject ``subject_number``."""
    return STUDY_START + _dt.timedelta(days=subject_number - 1, minutes=3 * k)


def simulate_study(out_dir, seed: int = DEFAULT_SEED, n_subjects: int = 1, trials_per_experiment: int = 1,
                   noise_scale: float = 1.0, overwrite: bool = False, realism: str = "lab") -> Study:
    """Simulate a complete study and write it, with its manifest, to ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
        Study folder (created). See the module docstring for the layout.
    seed : int, default 20131210
        Seed of everything; the same arguments give byte-identical files.
    n_subjects : int, default 1
        Subjects ``S01``, ``S02``, ...; each gets its own anthropometry.
    trials_per_experiment : int, default 1
        Trials of each of the five experiments per subject.
    noise_scale : float, default 1
        Multiplies every sensor noise and bias level.
    overwrite : bool, default False
        Replace existing files (else FileExistsError on the first one).
    realism : {'lab', 'classic'}, default 'lab'
        'lab': every trial a lab variant, assigned by
        :func:`~gaitwatch_lib.simulate.variants.study_variant` (one trial per
        experiment already has a two-marker thigh, a thigh marker lost and a
        short capture); 'classic': the classic treadmill trials.

    Returns
    -------
    Study
        As :func:`gaitwatch_lib.study_manifest.load_study` reads it back.

    Examples
    --------
    >>> import tempfile
    >>> from gaitwatch_lib.simulate.study import simulate_study
    >>> study = simulate_study(tempfile.mkdtemp())  # doctest: +SKIP
    >>> print(len(study.trials), len(study.recordings))  # doctest: +SKIP
    5 38
    """
    for name, v in (("n_subjects", n_subjects), ("trials_per_experiment", trials_per_experiment)):
        if not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"{name}={v!r}: must be an integer >= 1")
    if not np.isfinite(noise_scale) or noise_scale < 0:
        raise ValueError(f"noise_scale={noise_scale!r}: must be a finite number >= 0")
    if realism not in REALISM:
        raise ValueError(f"realism={realism!r}: must be one of {REALISM}")
    out = Path(out_dir).resolve()
    manifest = out / "study.toml"
    if manifest.exists() and not overwrite:
        raise FileExistsError(f"{manifest}: exists; pass overwrite=True (or --overwrite) to replace it")
    device = true_device_profile(seed)
    write_profile(device, out / "truth" / "device_true.toml",
                  comment=f"TRUE constants of the simulated device (seed {seed}). Truth: the processing "
                          "never reads it.", overwrite=overwrite)
    recordings = []
    for k, name in enumerate(MANOEUVRES):
        chapter, unit, sensor, axis = MANOEUVRE_INFO[name]
        rec, truth = simulate_manoeuvre(name, seed, noise_scale=noise_scale, device=device)
        start = STUDY_START - _dt.timedelta(hours=2) + _dt.timedelta(minutes=2 * k)
        rec = replace(rec, header=make_header(rec.n_samples, int(rec.fs_hz), start=start,
                                              file_number=k + 1))
        gw = write_gaitwatch_mat(rec, out / "manoeuvres" / f"{name}.mat", overwrite=overwrite)
        tr = write_manoeuvre_truth(truth, out / "truth" / name, overwrite=overwrite)
        recordings.append(ManoeuvreRecording(id=name, chapter=chapter, manoeuvre=name, unit=unit,
                                             sensor=sensor, axis=axis, gaitwatch=gw, truth=tr))
    subjects, trials = [], []
    for s in range(1, n_subjects + 1):
        sid = f"S{s:02d}"
        height, anthro = subject_anthropometry(seed, sid)
        subjects.append(Subject(id=sid, height_m=height, thigh_length_m=anthro.thigh_m,
                                shank_length_m=anthro.shank_m, notes="simulated subject"))
        k = 0
        for rep in range(1, trials_per_experiment + 1):
            for exp in EXPERIMENTS:
                k += 1
                number = 100 * s + k
                tid = f"{sid}_{exp}_{rep}"
                start = trial_start(s, k)
                variant = study_variant(exp, rep, realism)
                rec, mk, truth = simulate_trial(exp, seed, device=device, noise_scale=noise_scale,
                                                anthro=anthro, subject=sid, index=rep,
                                                file_number=number, start=start, variant=variant)
                gw = write_gaitwatch_mat(rec, out / "gaitwatch" / rec.header.default_file_name(),
                                         overwrite=overwrite)
                mk = _quantise_markers(mk)
                qpath = out / "qualisys" / f"{tid}.mat"
                write_qtm_mat(replace(mk, path=None), qpath, overwrite=overwrite)
                tsv = None
                if exp == "normal_gait" and rep == 1:
                    tsv = write_qtm_tsv(mk, out / "qualisys" / f"{tid}.tsv", overwrite=overwrite)
                tr = write_trial_truth(truth, out / "truth" / tid, overwrite=overwrite)
                trials.append(Trial(id=tid, subject=sid, experiment=exp, gaitwatch=gw, qualisys=qpath,
                                    qualisys_tsv=tsv, truth=tr,
                                    notes=f"GaitWatch file number {number}; Qualisys started "
                                          f"{truth['qualisys_offset_s']:.1f} s after the GaitWatch; "
                                          f"{variant.describe(exp)}"))
    study = Study(name=f"Simulated GaitWatch study (seed {seed})", root=out.resolve(),
                  device_profile="default", subjects=tuple(subjects), recordings=tuple(recordings),
                  trials=tuple(trials),
                  simulation=SimulationInfo(seed=int(seed), generator=f"{GENERATOR_VERSION} (realism {realism})",
                                            noise_scale=float(noise_scale)),
                  description="Virtual GaitWatch and Qualisys lab (gaitwatch_lib.simulate): the manual's "
                              f"chapter 2 and 3 manoeuvres and {trials_per_experiment} trial(s) of each chapter 5 "
                              f"experiment per subject, realism {realism!r} (gaitwatch_lib.simulate.variants). "
                              "Truth in truth/ (never read by the processing).")
    write_study(study, manifest, overwrite=overwrite)

    return load_study(manifest)
