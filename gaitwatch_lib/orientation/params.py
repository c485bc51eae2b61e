"""Parameters of the pitch methods: one frozen dataclass per estimator, and the files of tuned values.

Every estimator of the method registry (:mod:`gaitwatch_lib.orientation.methods`)
takes its parameters as ONE frozen dataclass, checked when it is made (a bad
value raises ``ValueError`` naming the class and field) and holding the
checked values (numbers as floats); units are in the field names. The
classes of the 2-state filters live beside the filters that take them:
:class:`~gaitwatch_lib.orientation.pitch.kalman.KalmanParams` (manual section
4.1.3.2) and :class:`~gaitwatch_lib.orientation.pitch.kalman.GatedKalmanParams`
in :mod:`~gaitwatch_lib.orientation.pitch.kalman`,
:class:`~gaitwatch_lib.orientation.pitch.lab.LabKalmanParams` (the lab's
``alpha, beta``) and :class:`~gaitwatch_lib.orientation.pitch.lab.LabGatedKalmanParams`
in :mod:`~gaitwatch_lib.orientation.pitch.lab`, the quaternion filters' in
their modules (e.g. :class:`~gaitwatch_lib.orientation.quaternion.mekf.MekfParams`);
this module adds those of the methods built on them: :class:`SmootherParams`,
:class:`InertialParams`, :class:`VqfParams` and :class:`LeverSmootherParams`.

Flat view
---------
The tuning (:mod:`gaitwatch_lib.tuning`) searches over named numbers;
:func:`flatten` turns a parameter object into ``{field: value}`` (nested
parameter objects inlined, so ``SmootherParams.kalman.acc_noise_deg`` is
``acc_noise_deg``) and :func:`rebuild` makes the object again from such a dict.

Files of tuned values
---------------------
Values chosen by a tuning are data, not code: they live in one TOML file per
study they were tuned on (``gaitwatch_lib/params/<study>.toml``), written by
the command that tuned them and read when the library is imported
(:func:`read_params_file`). A file has three tables::

    [source]                     # where the values come from (all four keys required)
    study = "legs"
    training_data = "..."        # the trials the values were chosen on
    command = "..."              # the command that produced them
    date = "2026-12-12"

    [training_mean_rmse_deg]     # optional: each method's score on the training data
    kf = 5.228

    [params.kf]                  # one table per method: the flat fields of its class
    gyro_noise_dps = 2.0
    ...

Floats are written with ``repr`` (:func:`params_file_text`), which reads back
to the same double, so a file written from a tuning result reproduces it bit
for bit.
"""

from __future__ import annotations

import functools
import math
import tomllib
import typing
from dataclasses import MISSING, dataclass, fields, is_dataclass
from pathlib import Path
from typing import Mapping

from gaitwatch_lib import _checks
from gaitwatch_lib.atomic import write_text_atomic
from gaitwatch_lib.errors import FileFormatError
from gaitwatch_lib.io.toml_out import toml_comment_lines, toml_string
from gaitwatch_lib.orientation.pitch.kalman import KalmanParams
from gaitwatch_lib.paths import PACKAGE_DIR

#: Folder of the files of tuned parameters (installed with the package).
PARAMS_DIR = PACKAGE_DIR / "params"
#: Keys every ``[source]`` table must have.
SOURCE_KEYS = ("study", "training_data", "command", "date")


@dataclass(frozen=True)
class SmootherParams:
    """The offline smoother whose observation noise grows with the motion (leg ``smoother``).

    Attributes
    ----------
    kalman : KalmanParams
        Noise of the filter at rest; ``kalman.acc_noise_deg`` is the base
        observation SD :math:`\\sigma_0`.
    norm_gain_deg_per_g : float
        Added observation SD per g of ``| |a| - 1 g |`` (deg/g), >= 0.
    rate_gain_deg_per_dps : float
        Added observation SD per deg/s of rate (deg per deg/s), >= 0.

    Notes
    -----
    :math:`\\sigma_k = \\sqrt{\\sigma_0^2 + (c_a\\,||a_k| - 1|)^2 + (c_\\omega\\,\\omega_k)^2}`
    (see :func:`gaitwatch_lib.orientation.leg_estimators.pitch_smoother`).
    """

    kalman: KalmanParams
    norm_gain_deg_per_g: float
    rate_gain_deg_per_dps: float

    def __post_init__(self):
        _checks.instance("SmootherParams.kalman", self.kalman, KalmanParams)
        _checks.store_checked(self, _checks.nonnegative, "norm_gain_deg_per_g", "rate_gain_deg_per_dps")


