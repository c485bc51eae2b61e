"""The quaternion filters by name, with their parameter classes and readable references.

:data:`QUATERNION_FILTERS` maps each method name to a :class:`QuaternionFilter`,
called as ``f(gyro_rps (n, 3), acc_g (n, 3) gravity-positive g, fs_hz, saturated=None,
params=None) -> q (n, 4)`` (default parameters when ``params`` is None), used by
the benchmarks, the trunk orientation and the contract tests;
:data:`QUATERNION_FILTER_REFERENCES` holds the same filters' readable
references under the same names.

Examples
--------
>>> f = QUATERNION_FILTERS["madgwick"]
>>> f.params_class.__name__
'MadgwickParams'
>>> sorted(QUATERNION_FILTERS) == sorted(QUATERNION_FILTER_REFERENCES)
True
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from gaitwatch_lib import _checks
from gaitwatch_lib.orientation.quaternion.gyro import GyroIntegrationParams, gyro_integration_orientation
from gaitwatch_lib.orientation.quaternion.gyro_reference import gyro_integration_orientation_reference
from gaitwatch_lib.orientation.quaternion.madgwick import MadgwickParams, madgwick_orientation
from gaitwatch_lib.orientation.quaternion.madgwick_reference import madgwick_orientation_reference
from gaitwatch_lib.orientation.quaternion.mekf import MekfParams, mekf_orientation
from gaitwatch_lib.orientation.quaternion.mekf_reference import mekf_orientation_reference
from gaitwatch_lib.orientation.quaternion.qekf import QuaternionEkfParams, quaternion_ekf
from gaitwatch_lib.orientation.quaternion.qekf_reference import quaternion_ekf_reference

__all__ = ["QuaternionFilter", "QUATERNION_FILTERS", "QUATERNION_FILTER_REFERENCES"]


@dataclass(frozen=True)
class QuaternionFilter:
    """One registered 6D filter: its function, its parameter class and fixed options.

    Attributes
    ----------
    function : callable
        ``function(gyro_rps, acc_g, fs_hz, saturated=..., params=..., **options) -> q (n, 4)``.
    params_class : type
        The frozen dataclass of its parameters (e.g. :class:`MadgwickParams`).
    options : dict, default {}
        Keyword arguments always passed (``{"offline": True}`` for ``"mekf-offline"``).
    """

    function: Callable
    params_class: type
    options: dict = field(default_factory=dict)

    def __call__(self, gyro_rps, acc_g, fs_hz, saturated=None, params=None):
        """Quaternions (n, 4) body -> navigation; ``params`` None: ``params_class()``.

        Raises ValueError (:func:`gaitwatch_lib._checks.instance`) if ``params``
        is not a ``params_class``.
        """
        if params is None:
            params = self.params_class()
        else:
            _checks.instance("params", params, self.params_class)
        return self.function(gyro_rps, acc_g, fs_hz, saturated=saturated, params=params, **self.options)


def _registry(gyro, madgwick, qekf, mekf):
    return {
        "gyro-integration": QuaternionFilter(gyro, GyroIntegrationParams),
        "madgwick": QuaternionFilter(madgwick, MadgwickParams),
        "quaternion-ekf": QuaternionFilter(qekf, QuaternionEkfParams),
        "mekf": QuaternionFilter(mekf, MekfParams, {"offline": False}),
        "mekf-offline": QuaternionFilter(mekf, MekfParams, {"offline": True}),
    }


#: Method name -> :class:`QuaternionFilter`, every quaternion filter of the package (numba kernels).
QUATERNION_FILTERS = _registry(gyro_integration_orientation, madgwick_orientation, quaternion_ekf,
                               mekf_orientation)
#: The same names -> the readable references (plain NumPy, slow: for short recordings).
QUATERNION_FILTER_REFERENCES = _registry(gyro_integration_orientation_reference,
                                         madgwick_orientation_reference, quaternion_ekf_reference,
                                         mekf_orientation_reference)
