"""The study manifest: one ``study.toml`` naming a study's subjects, files and device.

The default simulated study (``data/default_study/study.toml``, written by
:func:`gaitwatch_lib.simulate.simulate_study`) and a lab's own studies use the
same format. Every path in a manifest is relative to the manifest's folder
(absolute paths are allowed too); :func:`load_study` resolves them and checks
that every named file exists.

Format
------
A TOML document::

    format = "gaitwatch-study"
    format_version = 1
    name = "Treadmill study 2014"
    device_profile = "default"        # or a path to a device-profile TOML
    description = "free text"         # optional
    paper_methods = ["best-frozen", "lab-kf", "vqf"]  # optional: the paper outputs' methods (this default:
                                      # gaitwatch_lib.reports.paper.resolve_methods)

    [simulation]                      # only in simulated studies
    seed = 20131210
    generator = "gaitwatch_lib.simulate 1"

    [markers]                         # optional; default: the lab's own set
    set = "plug-in-gait"              # optional base: a known set's name
    pelvis = ["LASI", "RASI"]         # optional
    left_thigh = { lower = "LKNE", upper = "LTHI" }   # third optional
    left_shank = { lower = "LANK", upper = "LKNE" }

    [[subjects]]
    id = "S01"
    height_m = 1.78                   # optional anthropometry
    thigh_length_m = 0.43
    shank_length_m = 0.42
    notes = ""

    [[recordings]]                    # manoeuvre recordings (manual ch. 2, 3)
    id = "calib_left_shank_acc"
    chapter = "calibration"           # "axes" (ch. 2) or "calibration" (ch. 3)
    manoeuvre = "calib_left_shank_acc"
    unit = "left_shank"               # the unit(s) the manoeuvre exercises
    sensor = "acc"                    # "acc", "gyro" or "mag"
    axis = "xz"                       # axis or axes exercised
    gaitwatch = "manoeuvres/calib_left_shank_acc.mat"
    truth = "truth/calib_left_shank_acc.toml"   # optional

    [[trials]]                        # validation trials (manual ch. 5)
    id = "S01_normal_gait_1"
    subject = "S01"
    experiment = "normal_gait"        # see EXPERIMENTS
    gaitwatch = "gaitwatch/GaitWatch_0105.mat"
    qualisys = "qualisys/S01_normal_gait_1.mat"
    qualisys_tsv = "qualisys/S01_normal_gait_1.tsv"   # optional second export
    truth = "truth/S01_normal_gait_1.toml"            # optional
    notes = ""
    markers = { set = "helen-hayes", left_thigh = { lower = "LKNE", upper = "LTHI" } }  # optional

Marker sets
-----------
Which marker labels define each leg segment
(:mod:`gaitwatch_lib.io.marker_sets`). ``[markers]`` gives the study's set:
``set`` names a base among :data:`~gaitwatch_lib.io.marker_sets.KNOWN_MARKER_SETS`
(``"gaitwatch-lab"``, ``"plug-in-gait"``, ``"helen-hayes"``; default the
lab's own set), ``pelvis`` the left and right pelvis markers, and an entry
per leg segment (``left_thigh``, ``left_shank``, ``right_thigh``,
``right_shank``) replaces the base's markers of that segment: ``lower``
(distal) and ``upper`` (proximal) on its long axis, ``third`` (optional)
off that line in the segment's sagittal plane; a segment written without
``third`` is a two-marker segment. A trial's ``markers`` inline table
overrides the study's set per entry: without ``set`` its entries replace
the study's set's; with ``set`` they replace that known set's (the study's
entries then do not apply). :attr:`Trial.markers` is the resolved set
(:data:`~gaitwatch_lib.io.marker_sets.LAB_MARKER_SET` when neither gives
one). An unknown key, a segment name that is not a leg segment, an unknown
set name or a label that is not a string is refused when the manifest
loads. A study on the lab's set writes no ``[markers]``.

``device_profile = "default"`` means the profile shipped with
:mod:`gaitwatch_lib.device.profile` (the manual's 2013-12-10 constants), which
is what the lab would use; a simulated study's device has its own true
constants, written to its truth folder.

:func:`load_study` checks the whole manifest when it loads, so that a study
that cannot run stops before its first report: only the keys above (a
misspelt one is refused, not ignored), each array written ``[[...]]`` (a
``[trials]`` table is refused by name), at least one trial, every file named
a regular file, and the device profile (loaded and checked: a missing or
non-numeric constant is found here). Every message names the manifest, the
entry and the key.

Ground truth
------------
The ``truth`` entries exist only in simulated studies. They hold what the
simulation knows and a lab never does: the true segment pitch angles, the true
Qualisys clock offset and drift, the true device constants and sensor biases.
**The processing never reads them**: calibration, orientation estimation,
synchronisation and the reports' estimates use only the ``gaitwatch`` and
``qualisys`` files and the device profile; truth is read only by tests and by
report sections that say they compare against it.

Examples
--------
>>> from gaitwatch_lib.study_manifest import load_study
>>> from gaitwatch_lib.paths import default_study_manifest
>>> study = load_study(default_study_manifest())
>>> print(sorted({t.experiment for t in study.trials}))
['fast_walking', 'freezing', 'jumping', 'leg_swing', 'normal_gait']
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from gaitwatch_lib import _checks
from gaitwatch_lib.atomic import write_text_atomic
from gaitwatch_lib.errors import FileFormatError
from gaitwatch_lib.device.profile import array_of_tables, default_profile, load_profile
from gaitwatch_lib.io.files import read_bytes, regular_file
from gaitwatch_lib.io.marker_sets import LAB_MARKER_SET, MarkerSet, marker_set_from_table, marker_set_to_toml
from gaitwatch_lib.io.toml_out import toml_string

STUDY_FORMAT = "gaitwatch-study"
STUDY_FORMAT_VERSION = 1
#: The validation experiments of manual chapter 5.
EXPERIMENTS = ("fast_walking", "jumping", "leg_swing", "freezing", "normal_gait")
#: Manoeuvre chapters: axis identification (ch. 2) and calibration (ch. 3).
CHAPTERS = ("axes", "calibration")
SENSORS = ("acc", "gyro", "mag")


@dataclass(frozen=True)
class Subject:
    """A subject of the study (anthropometry optional, in metres)."""

    id: str
    height_m: float | None = None
    thigh_length_m: float | None = None
    shank_length_m: float | None = None
    notes: str = ""


@dataclass(frozen=True)
class Trial:
    """A validation trial: one GaitWatch recording and its Qualisys capture.

    Attributes
    ----------
    id, subject : str
    experiment : str
        One of :data:`EXPERIMENTS`.
    gaitwatch, qualisys : Path
        Absolute paths (resolved against the manifest's folder).
    qualisys_tsv : Path or None
        A second (TSV) export of the same capture.
    truth : Path or None
        Ground truth of a simulated trial (never read by the processing).
    notes : str
    markers : MarkerSet, default LAB_MARKER_SET
        The trial's marker labels, resolved (the study's ``[markers]`` with
        the trial's own ``markers`` entries over it; module docstring).
    """

    id: str
    subject: str
    experiment: str
    gaitwatch: Path
    qualisys: Path
    qualisys_tsv: Path | None = None
    truth: Path | None = None
    notes: str = ""
    markers: MarkerSet = LAB_MARKER_SET


@dataclass(frozen=True)
class ManoeuvreRecording:
    """A manoeuvre recording of manual chapter 2 (``'axes'``) or 3 (``'calibration'``).

    Attributes
    ----------
    id : str
    chapter : str
        ``'axes'`` or ``'calibration'``.
    manoeuvre : str
        The manoeuvre's name (for simulated studies one of
        :data:`gaitwatch_lib.simulate.MANOEUVRES`).
    unit : str
        Unit(s) exercised, e.g. ``'trunk'``, ``'left_shank'``.
    sensor : str
        ``'acc'``, ``'gyro'`` or ``'mag'``.
    axis : str
        Axis or axes exercised (``'z'``, ``'xz'``, ``'xyz'``).
    gaitwatch : Path
    truth : Path or None
    notes : str
    """

    id: str
    chapter: str
    manoeuvre: str
    unit: str
    sensor: str
    axis: str
    gaitwatch: Path
    truth: Path | None = None
    notes: str = ""


@dataclass(frozen=True)
class SimulationInfo:
    """How a simulated study was made."""

    seed: int
    generator: str
    noise_scale: float = 1.0


@dataclass(frozen=True)
class Study:
    """A study manifest, paths resolved (see the module docstring).

    Attributes
    ----------
    name : str
    root : Path
        The manifest's folder; relative paths in the file are relative to it.
    device_profile : Path or str
        A profile TOML path, or ``"default"`` for the shipped manual profile.
    subjects : tuple of Subject
    recordings : tuple of ManoeuvreRecording
    trials : tuple of Trial
    simulation : SimulationInfo or None
    description : str
    path : Path or None
        The manifest file itself.
    markers : MarkerSet, default LAB_MARKER_SET
        The study's ``[markers]`` set (each trial has its own, resolved,
        in :attr:`Trial.markers`).
    """

    name: str
    root: Path
    device_profile: Path | str
    subjects: tuple = ()
    recordings: tuple = ()
    trials: tuple = ()
    simulation: SimulationInfo | None = None
    description: str = ""
    path: Path | None = field(default=None, compare=False)
    markers: MarkerSet = LAB_MARKER_SET
    paper_methods: tuple = ()

    def trial(self, trial_id: str) -> Trial:
        """The trial with id ``trial_id`` (KeyError listing the ids otherwise)."""
        for t in self.trials:
            if t.id == trial_id:
                return t
        raise KeyError(f"study {self.name!r}: no trial {trial_id!r}; trials are "
                       f"{[t.id for t in self.trials]}")

    def recording(self, recording_id: str) -> ManoeuvreRecording:
        """The manoeuvre recording with id ``recording_id``."""
        for r in self.recordings:
            if r.id == recording_id:
                return r
        raise KeyError(f"study {self.name!r}: no recording {recording_id!r}; recordings are "
                       f"{[r.id for r in self.recordings]}")

    def trials_of(self, experiment: str) -> tuple:
        """Trials of one experiment, in manifest order."""
        if experiment not in EXPERIMENTS:
            raise ValueError(f"experiment={experiment!r}: must be one of {EXPERIMENTS}")
        return tuple(t for t in self.trials if t.experiment == experiment)

    def profile(self):
        """Load the study's device profile (:class:`~gaitwatch_lib.device.profile.DeviceProfile`)."""
        if self.device_profile == "default":
            return default_profile()
        return load_profile(self.device_profile)