@dataclass(frozen=True)
class InertialParams:
    """The navigation-frame method (leg ``inertial``).

    Attributes
    ----------
    tau_s : float
        Time constant of the zero-phase low-pass of the accelerometer in the
        navigation frame (s), > 0 (see
        :func:`gaitwatch_lib.orientation.leg_estimators.pitch_inertial`).
    """

    tau_s: float

    def __post_init__(self):
        _checks.store_checked(self, _checks.positive, "tau_s")


@dataclass(frozen=True)
class VqfParams:
    """vqf's parameters (Laidig and Seel 2023): its accelerometer time constant, and the rig's mount.

    The ``params`` of :func:`gaitwatch_lib.orientation.peers.vqf_orientation`
    (which passes ``tau_acc_s`` to vqf) and of the rig's vqf methods
    (:func:`gaitwatch_lib.orientation.rig_pitch.rig_vqf`, which also adds
    ``acc_mount_offset_deg`` to its angle).

    Attributes
    ----------
    tau_acc_s : float
        vqf's ``tauAcc`` (s), > 0: time constant of its accelerometer low-pass.
    acc_mount_offset_deg : float, default 0.0
        Mounting angle of the accelerometer on the rig arm relative to the
        reference's zero (deg), finite, added to the rig angle.

    Raises
    ------
    ValueError
        A value out of range (naming the class and field).

    Examples
    --------
    >>> from gaitwatch_lib.orientation.params import VqfParams
    >>> print(VqfParams(3))
    VqfParams(tau_acc_s=3.0, acc_mount_offset_deg=0.0)
    """

    tau_acc_s: float
    acc_mount_offset_deg: float = 0.0

    def __post_init__(self):
        _checks.store_checked(self, _checks.positive, "tau_acc_s")
        _checks.store_checked(self, _checks.finite, "acc_mount_offset_deg")


@dataclass(frozen=True)
class LeverSmootherParams:
    """The RTS smoother on an accelerometer with the rig arm's rotational acceleration removed.

    Attributes
    ----------
    kalman : KalmanParams
        Noise of the smoother.
    lever_x_m, lever_z_m : float
        Position of the sensor relative to the rig's axis in its X and Z
        axes (m), finite (see
        :func:`gaitwatch_lib.orientation.pitch.lever_arm.lever_arm_acceleration_g`).
    acc_mount_offset_deg : float
        Mounting angle of the accelerometer on the arm (deg), added to its
        rig angle; 0 leaves it out.
    cutoff_hz : float
        Cut-off of the zero-phase low-pass of the rate before it is
        differentiated (Hz), > 0.
    """

    kalman: KalmanParams
    lever_x_m: float
    lever_z_m: float
    acc_mount_offset_deg: float
    cutoff_hz: float

    def __post_init__(self):
        _checks.instance("LeverSmootherParams.kalman", self.kalman, KalmanParams)
        _checks.store_checked(self, _checks.finite, "lever_x_m", "lever_z_m", "acc_mount_offset_deg")
        _checks.store_checked(self, _checks.positive, "cutoff_hz")


# ---------------------------------------------------------------------------
# flat view
# ---------------------------------------------------------------------------


@functools.lru_cache(maxsize=None)
def _layout(cls) -> tuple:
    """``((field, nested class or None, has default), ...)`` of a parameter class."""
    if not (isinstance(cls, type) and is_dataclass(cls)):
        raise ValueError(f"params class must be a dataclass, got {cls!r}")
    hints = typing.get_type_hints(cls)
    out = []
    for f in fields(cls):
        t = hints.get(f.name)
        nested = t if isinstance(t, type) and is_dataclass(t) else None
        out.append((f.name, nested, f.default is not MISSING or f.default_factory is not MISSING))
    return tuple(out)


@functools.lru_cache(maxsize=None)
def field_names(cls) -> tuple[str, ...]:
    """The flat field names of a parameter class, in :func:`flatten` order.

    Raises
    ------
    ValueError
        If two nested fields share a name (the flat view would be ambiguous).

    Examples
    --------
    >>> from gaitwatch_lib.orientation.params import SmootherParams, field_names
    >>> field_names(SmootherParams)
    ('gyro_noise_dps', 'bias_walk_dps_per_s', 'acc_noise_deg', 'norm_gain_deg_per_g', 'rate_gain_deg_per_dps')
    """
    names = []
    for name, nested, _default in _layout(cls):
        names.extend(field_names(nested) if nested is not None else (name,))
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"{cls.__name__}: fields {dup} occur twice in the flat view")
    return tuple(names)


