"""The command line: every command the README lists is a ``gaitwatch`` subcommand with a plain help text."""

import json
import re

import pytest

from gaitwatch_lib import cli
from gaitwatch_lib.cli.bench import BENCHMARKS
from gaitwatch_lib.paths import REPO_ROOT
from gaitwatch_lib.strict_json import dumps_strict

RST = re.compile(r"``|:(?:func|mod|class|data|meth|attr|obj|ref):`|^-{3,}$|`\w[^`\n]*`", re.M)

HELPS = ([["--help"], ["inspect", "--help"], ["calibrate", "--help"], ["simulate", "--help"],
          ["reports", "--help"], ["study", "--help"], ["study", "run", "--help"], ["reference", "--help"],
          ["bench", "--help"], ["tune", "--help"], ["tune", "legs", "--help"]]
         + [["calibrate", kind, "--help"] for kind in ("gyro", "acc2", "ellipsoid")]
         + [["bench", name, "--help"] for name in BENCHMARKS])


def _run(argv, capsys):
    try:
        status = cli.main(argv)
    except SystemExit as exc:  # argparse's --help exits
        status = exc.code
    out = capsys.readouterr()
    return status, out.out + out.err


@pytest.mark.parametrize("argv", HELPS, ids=" ".join)
def test_help_is_plain_text(argv, capsys):
    status, text = _run(argv, capsys)
    assert status == 0, text
    assert "usage" in text.lower(), text
    bad = RST.findall(text)
    assert not bad, f"gaitwatch {' '.join(argv)}: raw reStructuredText in the help: {bad}\n{text}"


def test_bench_help_lists_every_benchmark(capsys):
    _, text = _run(["bench", "--help"], capsys)
    for name in BENCHMARKS:
        assert re.search(rf"^\s+{name}\s+\S", text, re.M), name


def test_unknown_benchmark_is_refused_with_the_list(capsys):
    status, text = _run(["bench", "nope"], capsys)
    assert status == 2 and "unknown benchmark 'nope'" in text and "wagyromag" in text


def test_every_command_in_the_readme_is_a_gaitwatch_subcommand():
    """Commands the README shows run as `gaitwatch ...` (no `python -m gaitwatch_lib.X` module mains)."""
    readme = (REPO_ROOT / "README.md").read_text()
    assert "python -m gaitwatch_lib." not in readme
    commands = re.findall(r"gaitwatch ([a-z]\w*)", readme)  # (upper-case words are placeholders)
    known = {"inspect", "calibrate", "simulate", "reports", "study", "reference", "bench", "tune"}
    unknown = {c for c in commands if c not in known and not c.startswith("_")} - {"lib"}
    assert not unknown, unknown
    for name in re.findall(r"gaitwatch bench ([a-z]\w*)", readme):
        assert name in BENCHMARKS, name


def test_json_output_is_strict(tmp_path, capsys):
    """--json prints RFC 8259 JSON: a non-finite number becomes null, never NaN or Infinity."""
    text = dumps_strict({"a": float("nan"), "b": [float("-inf"), 1.5], "c": {"d": float("inf")}})
    assert json.loads(text, parse_constant=lambda c: pytest.fail(f"non-standard constant {c}")) == \
        {"a": None, "b": [None, 1.5], "c": {"d": None}}
    rec = REPO_ROOT / "data" / "default_study" / "qualisys"
    path = sorted(rec.iterdir())[0]
    assert cli.main(["inspect", str(path), "--json"]) == 0
    json.loads(capsys.readouterr().out, parse_constant=lambda c: pytest.fail(f"non-standard constant {c}"))


def test_bench_study_refuses_sizes_that_are_not_multiples_of_five(capsys):
    from gaitwatch_lib.benchmarks.study_scale import study_shape
    from gaitwatch_lib.cli.bench import study as bench_study_cli

    with pytest.raises(SystemExit):
        bench_study_cli.main(["--trials", "5,12"])
    assert "multiple of 5" in capsys.readouterr().err
    assert [study_shape(n) for n in (5, 10, 20, 40, 15)] == [(1, 1), (1, 2), (2, 2), (4, 2), (3, 1)]
    with pytest.raises(ValueError, match="multiple of 5"):
        study_shape(12)


@pytest.mark.parametrize("argv", [["study", "run", "my/study.toml"], ["reports", "--study", "my/study.toml"]])
def test_a_study_path_on_the_command_line_is_relative_to_the_shell_folder(argv, tmp_path, monkeypatch):
    # the library resolves relative paths against the repository (for notebooks); a user who types
    # `gaitwatch study run study.toml` in their study's folder means that folder's study.toml
    from gaitwatch_lib.cli import reports as reports_cli, study as study_cli

    seen = []
    for mod in (study_cli, reports_cli):
        monkeypatch.setattr(mod, "run_study", lambda manifest, *a, **k: seen.append(manifest) or 0)
    monkeypatch.chdir(tmp_path)
    (study_cli.main(argv[1:]) if argv[0] == "study" else reports_cli.main(argv[1:]))
    assert seen == [tmp_path / "my" / "study.toml"]