# --------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------

#: The keys a manifest may hold, per table (a misspelt key is refused, not ignored).
KEYS = {
    "manifest": ("format", "format_version", "name", "device_profile", "description", "simulation",
                 "subjects", "recordings", "trials", "markers", "paper_methods"),
    "simulation": ("seed", "generator", "noise_scale"),
    "subjects": ("id", "height_m", "thigh_length_m", "shank_length_m", "notes"),
    "recordings": ("id", "chapter", "manoeuvre", "unit", "sensor", "axis", "gaitwatch", "truth", "notes"),
    "trials": ("id", "subject", "experiment", "gaitwatch", "qualisys", "qualisys_tsv", "truth", "notes",
               "markers"),
}


def _str(entry: dict, key: str, path, where: str, required: bool = True, default: str = "") -> str:
    if key not in entry:
        if required:
            raise FileFormatError(path, f"{where}: missing key {key!r}")
        return default
    v = entry[key]
    if not isinstance(v, str):
        raise FileFormatError(path, f"{where}: key {key!r} is {v!r}; expected a string")
    return v


def _known_keys(entry: dict, table: str, path, where: str) -> None:
    unknown = [k for k in entry if k not in KEYS[table]]
    if unknown:
        raise FileFormatError(path, f"{where}: unknown key {unknown[0]!r}; the keys of "
                                    f"{'the manifest' if table == 'manifest' else repr(table)} are "
                                    f"{list(KEYS[table])}")


