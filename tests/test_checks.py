"""The argument checks of gaitwatch_lib._checks: what each accepts, what it refuses, and that the message names
the argument, the value (or shape) received and what is allowed."""

import re
from dataclasses import dataclass

import numpy as np
import pytest

from gaitwatch_lib import _checks

#: (check, what its message says is allowed)
NUMBER_CHECKS = [
    (_checks.positive, "a finite positive number"),
    (_checks.nonnegative, "a finite number >= 0"),
    (_checks.finite, "a finite number"),
    (_checks.sampling_rate, "a positive finite sampling rate in Hz"),
]


def _message(name, what, value):
    return rf"^{re.escape(name)} must be {re.escape(what)}, got {re.escape(repr(value))}$"


# --------------------------------------------------------------------------
# numbers
# --------------------------------------------------------------------------

@pytest.mark.parametrize("check", [c for c, _ in NUMBER_CHECKS])
@pytest.mark.parametrize("value", [2, 2.5, np.float32(0.5), np.int64(7), np.array(3.0)])
def test_number_checks_accept_positive_numbers_and_return_a_float(check, value):
    v = check("x_s", value)
    assert type(v) is float and v == float(value)


@pytest.mark.parametrize("check, what", NUMBER_CHECKS)
@pytest.mark.parametrize("value", ["2.0", b"2.0", True, False, np.True_, None, [1.0], "abc"])
def test_number_checks_refuse_strings_booleans_and_non_numbers(check, what, value):
    with pytest.raises(ValueError, match=_message("fs_hz", what, value)):
        check("fs_hz", value)


def test_positive_refuses_zero_negative_and_non_finite():
    for value in (0.0, -1.0, float("inf"), float("nan")):
        with pytest.raises(ValueError, match=_message("window_s", "a finite positive number", value)):
            _checks.positive("window_s", value)


def test_nonnegative_accepts_zero_and_refuses_negative_and_non_finite():
    assert _checks.nonnegative("max_gap_s", 0) == 0.0
    for value in (-1e-12, float("inf"), float("nan")):
        with pytest.raises(ValueError, match=_message("max_gap_s", "a finite number >= 0", value)):
            _checks.nonnegative("max_gap_s", value)


def test_finite_accepts_any_finite_sign_and_refuses_inf_and_nan():
    assert _checks.finite("initial_deg", -3) == -3.0
    assert _checks.finite("initial_deg", 0.0) == 0.0
    for value in (float("inf"), -float("inf"), float("nan")):
        with pytest.raises(ValueError, match=rf"^initial_deg must be finite, got {value!r}$"):
            _checks.finite("initial_deg", value)


def test_sampling_rate_takes_the_name_first_like_every_check():
    assert _checks.sampling_rate("rate_hz", 100) == 100.0
    for value in (0.0, -200.0, float("inf"), float("nan")):
        with pytest.raises(ValueError, match=_message("rate_hz", "a positive finite sampling rate in Hz", value)):
            _checks.sampling_rate("rate_hz", value)
    with pytest.raises(ValueError, match=r"^200 must be"):
        _checks.sampling_rate(200, "fs_hz")  # the old (value, name) order is refused, not silently accepted


def test_integer_accepts_whole_numbers_within_the_bounds():
    assert _checks.integer("step", 3) == 3
    assert _checks.integer("step", np.int64(3), minimum=1) == 3
    assert _checks.integer("step", 3.0, minimum=1) == 3
    assert type(_checks.integer("step", np.float64(4.0))) is int
    assert _checks.integer("frame_samples", 2, 2, 512) == 2
    assert _checks.integer("frame_samples", 512, 2, 512) == 512
    assert _checks.integer("offset", -5, maximum=0) == -5


@pytest.mark.parametrize("value, minimum, maximum, what", [
    (0, 1, None, "an integer >= 1"),
    (1.5, 1, None, "an integer >= 1"),
    (True, 1, None, "an integer >= 1"),
    (np.True_, None, None, "an integer"),
    ("3", None, None, "an integer"),
    (b"3", None, None, "an integer"),
    (None, None, None, "an integer"),
    (float("nan"), None, None, "an integer"),
    (float("inf"), None, None, "an integer"),
    (1, 2, 512, "an integer in 2 ... 512"),
    (513, 2, 512, "an integer in 2 ... 512"),
    (1, None, 0, "an integer <= 0"),
])
def test_integer_refuses_fractions_strings_booleans_and_out_of_range(value, minimum, maximum, what):
    with pytest.raises(ValueError, match=_message("step", what, value)):
        _checks.integer("step", value, minimum, maximum)


def test_nonnegative_per_axis_repeats_one_value_or_takes_one_per_axis():
    out = _checks.nonnegative_per_axis("tolerance", 30, 3)
    assert out.dtype == np.float64 and out.shape == (3,) and out.flags.writeable
    np.testing.assert_array_equal(out, [30.0, 30.0, 30.0])
    np.testing.assert_array_equal(_checks.nonnegative_per_axis("tolerance", [1, 0, 2.5], 3), [1.0, 0.0, 2.5])
    np.testing.assert_array_equal(_checks.nonnegative_per_axis("tolerance", np.array([4.0]), 2), [4.0, 4.0])
    x = np.array([1.0, 2.0])
    out = _checks.nonnegative_per_axis("tolerance", x, 2)
    out[0] = 9.0
    assert x[0] == 1.0  # a copy: the caller's array is not aliased


@pytest.mark.parametrize("value", [-1.0, [1.0, -1.0, 0.0], [1.0, np.nan, 1.0], np.inf, [1.0, 2.0], [[1.0, 1.0, 1.0]],
                                   "30", True, [True, False, True], None])
