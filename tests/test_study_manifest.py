"""Tests of the study manifest (study.toml): round trip, checks, the default study."""

from __future__ import annotations

from pathlib import Path

import pytest

from gaitwatch_lib.errors import FileFormatError
from gaitwatch_lib.paths import default_study_manifest
from gaitwatch_lib.study_manifest import (EXPERIMENTS, ManoeuvreRecording, SimulationInfo, Study, Subject,
    Trial, load_study, write_study)


def _files(root: Path, *names):
    for n in names:
        p = root / n
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(b"x")


MANIFEST = """\
format = "gaitwatch-study"
format_version = 1
name = "lab study"
device_profile = "default"

[[subjects]]
id = "P1"
height_m = 1.8

[[recordings]]
id = "gyro1"
chapter = "calibration"
manoeuvre = "calib_left_shank_gyro_y"
unit = "left_shank"
sensor = "gyro"
axis = "y"
gaitwatch = "m/g1.mat"

[[trials]]
id = "T1"
subject = "P1"
experiment = "normal_gait"
gaitwatch = "gw/a.mat"
qualisys = "q/a.mat"
"""


def test_load_resolves_paths_relative_to_the_manifest(tmp_path):
    _files(tmp_path, "m/g1.mat", "gw/a.mat", "q/a.mat")
    (tmp_path / "study.toml").write_text(MANIFEST)
    s = load_study(tmp_path)  # a folder works too
    assert s.root == tmp_path.resolve()
    assert s.trials[0].gaitwatch == (tmp_path / "gw" / "a.mat").resolve()
    assert s.trials[0].truth is None and s.simulation is None
    assert s.recordings[0].sensor == "gyro" and s.subjects[0].height_m == 1.8
    assert s.device_profile == "default"
    assert s.profile().name  # the shipped manual profile
    assert s.trial("T1").experiment == "normal_gait"
    with pytest.raises(KeyError, match="T1"):
        s.trial("T9")


def test_write_then_load_round_trip(tmp_path):
    _files(tmp_path, "gw/a.mat", "q/a.mat", "q/a.tsv", "truth/a.toml", "m/r.mat")
    r = tmp_path.resolve()
    study = Study(name="x", root=r, device_profile="default",
                  subjects=(Subject("S1", 1.7, 0.42, 0.41, "n"),),
                  recordings=(ManoeuvreRecording("r", "axes", "axes_trunk_acc_z", "trunk", "acc", "z",
                                                 r / "m/r.mat"),),
                  trials=(Trial("t", "S1", "jumping", r / "gw/a.mat", r / "q/a.mat", r / "q/a.tsv",
                                r / "truth/a.toml", "note"),),
                  simulation=SimulationInfo(7, "gen 1", 2.0), description="d")
    write_study(study, tmp_path / "study.toml")
    back = load_study(tmp_path / "study.toml")
    assert back == study
    text = (tmp_path / "study.toml").read_text()
    assert '"gw/a.mat"' in text  # written relative
    with pytest.raises(FileExistsError):
        write_study(study, tmp_path / "study.toml")


@pytest.mark.parametrize("edit, words", [
    (('experiment = "normal_gait"', 'experiment = "running"'),
     ["trials[0] (id 'T1')", "experiment 'running'", "fast_walking", "normal_gait"]),
    (('gaitwatch = "gw/a.mat"', 'gaitwatch = "gw/missing.mat"'),
     ["trials[0] (id 'T1')", "gaitwatch", "missing.mat", "does not exist"]),
    (('chapter = "calibration"', 'chapter = "ch3"'), ["recordings[0]", "chapter 'ch3'", "axes"]),
    (('subject = "P1"', 'subject = "P2"'), ["trials[0]", "subject 'P2'"]),
    (('qualisys = "q/a.mat"\n', ''), ["trials[0] (id 'T1')", "missing key 'qualisys'"]),
    # the structure and the types, checked when the manifest loads
    (("[[trials]]", "[trials]"), ["trials is a table ([trials])", "[[trials]] (double brackets)"]),
    (("[[subjects]]", "[subjects]"), ["subjects is a table ([subjects])"]),
    (('qualisys = "q/a.mat"', 'qualisys = "q/a.mat"\nqualisys_tvs = "q/a.tsv"'),
     ["trials[0] (id 'T1')", "unknown key 'qualisys_tvs'", "qualisys_tsv"]),
    (("height_m = 1.8", 'height_m = "1.8"'), ["subjects[0] (id 'P1')", "height_m = '1.8'"]),
    (("height_m = 1.8", "height_m = true"), ["height_m = True"]),
    (("format_version = 1", "format_version = true"), ["format_version is True"]),
])
def test_errors_name_manifest_entry_and_key(tmp_path, edit, words):
    _files(tmp_path, "m/g1.mat", "gw/a.mat", "q/a.mat")
    text = MANIFEST.replace(*edit)
    assert text != MANIFEST
    (tmp_path / "study.toml").write_text(text)
    with pytest.raises(FileFormatError) as exc:
        load_study(tmp_path / "study.toml")
    msg = str(exc.value)
    assert "study.toml" in msg
    for w in words:
        assert w in msg, (w, msg)