def flatten(params) -> dict:
    """``{field: value}`` of a parameter object, nested parameter objects inlined.

    Parameters
    ----------
    params : dataclass instance
        E.g. a :class:`SmootherParams`.

    Returns
    -------
    dict
        Flat field name -> value, in :func:`field_names` order.

    Examples
    --------
    >>> from gaitwatch_lib.orientation.params import InertialParams, flatten
    >>> flatten(InertialParams(5.1))
    {'tau_s': 5.1}
    """
    field_names(type(params))  # refuses ambiguous classes
    out = {}
    for name, nested, _default in _layout(type(params)):
        value = getattr(params, name)
        if nested is not None:
            out.update(flatten(value))
        else:
            out[name] = value
    return out


def _build(cls, flat):
    kwargs = {}
    for name, nested, has_default in _layout(cls):
        if nested is not None:
            kwargs[name] = _build(nested, flat)
        elif name in flat:
            kwargs[name] = flat[name]
        elif not has_default:
            raise ValueError(f"{cls.__name__}: value of {name!r} missing")
    return cls(**kwargs)


def rebuild(cls, flat: Mapping):
    """The parameter object of class ``cls`` with the flat values ``flat`` (inverse of :func:`flatten`).

    Parameters
    ----------
    cls : type
        A parameter dataclass.
    flat : mapping str -> value
        Its flat fields (:func:`field_names`); fields with a default may be left out.

    Returns
    -------
    cls instance
        Checked by the class itself.

    Raises
    ------
    ValueError
        A field unknown to ``cls``, one missing, or a value the class refuses.

    Examples
    --------
    >>> from gaitwatch_lib.orientation.params import SmootherParams, flatten, rebuild
    >>> p = rebuild(SmootherParams, {"gyro_noise_dps": 2.0, "bias_walk_dps_per_s": 0.623, "acc_noise_deg": 60.0,
    ...                              "norm_gain_deg_per_g": 178.0, "rate_gain_deg_per_dps": 0.47})
    >>> print(p.kalman.acc_noise_deg, rebuild(SmootherParams, flatten(p)) == p)
    60.0 True
    """
    unknown = [k for k in flat if k not in field_names(cls)]
    if unknown:
        raise ValueError(f"{cls.__name__} has no field {unknown[0]!r}; its fields are {list(field_names(cls))}")
    return _build(cls, flat)


# ---------------------------------------------------------------------------
# files of tuned values
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class ParamsFile:
    """A file of tuned parameters, read and checked (see the module docstring).

    Attributes
    ----------
    path : Path
        The file read.
    source : dict
        ``study``, ``training_data``, ``command``, ``date`` (strings).
    params : dict
        Method name -> its parameter object.
    training_mean_rmse_deg : dict
        Method name -> score on the training data (deg); may be empty.
    """

    path: Path
    source: dict
    params: dict
    training_mean_rmse_deg: dict