def _file(entry: dict, key: str, path: Path, root: Path, where: str, required: bool = True):
    rel = _str(entry, key, path, where, required=required, default="")
    if not rel:
        if required:
            raise FileFormatError(path, f"{where}: key {key!r} is empty")
        return None
    p = Path(rel).expanduser()
    p = p if p.is_absolute() else (root / p)
    p = p.resolve()
    try:
        regular_file(p)
    except FileNotFoundError:
        raise FileFormatError(path, f"{where}: {key} = {rel!r}: file {p} does not exist") from None
    except FileFormatError as exc:
        raise FileFormatError(path, f"{where}: {key} = {rel!r}: {exc}") from None
    return p


def _opt_float(entry: dict, key: str, path, where: str):
    if key not in entry:
        return None
    try:
        return _checks.positive(key, entry[key])
    except ValueError:
        raise FileFormatError(path, f"{where}: {key} = {entry[key]!r} must be a positive length "
                                    "(a number, in metres)") from None


def _unique(items, path, what: str):
    seen = set()
    for it in items:
        if it.id in seen:
            raise FileFormatError(path, f"duplicate {what} id {it.id!r}")
        seen.add(it.id)


def _entry_name(kind: str, i: int, entry: dict) -> str:
    ident = entry.get("id")
    return f"{kind}[{i}]" + (f" (id {ident!r})" if isinstance(ident, str) else "")


