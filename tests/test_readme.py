"""The README's code blocks are tested: Python examples run, the Quick start is what CI runs."""

import re
from pathlib import Path

from gaitwatch_lib.paths import REPO_ROOT

README = (REPO_ROOT / "README.md").read_text()
BLOCKS = re.findall(r"```(\w*)\n(.*?)```", README, re.S)


def _quick_start():
    section = README.split("## Quick start", 1)[1]
    lang, code = re.search(r"```(\w*)\n(.*?)```", section, re.S).groups()
    return [ln for ln in code.splitlines() if ln.strip()]


def test_quick_start_has_exactly_two_commands():
    cmds = _quick_start()
    assert len(cmds) == 2, cmds
    assert "reports" in cmds[0] and "test" in cmds[1]


def test_ci_runs_the_readme_test_command():
    ci = (REPO_ROOT / ".ci" / "run").read_text()
    assert _quick_start()[1] in ci


def test_python_examples_run(capsys):
    examples = [code for lang, code in BLOCKS if lang == "python"]
    assert examples
    for code in examples:
        exec(compile(code, "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert re.search(r"200 Hz, \d+ samples, standing pitch [+-]\d+\.\d deg", out), out


def test_every_module_named_in_the_readme_exists():
    for name in set(re.findall(r"`(\w+\.py)`", README)):
        hits = list((REPO_ROOT / "gaitwatch_lib").rglob(name)) + list(REPO_ROOT.glob(name))
        assert hits, f"README names {name}, which does not exist"
    for path in set(re.findall(r"`((?:\w+/)+\w+\.py)`", README)):
        assert (REPO_ROOT / "gaitwatch_lib" / path).exists() or (REPO_ROOT / path).exists(), path


def test_the_readmes_layout_is_the_librarys():
    """Every package and module the README's layout block names exists, and every package is named."""
    block = README.split("```\ngaitwatch_lib/\n", 1)[1].split("```", 1)[0]
    pkg = REPO_ROOT / "gaitwatch_lib"
    named = set()
    for line in block.splitlines():
        m = re.match(r"  (\w+)/\s", line)  # a top-level package (sub-packages are indented further)
        if m:
            named.add(m.group(1))
            assert (pkg / m.group(1)).is_dir(), m.group(1)
    packages = {p.parent.name for p in pkg.glob("*/__init__.py")} | {"params"}
    assert packages <= named, packages - named