def test_duplicate_ids_are_rejected(tmp_path):
    _files(tmp_path, "m/g1.mat", "gw/a.mat", "q/a.mat")
    block = MANIFEST[MANIFEST.index("[[trials]]"):]
    (tmp_path / "study.toml").write_text(MANIFEST + "\n" + block)
    with pytest.raises(FileFormatError, match="duplicate trial id 'T1'"):
        load_study(tmp_path / "study.toml")


def test_wrong_format_and_missing_manifest(tmp_path):
    (tmp_path / "study.toml").write_text('format = "other"\n')
    with pytest.raises(FileFormatError, match="gaitwatch-study"):
        load_study(tmp_path / "study.toml")
    with pytest.raises(FileNotFoundError):
        load_study(tmp_path / "nope.toml")
    (tmp_path / "bad.toml").write_text("format = \n")
    with pytest.raises(FileFormatError, match="not valid TOML"):
        load_study(tmp_path / "bad.toml")


def test_the_default_study_is_complete():
    s = load_study(default_study_manifest())
    assert sorted({t.experiment for t in s.trials}) == sorted(EXPERIMENTS)
    assert s.device_profile == "default"  # the manual's profile, as the lab would use it
    assert s.simulation is not None and s.simulation.seed == 20131210
    assert {r.chapter for r in s.recordings} == {"axes", "calibration"}
    assert any(t.qualisys_tsv is not None for t in s.trials)
    assert all(t.truth is not None and t.truth.is_file() for t in s.trials)


def test_a_study_without_trials_is_refused(tmp_path):
    _files(tmp_path, "m/g1.mat", "gw/a.mat", "q/a.mat")
    (tmp_path / "study.toml").write_text(MANIFEST[:MANIFEST.index("[[trials]]")])
    with pytest.raises(FileFormatError, match=r"no \[\[trials\]\]: a study needs at least one validation trial"):
        load_study(tmp_path / "study.toml")


def test_the_device_profile_is_checked_when_the_manifest_loads(tmp_path):
    _files(tmp_path, "m/g1.mat", "gw/a.mat", "q/a.mat")
    shipped = (Path(__file__).parents[1] / "gaitwatch_lib" / "profiles" / "gaitwatch_2013-12-10.toml").read_text()
    (tmp_path / "device.toml").write_text(shipped.replace("k = -5.84", 'k = "-5.84"'))
    (tmp_path / "study.toml").write_text(MANIFEST.replace('"default"', '"device.toml"'))
    with pytest.raises(FileFormatError) as exc:
        load_study(tmp_path / "study.toml")
    msg = str(exc.value)
    assert "study.toml: device_profile = 'device.toml'" in msg and "calibration.gyro.left_shank.y.k" in msg
    (tmp_path / "device.toml").write_text(shipped)
    assert load_study(tmp_path / "study.toml").profile().gyro["left_shank"]["y"].k == -5.84


def test_named_files_must_be_regular_files(tmp_path):
    _files(tmp_path, "m/g1.mat", "q/a.mat")
    (tmp_path / "gw" / "a.mat").mkdir(parents=True)
    (tmp_path / "study.toml").write_text(MANIFEST)
    with pytest.raises(FileFormatError, match=r"trials\[0\] \(id 'T1'\): gaitwatch = 'gw/a.mat': .* is a directory"):
        load_study(tmp_path / "study.toml")
    with pytest.raises(FileFormatError, match="character device"):
        load_study("/dev/zero")