def _simulation(s, path) -> SimulationInfo:
    if not isinstance(s, dict):
        raise FileFormatError(path, f"simulation is {s!r}; expected a table [simulation]")
    _known_keys(s, "simulation", path, "[simulation]")
    for key in ("seed", "generator"):
        if key not in s:
            raise FileFormatError(path, f"[simulation]: missing key {key!r}")
    try:
        seed = _checks.integer("seed", s["seed"], minimum=0)
        noise = _checks.nonnegative("noise_scale", s.get("noise_scale", 1.0))
    except ValueError as exc:
        raise FileFormatError(path, f"[simulation]: {exc}") from None
    return SimulationInfo(seed=seed, generator=_str(s, "generator", path, "[simulation]"), noise_scale=noise)


def _checked_profile(prof: Path, rel, path) -> None:
    """Load the study's device profile now, so that a bad constant stops the study before any report."""
    try:
        load_profile(prof)
    except FileFormatError as exc:
        raise FileFormatError(path, f"device_profile = {rel!r}: {exc}") from None


def parse_study(doc: dict, path) -> Study:
    """Build a :class:`Study` from a parsed manifest; ``path`` is the manifest file.

    Every entry is checked here, so that a study that cannot run is refused
    when it is loaded, not after its reports were built: the keys and their
    types, the ``[[...]]`` arrays of tables, at least one trial, every file
    named (a regular file; a FIFO or a directory is refused), and the device
    profile (loaded with :func:`~gaitwatch_lib.device.profile.load_profile`,
    which checks every constant). The message names the manifest, the entry
    and the key.
    """
    path = Path(path).resolve()
    root = path.parent
    if doc.get("format") != STUDY_FORMAT:
        raise FileFormatError(path, f"format is {doc.get('format')!r}; expected {STUDY_FORMAT!r}")
    ver = doc.get("format_version")
    if type(ver) is not int or ver != STUDY_FORMAT_VERSION:
        raise FileFormatError(path, f"format_version is {ver!r}; this library reads {STUDY_FORMAT_VERSION}")
    _known_keys(doc, "manifest", path, "manifest")
    name = _str(doc, "name", path, "manifest")
    prof = _str(doc, "device_profile", path, "manifest")
    if prof != "default":
        rel = prof
        prof = _file(doc, "device_profile", path, root, "manifest")
        _checked_profile(prof, rel, path)
    subject_entries, recording_entries, trial_entries = (array_of_tables(doc, k, path)
                                                         for k in ("subjects", "recordings", "trials"))
    markers = (marker_set_from_table(doc["markers"], path, "[markers]") if "markers" in doc
               else LAB_MARKER_SET)
    subjects = []
    for i, e in enumerate(subject_entries):
        where = _entry_name("subjects", i, e)
        _known_keys(e, "subjects", path, where)
        subjects.append(Subject(
            id=_str(e, "id", path, where),
            height_m=_opt_float(e, "height_m", path, where),
            thigh_length_m=_opt_float(e, "thigh_length_m", path, where),
            shank_length_m=_opt_float(e, "shank_length_m", path, where),
            notes=_str(e, "notes", path, where, required=False)))
    _unique(subjects, path, "subject")
    subject_ids = {s.id for s in subjects}
    recordings = []
    for i, e in enumerate(recording_entries):
        where = _entry_name("recordings", i, e)
        _known_keys(e, "recordings", path, where)
        chapter = _str(e, "chapter", path, where)
        if chapter not in CHAPTERS:
            raise FileFormatError(path, f"{where}: chapter {chapter!r} not one of {CHAPTERS}")
        sensor = _str(e, "sensor", path, where)
        if sensor not in SENSORS:
            raise FileFormatError(path, f"{where}: sensor {sensor!r} not one of {SENSORS}")
        recordings.append(ManoeuvreRecording(
            id=_str(e, "id", path, where), chapter=chapter,
            manoeuvre=_str(e, "manoeuvre", path, where), unit=_str(e, "unit", path, where),
            sensor=sensor, axis=_str(e, "axis", path, where),
            gaitwatch=_file(e, "gaitwatch", path, root, where),
            truth=_file(e, "truth", path, root, where, required=False),
            notes=_str(e, "notes", path, where, required=False)))
    _unique(recordings, path, "recording")
    if not trial_entries:
        raise FileFormatError(path, "no [[trials]]: a study needs at least one validation trial (manual "
                                    f"chapter 5; the manifest has {len(recordings)} manoeuvre recordings)")
    trials = []
    for i, e in enumerate(trial_entries):
        where = _entry_name("trials", i, e)
        _known_keys(e, "trials", path, where)
        exp = _str(e, "experiment", path, where)
        if exp not in EXPERIMENTS:
            raise FileFormatError(path, f"{where}: experiment {exp!r} is not one of {EXPERIMENTS}")
        subj = _str(e, "subject", path, where)
        if subjects and subj not in subject_ids:
            raise FileFormatError(path, f"{where}: subject {subj!r} is not in [[subjects]] "
                                        f"({sorted(subject_ids)})")
        trials.append(Trial(
            id=_str(e, "id", path, where), subject=subj, experiment=exp,
            gaitwatch=_file(e, "gaitwatch", path, root, where),
            qualisys=_file(e, "qualisys", path, root, where),
            qualisys_tsv=_file(e, "qualisys_tsv", path, root, where, required=False),
            truth=_file(e, "truth", path, root, where, required=False),
            notes=_str(e, "notes", path, where, required=False),
            markers=(marker_set_from_table(e["markers"], path, f"{where}: markers", base=markers)
                     if "markers" in e else markers)))
    _unique(trials, path, "trial")
    sim = _simulation(doc["simulation"], path) if "simulation" in doc else None
    return Study(name=name, root=root, device_profile=prof, subjects=tuple(subjects),
                 recordings=tuple(recordings), trials=tuple(trials), simulation=sim,
                 description=_str(doc, "description", path, "manifest", required=False), path=path,
                 markers=markers, paper_methods=_paper_methods(doc, path))


