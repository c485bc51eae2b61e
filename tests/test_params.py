"""Every parameter class of the method registry: checked when made, and holding the checked values.

One convention for all (:mod:`gaitwatch_lib.orientation.params`): a frozen
dataclass whose ``__post_init__`` refuses a bad value with a ``ValueError``
naming the class and field, and stores the value the check returned, so an
int or a NumPy scalar becomes a float when the object is made.
"""

import dataclasses
import typing

import numpy as np
import pytest

from gaitwatch_lib.orientation.leg_pitch import FROZEN_PARAMS
from gaitwatch_lib.orientation.methods import REGISTRY
from gaitwatch_lib.orientation.params import LeverSmootherParams, VqfParams, field_names, flatten, rebuild
from gaitwatch_lib.orientation.pitch.kalman import DEFAULT_GATED, KalmanParams
from gaitwatch_lib.orientation.pitch.lab import LAB_GATED
from gaitwatch_lib.orientation.quaternion.madgwick import GradientDescentParams

#: One valid object of every parameter class a registered method takes (and of the nested and
#: observation-only ones), by class.
EXAMPLES = {type(p): p for p in (
    *FROZEN_PARAMS.values(), DEFAULT_GATED, LAB_GATED, VqfParams(3.0, 1.6),
    LeverSmootherParams(KalmanParams(), 0.02, 0.3, 1.6, 5.0), KalmanParams(), GradientDescentParams(),
    *(m.params_class() for family in REGISTRY.values() for m in family.values()
      if m.params_class is not None and all(f.default is not dataclasses.MISSING
                                            for f in dataclasses.fields(m.params_class))))}
CLASSES = sorted(EXAMPLES, key=lambda c: c.__name__)


def _float_fields(cls):
    """The flat fields of ``cls`` declared as float (or float | None), by (owner class, name)."""
    out = {}
    for f in dataclasses.fields(cls):
        hint = typing.get_type_hints(cls)[f.name]
        if dataclasses.is_dataclass(hint):
            out.update(_float_fields(hint))
        elif hint is float or set(typing.get_args(hint)) == {float, type(None)}:
            out[f.name] = cls
    return out


def test_every_registered_class_has_an_example():
    registered = {m.params_class for family in REGISTRY.values() for m in family.values()} - {None}
    assert registered <= set(EXAMPLES), registered - set(EXAMPLES)


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_numbers_are_stored_as_floats(cls):
    flat = flatten(EXAMPLES[cls])
    floats = _float_fields(cls)
    assert floats, cls
    # ints where the value is integral, NumPy scalars elsewhere: the object holds plain floats
    given = {k: (int(v) if float(v).is_integer() else np.float64(v)) if k in floats and v is not None else v
             for k, v in flat.items()}
    p = rebuild(cls, given)
    back = flatten(p)
    for name in floats:
        if flat[name] is not None:
            assert type(back[name]) is float and back[name] == flat[name], (cls.__name__, name, back[name])
    assert p == EXAMPLES[cls]


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
@pytest.mark.parametrize("bad", [np.nan, "1.0", True], ids=["nan", "string", "bool"])
def test_bad_values_are_refused_when_the_object_is_made(cls, bad):
    flat = flatten(EXAMPLES[cls])
    for name, owner in _float_fields(cls).items():
        with pytest.raises(ValueError, match=rf"{owner.__name__}\.{name} must be"):
            rebuild(cls, {**flat, name: bad})


def test_field_names_cover_the_flat_view():
    for cls in CLASSES:
        assert tuple(flatten(EXAMPLES[cls])) == field_names(cls)