def test_nonnegative_per_axis_refuses_negative_non_finite_wrong_length_and_non_numbers(value):
    what = re.escape("finite values >= 0 (one, or one per axis: 3)")
    with pytest.raises(ValueError, match=rf"^tolerance must be {what}, got "):
        _checks.nonnegative_per_axis("tolerance", value, 3)


# --------------------------------------------------------------------------
# arrays
# --------------------------------------------------------------------------

def test_array_1d_accepts_a_vector_as_contiguous_float64():
    a = _checks.array_1d("rate_dps", [1, 2, 3])
    assert a.dtype == np.float64 and a.shape == (3,) and a.flags.c_contiguous
    strided = np.arange(10.0)[::2]
    assert _checks.array_1d("rate_dps", strided, min_samples=5).flags.c_contiguous
    with pytest.raises(ValueError, match=r"^rate_dps must be one-dimensional \(n,\), got shape \(2, 2\)$"):
        _checks.array_1d("rate_dps", np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"^rate_dps has 3 sample\(s\); at least 4 are needed$"):
        _checks.array_1d("rate_dps", [1, 2, 3], min_samples=4)


def test_array_nm_takes_one_or_more_columns():
    a = _checks.array_nm("signal", [1.0, 2.0, 3.0])
    assert a.shape == (3, 1) and a.dtype == np.float64 and a.flags.c_contiguous
    b = _checks.array_nm("signal", np.asfortranarray(np.ones((4, 5))), min_samples=4)
    assert b.shape == (4, 5) and b.flags.c_contiguous
    with pytest.raises(ValueError, match=r"^signal must have shape \(n,\) or \(n, m\), got shape \(\)$"):
        _checks.array_nm("signal", 1.0)
    with pytest.raises(ValueError, match=r"^signal must have shape \(n,\) or \(n, m\), got shape \(1, 2, 3\)$"):
        _checks.array_nm("signal", np.zeros((1, 2, 3)))
    with pytest.raises(ValueError, match=r"^signal has 0 sample\(s\); at least 1 are needed$"):
        _checks.array_nm("signal", np.zeros((0, 3)), min_samples=1)


def test_array_nk_and_n3_fix_the_number_of_columns():
    assert _checks.array_nk("acc_xz_g", np.zeros((5, 2)), 2).shape == (5, 2)
    assert _checks.array_n3("gyro_rps", [[0, 0, 1]]).dtype == np.float64
    with pytest.raises(ValueError, match=r"^acc_xz_g must have shape \(n, 2\) \(columns x, z\), got shape \(5, 3\)$"):
        _checks.array_nk("acc_xz_g", np.zeros((5, 3)), 2, "x, z")
    with pytest.raises(ValueError, match=r"^gyro_rps must have shape \(n, 3\), got shape \(3,\)$"):
        _checks.array_n3("gyro_rps", [0.0, 0.0, 1.0])


def test_array_shape_wants_exactly_the_shape():
    k = _checks.array_shape("rigid_body", np.zeros((4, 3, 3), dtype=np.float32), (4, 3, 3))
    assert k.shape == (4, 3, 3) and k.dtype == np.float64 and k.flags.c_contiguous
    with pytest.raises(ValueError, match=r"^rigid_body must have shape \(4, 3, 3\), got shape \(3, 3, 3\)$"):
        _checks.array_shape("rigid_body", np.zeros((3, 3, 3)), (4, 3, 3))
    with pytest.raises(ValueError, match=r"^rigid_body must have shape \(4, 3, 3\), got shape \(4, 9\)$"):
        _checks.array_shape("rigid_body", np.zeros((4, 9)), [4, 3, 3])


def test_arrays_of_text_are_refused_by_the_conversion():
    with pytest.raises(ValueError):
        _checks.array_1d("rate_dps", ["a", "b"])


def test_same_length_names_every_array():
    assert _checks.same_length(gyro_rps=np.zeros((4, 3)), acc_g=np.zeros((4, 3)), mag=None) == 4
    assert _checks.same_length() == 0
    with pytest.raises(ValueError, match=r"^lengths must match: gyro_rps has 4, acc_g has 3 samples$"):
        _checks.same_length(gyro_rps=np.zeros((4, 3)), acc_g=np.zeros((3, 3)))


def test_bool_mask_wants_a_boolean_array_of_the_shape():
    m = _checks.bool_mask("intense", [True, False], (2,))
    assert m.dtype == np.bool_ and m.shape == (2,)
    with pytest.raises(ValueError, match=r"^intense must be a boolean array, got dtype int64$"):
        _checks.bool_mask("intense", np.array([1, 0], dtype=np.int64), (2,))
    with pytest.raises(ValueError, match=r"^intense must have shape \(3,\), got \(2,\)$"):
        _checks.bool_mask("intense", [True, False], (3,))


@dataclass(frozen=True)
class _Params:
    gain: float = 1.0


def test_instance_returns_the_value_or_names_the_class_wanted():
    p = _Params()
    assert _checks.instance("params", p, _Params) is p
    with pytest.raises(ValueError, match=r"^params must be a _Params, got dict \{'gain': 1\.0\}$"):
        _checks.instance("params", {"gain": 1.0}, _Params)


def test_min_samples_counts_rows():
    x = np.zeros((5, 3))
    assert _checks.min_samples("gyro_rps", x, 5) is x
    with pytest.raises(ValueError, match=r"^gyro_rps has 5 sample\(s\); at least 6 are needed$"):
        _checks.min_samples("gyro_rps", x, 6)