def _paper_methods(doc: dict, path) -> tuple:
    """The manifest's ``paper_methods``, a list of names; () when absent.

    Which names exist is checked where the methods are known, before a study
    run starts (:func:`gaitwatch_lib.reports.paper.check_methods`).
    """
    if "paper_methods" not in doc:
        return ()
    v = doc["paper_methods"]
    if not (isinstance(v, list) and v and all(isinstance(m, str) for m in v)):
        raise FileFormatError(path, f"paper_methods is {v!r}; expected a non-empty list of method names")
    return tuple(v)


def load_study(path) -> Study:
    """Read a study manifest and check it.

    Parameters
    ----------
    path : str or Path
        The ``study.toml`` file, or a folder containing one.

    Returns
    -------
    Study
        With every path absolute, resolved against the manifest's folder.

    Raises
    ------
    FileNotFoundError
        No manifest at ``path``.
    FileFormatError
        Not a regular file, not UTF-8, not valid TOML, wrong ``format``, a
        missing or unknown key (in ``[markers]`` and a trial's ``markers``
        too: a segment that is not a leg segment, an unknown set, a label
        that is not a string), ``[trials]`` (a table) instead of
        ``[[trials]]``, no trial, an unknown experiment, chapter or sensor
        (the message lists the allowed ones), a file that does not exist or
        is not a regular file, a device profile that does not load, or a
        duplicate id. The message names the manifest, the entry (e.g.
        ``trials[2] (id 'S01_jumping_1')``) and the key.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "study.toml"
    try:
        raw = read_bytes(path)
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no study manifest there") from None
    try:
        doc = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise FileFormatError(path, f"not UTF-8 text ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise FileFormatError(path, f"not valid TOML: {exc}") from None
    return parse_study(doc, path)


# --------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------

def _q(s) -> str:
    return toml_string(str(s))


def _rel(p, root: Path, base: Path | None = None) -> str:
    p = Path(p)
    if not p.is_absolute() and base is not None:
        p = Path(base) / p
    try:
        return p.resolve().relative_to(root.resolve()).as_posix()
    except ValueError:
        return str(p)


def study_to_toml(study: Study, root: Path | None = None) -> str:
    """Serialise ``study`` as manifest text; paths are written relative to ``root``."""
    root = Path(root if root is not None else study.root)
    base = Path(study.root)

    def rel(p):
        return _rel(p, root, base)

    out = ["# GaitWatch study manifest (format: gaitwatch_lib.study_manifest).",
           "# Paths are relative to this file's folder.", "",
           f"format = {_q(STUDY_FORMAT)}", f"format_version = {STUDY_FORMAT_VERSION}",
           f"name = {_q(study.name)}"]
    prof = study.device_profile
    out.append(f"device_profile = {_q(prof if prof == 'default' else rel(prof))}")
    if study.description:
        out.append(f"description = {_q(study.description)}")
    if study.paper_methods:
        out.append("paper_methods = [" + ", ".join(_q(m) for m in study.paper_methods) + "]")
    if study.simulation is not None:
        s = study.simulation
        out += ["", "[simulation]", f"seed = {int(s.seed)}", f"generator = {_q(s.generator)}",
                f"noise_scale = {float(s.noise_scale)!r}"]
    if study.markers != LAB_MARKER_SET:
        out += ["", marker_set_to_toml(study.markers).rstrip("\n")]
    for s in study.subjects:
        out += ["", "[[subjects]]", f"id = {_q(s.id)}"]
        for key in ("height_m", "thigh_length_m", "shank_length_m"):
            v = getattr(s, key)
            if v is not None:
                out.append(f"{key} = {float(v)!r}")
        if s.notes:
            out.append(f"notes = {_q(s.notes)}")
    for r in study.recordings:
        out += ["", "[[recordings]]", f"id = {_q(r.id)}", f"chapter = {_q(r.chapter)}",
                f"manoeuvre = {_q(r.manoeuvre)}", f"unit = {_q(r.unit)}", f"sensor = {_q(r.sensor)}",
                f"axis = {_q(r.axis)}", f"gaitwatch = {_q(rel(r.gaitwatch))}"]
        if r.truth is not None:
            out.append(f"truth = {_q(rel(r.truth))}")
        if r.notes:
            out.append(f"notes = {_q(r.notes)}")
    for t in study.trials:
        out += ["", "[[trials]]", f"id = {_q(t.id)}", f"subject = {_q(t.subject)}",
                f"experiment = {_q(t.experiment)}", f"gaitwatch = {_q(rel(t.gaitwatch))}",
                f"qualisys = {_q(rel(t.qualisys))}"]
        if t.qualisys_tsv is not None:
            out.append(f"qualisys_tsv = {_q(rel(t.qualisys_tsv))}")
        if t.truth is not None:
            out.append(f"truth = {_q(rel(t.truth))}")
        if t.notes:
            out.append(f"notes = {_q(t.notes)}")
        if t.markers != study.markers:
            try:
                out.append(f"markers = {marker_set_to_toml(t.markers, inline_context=study.markers)}")
            except ValueError as exc:
                raise ValueError(f"trial {t.id!r}: markers: {exc}") from None
    return "\n".join(out) + "\n"


def write_study(study: Study, path, overwrite: bool = False) -> Path:
    """Write ``study`` as a manifest at ``path``, atomically.

    Parameters
    ----------
    study : Study
        Its paths (absolute, or relative to ``study.root``) are written
        relative to ``path``'s folder when they lie under it.
    path : str or Path
        The manifest file (conventionally ``<study folder>/study.toml``).
    overwrite : bool, default False
        Replace an existing manifest (else FileExistsError).

    Returns
    -------
    Path
        ``path``; :func:`load_study` reads it back equal to ``study`` (with
        ``root`` the manifest's folder).
    """
    path = Path(path)
    for kind, items in (("trial", study.trials), ("recording", study.recordings),
                        ("subject", study.subjects)):
        _unique(items, path, kind)
    for t in study.trials:
        if t.experiment not in EXPERIMENTS:
            raise ValueError(f"trial {t.id!r}: experiment {t.experiment!r} not one of {EXPERIMENTS}")
    return write_text_atomic(path, study_to_toml(study, path.parent.resolve()), overwrite=overwrite)


def study_inputs(study) -> list:
    """Every file of a study (manifest, recordings, trials' GaitWatch and Qualisys files)."""
    files = [study.path] if study.path else []
    files += [r.gaitwatch for r in study.recordings]
    for t in study.trials:
        files += [t.gaitwatch, t.qualisys] + ([t.qualisys_tsv] if t.qualisys_tsv else [])
    if study.device_profile != "default":
        files.append(study.device_profile)
    return files
