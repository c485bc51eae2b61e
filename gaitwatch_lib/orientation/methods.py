"""The registry of orientation methods: for each, its name, function, parameter class and inputs.

Every estimator the project runs by name is one :class:`Method` here, in one
of three families by what it needs:

- :data:`LEG` (``needs="leg"``): a GaitWatch leg unit, ``f(gyro_y_dps (n,),
  acc_xz_g (n, 2), fs_hz, saturated=None, *, params) -> pitch_deg (n,)``
  (:mod:`gaitwatch_lib.orientation.leg_estimators`; by name through
  :func:`gaitwatch_lib.orientation.leg_pitch.leg_pitch`);
- :data:`RIG` (``needs="rig"``): a one-axis pitch rig, ``f(signals:
  RigSignals, params) -> rig_angle_deg (n,)`` (:mod:`gaitwatch_lib.orientation.rig_pitch`;
  the Wagyromag benchmark);
- :data:`TRIAXIAL` (``needs="triaxial"``): a triaxial unit (the trunk box, a
  foot, BROAD), ``f(gyro_rps (n, 3), acc_g (n, 3), fs_hz) -> q (n, 4)``
  body -> navigation, z down (:mod:`gaitwatch_lib.conventions`): the
  quaternion filters of :mod:`gaitwatch_lib.orientation.quaternion`, then vqf.

A method with parameters takes ONE parameter object of its ``params_class``
(:mod:`gaitwatch_lib.orientation.params` says where each class is defined). What the tuning
(:mod:`gaitwatch_lib.tuning`) may change is stated here too: ``tuned`` (the
fields searched, in the search's coordinate order), ``linear`` (those searched
linearly rather than in log space: they may be negative) and ``bounds``
(physical limits of the search). The same name in two families is the same
estimator on other inputs (``kf`` on a leg unit and on the rig).

Examples
--------
>>> from gaitwatch_lib.orientation.methods import LEG, method, names
>>> names(LEG)[:4]
('acc', 'gyro', 'lab-kf', 'kf')
>>> m = method("smoother", LEG)
>>> m.params_class.__name__, m.tuned[0]
('SmootherParams', 'bias_walk_dps_per_s')
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Callable, Mapping

from gaitwatch_lib import _checks
from gaitwatch_lib.orientation import leg_estimators as leg
from gaitwatch_lib.orientation import rig_pitch as rig
from gaitwatch_lib.orientation.params import (InertialParams, LeverSmootherParams, SmootherParams, VqfParams,
    field_names, read_params_file)
from gaitwatch_lib.orientation.peers import vqf_orientation
from gaitwatch_lib.orientation.pitch.kalman import GatedKalmanParams, KalmanParams
from gaitwatch_lib.orientation.pitch.lab import LabGatedKalmanParams, LabKalmanParams
from gaitwatch_lib.orientation.quaternion.mekf import MekfParams
from gaitwatch_lib.orientation.quaternion.registry import QUATERNION_FILTERS

#: The three families of inputs.
LEG, RIG, TRIAXIAL = "leg", "rig", "triaxial"


@dataclass(frozen=True)
class Method:
    """One registered estimator.

    Attributes
    ----------
    name : str
        Its name (what the benchmarks print and the reports' tables show).
    needs : {"leg", "rig", "triaxial"}
        Its inputs (see the module docstring).
    function : callable
        The estimator.
    params_class : type or None
        Class of its ONE parameter object; None: it has no parameters.
    tuned : tuple of str, default ()
        Flat fields (:func:`~gaitwatch_lib.orientation.params.field_names`)
        the tuning searches, in the search's coordinate order; the others
        keep the values they start with.
    linear : tuple of str, default ()
        Those of ``tuned`` searched linearly (the rest in log space: positive).
    bounds : mapping field -> (low, high), default {}
        Physical bounds of the search (outside: no score).
    family : str, default ""
        What it is built on (``"2-state"``, ``"quaternion"``, ``"vqf"``, ...).
    summary : str, default ""
        One line on what it is.

    Raises
    ------
    ValueError
        An unknown ``needs``, or ``tuned``/``linear``/``bounds`` naming a
        field its class does not have.
    """

    name: str
    needs: str
    function: Callable
    params_class: type | None = None
    tuned: tuple = ()
    linear: tuple = ()
    bounds: Mapping = field(default_factory=dict)
    family: str = ""
    summary: str = ""

    def __post_init__(self):
        if self.needs not in (LEG, RIG, TRIAXIAL):
            raise ValueError(f"Method {self.name!r}: needs must be one of {LEG!r}, {RIG!r}, {TRIAXIAL!r}, "
                             f"got {self.needs!r}")
        known = field_names(self.params_class) if self.params_class is not None else ()
        for what, names_ in (("tuned", self.tuned), ("linear", self.linear), ("bounds", tuple(self.bounds))):
            bad = [k for k in names_ if k not in known]
            if bad:
                raise ValueError(f"Method {self.name!r}: {what} names {bad}, not fields of "
                                 f"{getattr(self.params_class, '__name__', None)} ({list(known)})")
        object.__setattr__(self, "bounds", MappingProxyType(dict(self.bounds)))

    def check_params(self, params):
        """``params`` itself if this method takes it; ValueError naming the method otherwise."""
        if self.params_class is None:
            if params is not None:
                raise ValueError(f"method {self.name!r} has no parameters; got params={params!r}")
            return None
        return _checks.instance(f"params of {self.name!r}", params, self.params_class)


# Physical bounds of the leg search: a filter that trusts the accelerometer less than this is a
# gyro integrator in disguise, which only looks good on short trials.
_LEG_BOUNDS = {"bias_walk_dps_per_s": (1e-4, 1.0), "acc_noise_deg": (0.5, 60.0), "calm_acc_noise_deg": (0.5, 60.0),
               "intense_acc_noise_deg": (0.5, 180.0), "norm_gain_deg_per_g": (0.0, 200.0),
               "rate_gain_deg_per_dps": (0.0, 1.0), "tau_s": (0.3, 30.0),
               # the MEKF's accelerometer noise density on a leg unit: the sensor's own (about 1.5e-4 g/rtHz)
               # up to what its soft-tissue wobble and missing Y axis make of it
               "acc_noise_g_rthz": (5e-5, 1e-2)}
# The 2-state filters' results depend only on the ratios of their noises: the gyro noise is held
# at its physical value and never tuned.


def _bounds(*names_):
    return {k: _LEG_BOUNDS[k] for k in names_}


_LEG_METHODS = (
    Method("acc", LEG, leg.pitch_acc, family="accelerometer",
           summary="accelerometer only, eq. 4.3 (atan2(-a_x, a_z))"),
    Method("gyro", LEG, leg.pitch_gyro, family="integration",
           summary="trapezoidal integration of the rate, eq. 4.1, from the accelerometer angle of the first 0.1 s"),
    Method("lab-kf", LEG, leg.pitch_lab_kf, LabKalmanParams, family="2-state",
           summary="the lab's fixed 2-state KF (alpha 1000, beta 0.001)"),
    Method("kf", LEG, leg.pitch_kf, KalmanParams, ("bias_walk_dps_per_s", "acc_noise_deg"),
           bounds=_bounds("bias_walk_dps_per_s", "acc_noise_deg"), family="2-state",
           summary="the manual's 2-state KF, physical noise, bias started from the initial quiet standing"),
    Method("gated-kf", LEG, leg.pitch_gated_kf, GatedKalmanParams,
           ("bias_walk_dps_per_s", "calm_acc_noise_deg", "intense_acc_noise_deg"),
           bounds=_bounds("bias_walk_dps_per_s", "calm_acc_noise_deg", "intense_acc_noise_deg"), family="2-state",
           summary="the KF with calm/intense accelerometer noise switched by the FSD intensity detector"),
    Method("smoother", LEG, leg.pitch_smoother, SmootherParams,
           ("bias_walk_dps_per_s", "acc_noise_deg", "norm_gain_deg_per_g", "rate_gain_deg_per_dps"),
           bounds=_bounds("bias_walk_dps_per_s", "acc_noise_deg", "norm_gain_deg_per_g", "rate_gain_deg_per_dps"),
           family="2-state",
           summary="offline RTS smoother, observation noise growing with | |a| - 1 g | and the rate"),
    Method("inertial", LEG, leg.pitch_inertial, InertialParams, ("tau_s",), bounds=_bounds("tau_s"),
           family="integration",
           summary="offline: gyro integration corrected by the accelerometer low-passed in the navigation frame"),
    Method("mekf", LEG, leg.pitch_mekf, MekfParams, ("acc_noise_g_rthz",), bounds=_bounds("acc_noise_g_rthz"),
           family="quaternion",
           summary="the project's quaternion MEKF (offline) on the unit's axes, the missing ones zero"),
    Method("vqf", LEG, leg.pitch_vqf, family="vqf", summary="vqf offline (peer), same inputs"),
)

_LEVER = ("acc_noise_deg", "bias_walk_dps_per_s", "lever_x_m", "lever_z_m")
_RIG_METHODS = (
    Method("acc-only", RIG, rig.rig_acc, family="accelerometer", summary="the accelerometer's rig angle"),
    Method("gyro-integration", RIG, rig.rig_gyro, family="integration",
           summary="trapezoid integration from the first accelerometer angle"),
    Method("kf", RIG, rig.rig_kf, KalmanParams, ("acc_noise_deg", "bias_walk_dps_per_s"), family="2-state",
           summary="the 2-state KF of manual section 4.1.3"),
    Method("gated-kf", RIG, rig.rig_gated_kf, GatedKalmanParams,
           ("calm_acc_noise_deg", "intense_acc_noise_deg", "bias_walk_dps_per_s"), family="2-state",
           summary="the KF, its accelerometer noise switched by the rig's intensity mask"),
    Method("smoother", RIG, rig.rig_smoother, KalmanParams, ("acc_noise_deg", "bias_walk_dps_per_s"),
           family="2-state", summary="the offline RTS smoother over the KF"),
    Method("lever-rts-smoother", RIG, rig.rig_lever_smoother, LeverSmootherParams,
           _LEVER + ("acc_mount_offset_deg",), linear=("lever_x_m", "lever_z_m", "acc_mount_offset_deg"),
           family="2-state", summary="the smoother on the lever-compensated accelerometer, plus the mount angle"),
    Method("lever-rts-smoother-no-mount", RIG, rig.rig_lever_smoother, LeverSmootherParams, _LEVER,
           linear=("lever_x_m", "lever_z_m"), family="2-state",
           summary="the same without the mount angle (held at 0)"),
    Method("vqf-offline-6d", RIG, rig.rig_vqf, VqfParams, ("tau_acc_s",), family="vqf",
           summary="vqf offline (6D), tauAcc tuned"),
    Method("vqf-offline-6d-mount", RIG, rig.rig_vqf, VqfParams, ("tau_acc_s", "acc_mount_offset_deg"),
           linear=("acc_mount_offset_deg",), family="vqf", summary="vqf with the same mount angle as ours"),
    Method("lab-kf", RIG, rig.rig_lab_kf, LabKalmanParams, ("alpha", "beta"), family="2-state",
           summary="the lab's KF, (alpha, beta)"),
    Method("lab-gated-kf", RIG, rig.rig_lab_gated_kf, LabGatedKalmanParams,
           ("alpha_calm", "beta_calm", "alpha_intense", "beta_intense"), family="2-state",
           summary="the lab's gated KF, two (alpha, beta) switched by the intensity mask"),
)


def _vqf(offline):
    def f(gyro_rps, acc_g, fs_hz):
        return vqf_orientation(gyro_rps, acc_g, fs_hz, offline=offline)
    f.__name__ = f"vqf_{'offline' if offline else 'online'}_6d"
    f.__doc__ = f"vqf {'offline' if offline else 'online'} (6D) with its default parameters, project convention."
    return f


_TRIAXIAL_METHODS = tuple(
    Method(name, TRIAXIAL, qf, qf.params_class, family="quaternion",
           summary=f"the project's {name} filter (called without params: its class's defaults)")
    for name, qf in QUATERNION_FILTERS.items()) + (
    Method("vqf-offline-6d", TRIAXIAL, _vqf(True), family="vqf", summary="vqf offline (peer), default parameters"),
    Method("vqf-online-6d", TRIAXIAL, _vqf(False), family="vqf", summary="vqf causal (peer), default parameters"),
)

#: The registry: family -> method name -> :class:`Method`, in the order the benchmarks print them.
REGISTRY = MappingProxyType({needs: MappingProxyType({m.name: m for m in ms}) for needs, ms in (
    (LEG, _LEG_METHODS), (RIG, _RIG_METHODS), (TRIAXIAL, _TRIAXIAL_METHODS))})


def names(needs: str) -> tuple[str, ...]:
    """The method names of a family, in registry order."""
    if needs not in REGISTRY:
        raise ValueError(f"needs must be one of {sorted(REGISTRY)}, got {needs!r}")
    return tuple(REGISTRY[needs])


def method(name: str, needs: str) -> Method:
    """The :class:`Method` ``name`` of family ``needs``.

    Raises
    ------
    KeyError
        An unknown name (listing the family's names).
    """
    family = REGISTRY[needs] if needs in REGISTRY else {}
    if name not in family:
        raise KeyError(f"unknown method {name!r} for needs={needs!r}; known: {sorted(family)}")
    return family[name]


def tuned_methods(needs: str) -> tuple[str, ...]:
    """The names of a family's methods that have fields to tune, in registry order."""
    return tuple(n for n, m in REGISTRY[needs].items() if m.tuned)


def load_params(path, needs: str, methods) -> dict:
    """The tuned parameters of ``methods`` (family ``needs``) from a file of tuned parameters.

    Parameters
    ----------
    path : str or Path
        A file of ``gaitwatch_lib/params/`` (format:
        :mod:`gaitwatch_lib.orientation.params`).
    needs : str
        The family (:data:`LEG`, :data:`RIG`).
    methods : iterable of str
        The methods the file must hold, no more, no fewer.

    Returns
    -------
    ParamsFile
        ``.params``: method name -> object of its registered class.

    Raises
    ------
    FileNotFoundError, FileFormatError
        As :func:`~gaitwatch_lib.orientation.params.read_params_file` (naming the file and key).
    """
    return read_params_file(path, {name: method(name, needs).params_class for name in methods})
