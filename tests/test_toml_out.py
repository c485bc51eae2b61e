"""The one TOML string escaper (gaitwatch_lib.io.toml_out) and the three writers that use it."""

from __future__ import annotations

import tomllib
from dataclasses import replace

import pytest

from gaitwatch_lib.device.profile import ChannelSpec, LinearCal, default_profile, load_profile, profile_to_toml, \
    write_profile
from gaitwatch_lib.io.toml_out import toml_comment_lines, toml_key, toml_string
from gaitwatch_lib.orientation.params import InertialParams, params_file_text
from gaitwatch_lib.paths import default_study_manifest
from gaitwatch_lib.study_manifest import Study, Subject, Trial, load_study, study_to_toml, write_study

#: Strings no hand-made writer used to survive: every control character, quote, backslash, non-ASCII, emoji.
HOSTILE = [
    "line 1\nline 2", "tab\there", 'a "quoted" name', "back\\slash", "trailing \\", "NUL\x00byte",
    "DEL\x7fchar", "bell\x07", "esc\x1b[0m", "cr\r\nlf", "form\ffeed", "back\bspace", "vt\x0bunit-sep\x1f",
    "Knöchel_äußen", "ñandú", "膝", "emoji 🦶🏽", '\\"', '"""', "'''", "\\u0041", "#not a comment", "",
    "".join(chr(c) for c in range(0x20)) + "\x7f",
]
BASIC = ["S01", "left_shank", "GaitWatch (LMU Munich), manual calibration", "gaitwatch_lib.simulate 1",
         "a/b/c.mat", "Knöchel", "🦶"]


@pytest.mark.parametrize("s", HOSTILE + BASIC)
def test_round_trip_through_tomllib(s):
    text = f"v = {toml_string(s)}\n"
    assert tomllib.loads(text)["v"] == s
    assert "\n" not in text[:-1]  # one line: nothing escapes from the string
    assert all(c == "\t" or not (ord(c) < 0x20 or ord(c) == 0x7F) for c in text[:-1])
    # and as a key, and inside an inline table and an array
    assert tomllib.loads(f"{toml_key(s)} = 1\n") == {s: 1}
    assert tomllib.loads(f"t = {{ a = {toml_string(s)} }}\nl = [{toml_string(s)}, {toml_string(s)}]\n") == \
        {"t": {"a": s}, "l": [s, s]}


def test_escapes_are_the_toml_ones():
    assert toml_string('a"b\\c') == '"a\\"b\\\\c"'
    assert toml_string("\b\t\n\f\r") == '"\\b\\t\\n\\f\\r"'
    assert toml_string("\x00\x1f\x7f") == '"\\u0000\\u001F\\u007F"'
    assert toml_string("é🦶") == '"é🦶"'  # written as UTF-8, not escaped


@pytest.mark.parametrize("s", BASIC)
def test_ordinary_strings_are_only_quoted(s):
    # what the writers produced before the escaper: the files they write today stay byte-identical
    assert toml_string(s) == '"' + s + '"'


def test_refuses_what_no_toml_file_can_hold():
    with pytest.raises(ValueError, match="lone surrogate U\\+D800"):
        toml_string("x\ud800")
    with pytest.raises(ValueError, match="must be a str"):
        toml_string(5)


def test_keys_and_comments():
    assert [toml_key(k) for k in ("x", "left_shank", "trunk-2")] == ["x", "left_shank", "trunk-2"]
    assert toml_key("left shank") == '"left shank"' and toml_key("a.b") == '"a.b"'
    lines = toml_comment_lines("written by\ngaitwatch calibrate gyro a\x00b\x7f.mat\twith a tab")
    assert lines == ["# written by", "# gaitwatch calibrate gyro a\\u0000b\\u007F.mat\twith a tab"]
    assert tomllib.loads("\n".join(lines) + "\nx = 1\n") == {"x": 1}


@pytest.mark.parametrize("s", [s for s in HOSTILE if s])  # an empty unit name is no unit
def test_profile_writer_round_trips_hostile_names(s, tmp_path):
    p = default_profile()
    chans = tuple(replace(c, unit=s) if c.unit == "left_shank" else c for c in p.channels)
    acc = {(s if u == "left_shank" else u): dict(a) for u, a in p.acc.items()}
    gyro = {(s if u == "left_shank" else u): dict(a) for u, a in p.gyro.items()}
    q = replace(p, name=s, source=s, channels=chans, acc=acc, gyro=gyro, path=None)
    path = write_profile(q, tmp_path / "p.toml", comment=f"made by a test: {s}")
    back = load_profile(path)
    assert back.name == s and back.source == s
    assert back.gyro[s]["y"] == p.gyro["left_shank"]["y"]
    assert ChannelSpec(7, s, "gyro", "y", -1) in back.channels


@pytest.mark.parametrize("s", [s for s in HOSTILE if s])  # an empty id is no id
def test_study_writer_round_trips_hostile_names(s, tmp_path):
    for name in ("gw.mat", "q.mat"):
        (tmp_path / name).write_bytes(b"x")
    study = Study(name=s, root=tmp_path.resolve(), device_profile="default", description=s,
                  subjects=(Subject(s, notes=s),),
                  trials=(Trial(s, s, "normal_gait", tmp_path / "gw.mat", tmp_path / "q.mat", notes=s),))
    write_study(study, tmp_path / "study.toml")
    back = load_study(tmp_path / "study.toml")
    assert back.name == s and back.description == s
    assert back.subjects[0].id == s and back.trials[0].id == s and back.trials[0].notes == s


@pytest.mark.parametrize("s", HOSTILE)
def test_parameter_file_writer_round_trips_hostile_sources(s):
    src = dict(study=s, training_data=s, command=s, date="2026-12-17")
    text = params_file_text(src, {"inertial": InertialParams(0.5)})
    assert tomllib.loads(text)["source"] == src


def test_files_written_today_are_unchanged(tmp_path):
    """The committed study manifest, written again, is byte-identical; a written profile reads back equal."""
    manifest = default_study_manifest()
    study = load_study(manifest)
    assert study_to_toml(study, manifest.parent) == manifest.read_text()
    p = default_profile()
    text = profile_to_toml(p, comment="a comment")
    assert text == profile_to_toml(load_profile(write_profile(p, tmp_path / "p.toml", comment="a comment")),
                                   comment="a comment")
    q = p.with_linear("gyro", "left_shank", "y", LinearCal(-5.9, 11600.0))
    assert load_profile(write_profile(q, tmp_path / "q.toml")) == replace(q, path=tmp_path / "q.toml")