def _number(path, key, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise FileFormatError(path, f"key {key!r} must be a number, got {value!r}")
    return float(value)


def read_params_file(path, classes: Mapping[str, type]) -> ParamsFile:
    """Read a file of tuned parameters: exactly the methods of ``classes``, each checked by its class.

    Parameters
    ----------
    path : str or Path
        The TOML file (see the module docstring).
    classes : mapping method name -> parameter class
        The methods the file must hold, no more, no fewer.

    Returns
    -------
    ParamsFile

    Raises
    ------
    FileNotFoundError
        No such file.
    FileFormatError
        Not TOML, a table or key missing or unknown, a value not a number or
        refused by its class; the message names the file and the key.

    Examples
    --------
    >>> from gaitwatch_lib.orientation.params import InertialParams, PARAMS_DIR, read_params_file
    >>> from gaitwatch_lib.orientation.pitch.kalman import GatedKalmanParams
    >>> from gaitwatch_lib.orientation.quaternion.mekf import MekfParams
    >>> f = read_params_file(PARAMS_DIR / "legs.toml", {"inertial": InertialParams, "kf": KalmanParams,
    ...     "gated-kf": GatedKalmanParams, "smoother": SmootherParams, "mekf": MekfParams})
    >>> print(sorted(f.params), f.params["mekf"].clipped_excess_g, f.source["study"])
    ['gated-kf', 'inertial', 'kf', 'mekf', 'smoother'] 1.0 legs
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: file of tuned parameters not found")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise FileFormatError(path, f"not a TOML file ({exc})") from None
    unknown = sorted(set(data) - {"source", "params", "training_mean_rmse_deg"})
    if unknown:
        raise FileFormatError(path, f"unknown table {unknown[0]!r}; allowed: source, training_mean_rmse_deg, params")
    source = data.get("source")
    if not isinstance(source, dict):
        raise FileFormatError(path, "table [source] missing")
    for key in SOURCE_KEYS:
        if not isinstance(source.get(key), str) or not source[key].strip():
            raise FileFormatError(path, f"key 'source.{key}' missing or not a non-empty string")
    extra = sorted(set(source) - set(SOURCE_KEYS))
    if extra:
        raise FileFormatError(path, f"unknown key 'source.{extra[0]}'; allowed: {', '.join(SOURCE_KEYS)}")
    scores = data.get("training_mean_rmse_deg", {})
    if not isinstance(scores, dict):
        raise FileFormatError(path, "'training_mean_rmse_deg' must be a table")
    scores = {k: _number(path, f"training_mean_rmse_deg.{k}", v) for k, v in scores.items()}
    tables = data.get("params")
    if not isinstance(tables, dict):
        raise FileFormatError(path, "table [params] missing")
    for name in classes:
        if name not in tables:
            raise FileFormatError(path, f"table [params.{name}] missing")
    params = {}
    for name, table in tables.items():
        if name not in classes:
            raise FileFormatError(path, f"unknown method [params.{name}]; expected {sorted(classes)}")
        if not isinstance(table, dict):
            raise FileFormatError(path, f"'params.{name}' must be a table")
        cls = classes[name]
        for key in table:
            if key not in field_names(cls):
                raise FileFormatError(path, f"unknown key 'params.{name}.{key}'; {cls.__name__} has "
                                            f"{list(field_names(cls))}")
        for key in field_names(cls):
            if key not in table:
                raise FileFormatError(path, f"key 'params.{name}.{key}' missing")
        flat = {k: _number(path, f"params.{name}.{k}", v) for k, v in table.items()}
        try:
            params[name] = rebuild(cls, flat)
        except ValueError as exc:
            raise FileFormatError(path, f"[params.{name}]: {exc}") from None
    return ParamsFile(path, dict(source), params, scores)


def _toml_value(value) -> str:
    if isinstance(value, str):
        return toml_string(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)) and not hasattr(value, "__float__"):
        raise ValueError(f"cannot write {value!r} to a parameter file (numbers and strings only)")
    v = float(value)
    if math.isnan(v):
        return "nan"
    return repr(v)  # repr(float) reads back to the same double


def params_file_text(source: Mapping[str, str], params: Mapping[str, object],
                     training_mean_rmse_deg: Mapping[str, float] | None = None, comment: str = "") -> str:
    """The TOML text of a file of tuned parameters (read back by :func:`read_params_file`).

    Parameters
    ----------
    source : mapping
        ``study``, ``training_data``, ``command``, ``date`` (strings).
    params : mapping method name -> parameter object
        Written with :func:`flatten`, floats with ``repr`` (exact round trip).
    training_mean_rmse_deg : mapping method name -> float, optional
        Each method's score on the training data.
    comment : str, default ""
        Lines put at the top of the file as TOML comments.

    Returns
    -------
    str

    Examples
    --------
    >>> from gaitwatch_lib.orientation.params import InertialParams, params_file_text
    >>> src = dict(study="legs", training_data="seed 1", command="gaitwatch tune legs", date="2026-12-17")
    >>> print(params_file_text(src, {"inertial": InertialParams(0.1 + 0.2)}).splitlines()[-1])
    tau_s = 0.30000000000000004
    """
    missing = [k for k in SOURCE_KEYS if k not in source]
    if missing:
        raise ValueError(f"source lacks {missing}; it must give {list(SOURCE_KEYS)}")
    lines = [line.rstrip() for line in toml_comment_lines(comment)]
    lines += ([""] if lines else []) + ["[source]"]
    lines += [f"{k} = {_toml_value(str(source[k]))}" for k in SOURCE_KEYS]
    if training_mean_rmse_deg:
        lines += ["", "[training_mean_rmse_deg]"]
        lines += [f"{name} = {_toml_value(v)}" for name, v in training_mean_rmse_deg.items()]
    for name, p in params.items():
        lines += ["", f"[params.{name}]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in flatten(p).items()]
    return "\n".join(lines) + "\n"


def write_params_file(path, text: str, overwrite: bool = False) -> Path:
    """Write :func:`params_file_text` output atomically; an existing file only with ``overwrite``.

    Raises
    ------
    FileExistsError
        ``path`` exists and ``overwrite`` is false.
    """
    return write_text_atomic(path, text, overwrite=overwrite)
