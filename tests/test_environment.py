"""environment.toml and bootstrap.py: one declared environment, exactly pinned, installed as declared."""

import importlib.metadata as md
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from gaitwatch_lib.paths import REPO_ROOT

sys.path.insert(0, str(REPO_ROOT))
import bootstrap  # noqa: E402

with open(REPO_ROOT / "environment.toml", "rb") as fh:
    ENV = tomllib.load(fh)


def _name(pin):
    return pin.split("==")[0].lower().replace("_", "-")


def test_every_package_is_pinned_exactly():
    for profile in ENV["profiles"].values():
        for pin in profile["packages"]:
            assert pin.count("==") == 1 and pin.split("==")[1], pin


def test_teach_profile_adds_jupyterlab_and_run_profile_does_not():
    run = {_name(p) for p in bootstrap.profile_packages(ENV["profiles"], "run")}
    teach = {_name(p) for p in bootstrap.profile_packages(ENV["profiles"], "teach")}
    assert "jupyterlab" not in run  # it slows every papermill and nbconvert start about 2x
    assert "jupyterlab" in teach and run <= teach
    for need in ("numpy", "scipy", "pandas", "matplotlib", "papermill", "nbconvert", "nbval", "ipykernel"):
        assert need in run


def test_no_package_pinned_twice():
    pins = bootstrap.profile_packages(ENV["profiles"], "teach")
    names = [_name(p) for p in pins]
    assert len(names) == len(set(names))


def test_the_running_environment_is_the_declared_one():
    if not sys.prefix.startswith(str(REPO_ROOT / ".venv")):
        pytest.skip("not running in the project's .venv")
    for pin in bootstrap.profile_packages(ENV["profiles"], "run"):
        name, version = pin.split("==")
        assert md.version(name) == version, pin


def test_fingerprint_changes_with_a_pin():
    pins = bootstrap.profile_packages(ENV["profiles"], "run")
    assert bootstrap.fingerprint(pins) != bootstrap.fingerprint(pins[:-1] + ["numpy==0.0.1"])


def test_bootstrap_is_fast_when_nothing_changed():
    if not (REPO_ROOT / ".venv" / bootstrap.STAMP_NAME).exists():
        pytest.skip("no set-up environment")
    out = subprocess.run([sys.executable, str(REPO_ROOT / "bootstrap.py"), "env"], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0 and "setting up" not in out.stdout


def test_project_kernel_is_registered_inside_the_environment():
    from jupyter_client.kernelspec import KernelSpecManager

    specs = KernelSpecManager().find_kernel_specs()
    assert "gaitwatch" in specs
    assert specs["gaitwatch"].startswith(sys.prefix)


# --------------------------------------------------------------------------
# Teaching in JupyterLab: outputs never reach a commit, the lab sees the repository
# --------------------------------------------------------------------------

def _git(repo, *args, **kw):
    return subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True, text=True, **kw)


def _executed_notebook():
    import nbformat

    nb = nbformat.v4.new_notebook(metadata={"kernelspec": {"name": "gaitwatch", "display_name": "GaitWatch",
                                                           "language": "python"}})
    cell = nbformat.v4.new_code_cell("print(1)", id="cell-1")
    cell.execution_count = 3
    cell.outputs = [nbformat.v4.new_output("stream", name="stdout", text="1\n" * 1000)]
    nb.cells = [nbformat.v4.new_markdown_cell("# t", id="cell-0"), cell]
    return nbformat.writes(nb)


def test_notebook_outputs_are_stripped_when_staged(tmp_path):
    """bootstrap.py lab installs nbstripout as the checkout's git filter: the index keeps the source only."""
    import nbformat

    repo = tmp_path / "repo"
    repo.mkdir()
    _git(repo, "init", "-q")
    assert bootstrap.install_notebook_filter(Path(sys.executable), repo)
    (repo / "a.ipynb").write_text(_executed_notebook())
    _git(repo, "add", "a.ipynb")
    staged = nbformat.reads(_git(repo, "show", ":a.ipynb").stdout, as_version=4)
    code = staged.cells[1]
    assert code.outputs == [] and code.execution_count is None and code.source == "print(1)"
    assert staged.metadata["kernelspec"]["name"] == "gaitwatch" and code.id == "cell-1"
    worked = nbformat.read(repo / "a.ipynb", as_version=4)
    assert worked.cells[1].outputs, "the student's working copy keeps what they ran"
    assert "filter=nbstripout" in (repo / ".git" / "info" / "attributes").read_text()
    # a clean source is staged byte for byte (the cells' ids kept)
    clean = REPO_ROOT / "notebooks" / "orientation.ipynb"
    (repo / "b.ipynb").write_bytes(clean.read_bytes())
    _git(repo, "add", "b.ipynb")
    assert _git(repo, "show", ":b.ipynb").stdout.encode() == clean.read_bytes()


def test_the_filter_is_refused_outside_a_git_checkout(tmp_path, capsys):
    assert not bootstrap.install_notebook_filter(Path(sys.executable), tmp_path)
    assert "not a git checkout" in capsys.readouterr().out


@pytest.mark.parametrize("path", sorted((REPO_ROOT / "notebooks").glob("*.ipynb")), ids=lambda p: p.stem)
def test_the_filter_leaves_a_clean_source_as_it_is(path):
    """Sources as committed pass the filter byte for byte (no spurious diffs after a student's commit)."""
    out = subprocess.run([sys.executable, "-m", "nbstripout", "--keep-id"], input=path.read_bytes(), capture_output=True,
                         check=True, timeout=60)
    assert out.stdout == path.read_bytes()


def test_checkpoints_are_ignored():
    out = subprocess.run(["git", "-C", str(REPO_ROOT), "check-ignore", "-q",
                          "notebooks/.ipynb_checkpoints/orientation-checkpoint.ipynb"])
    assert out.returncode == 0


def test_jupyterlab_sees_the_repository_and_offers_the_project_kernel(tmp_path):
    cmd = [str(c) for c in bootstrap.lab_command(Path("py"), REPO_ROOT)]
    assert f"--ServerApp.root_dir={REPO_ROOT}" in cmd  # notebooks/, data/ and reports/ in its file browser
    assert "--LabApp.default_url=/lab/tree/notebooks" in cmd
    cfg = json.loads(bootstrap.write_teach_config(tmp_path).read_text())
    assert cfg["MappingKernelManager"]["default_kernel_name"] == bootstrap.KERNEL_NAME
    assert cfg["KernelSpecManager"]["allowed_kernelspecs"] == [bootstrap.KERNEL_NAME]
    assert (tmp_path / "etc" / "jupyter" / "jupyter_server_config.json").exists()


# --------------------------------------------------------------------------
# The lock: Linux, macOS and Windows at once
# --------------------------------------------------------------------------

def _platform_env(name):
    from packaging.markers import default_environment

    return dict(default_environment(), **bootstrap.PLATFORMS[name], python_version="3.11",
                python_full_version="3.11.7", implementation_name="cpython",
                platform_python_implementation="CPython")


def _subset(profile, platform):
    from packaging.markers import Marker

    env = _platform_env(platform)
    return {e["req"].split("==")[0].lower().replace("_", "-"): e["req"].split("==")[1]
            for e in bootstrap.lock_entries(ENV, profile) if not e.get("marker") or Marker(e["marker"]).evaluate(env)}


@pytest.mark.parametrize("profile", sorted(ENV["profiles"]))
def test_the_lock_on_linux_is_the_tested_pins(profile):
    """The lock changes no version: on Linux it is exactly the profile's pins."""
    pins = {_name(p): p.split("==")[1] for p in bootstrap.profile_packages(ENV["profiles"], profile)}
    assert _subset(profile, "linux") == pins


@pytest.mark.parametrize("profile", sorted(ENV["profiles"]))
def test_every_pin_of_the_lock_has_its_hashes(profile):
    for e in bootstrap.lock_entries(ENV, profile):
        assert e["hashes"] and all(h.startswith("sha256:") and len(h) == 71 for h in e["hashes"]), e["req"]


@pytest.mark.parametrize("platform", sorted(bootstrap.PLATFORMS))
@pytest.mark.parametrize("profile", sorted(ENV["profiles"]))
def test_the_lock_covers_every_platforms_requirements(profile, platform):
    """Every pinned package's dependencies, its markers evaluated for the platform, are pinned for it."""
    from packaging.markers import Marker
    from packaging.requirements import Requirement

    subset = _subset(profile, platform)
    env = dict(_platform_env(platform), extra="")
    unread, missing = [], []
    for name in subset:
        try:
            requires = md.requires(name) or []
        except md.PackageNotFoundError:
            unread.append(name)  # not installed on this machine (another platform's package)
            continue
        for text in requires:
            r = Requirement(text)
            if r.marker is None or r.marker.evaluate(env):
                if r.name.lower().replace("_", "-") not in subset:
                    missing.append(f"{name} needs {r}")
    assert not missing, missing
    # what this machine cannot read: the other platforms' own packages (appnope, colorama, pywinpty:
    # they declare no dependencies) and, outside .venv-teach, the teach profile's own pins
    teach_only = set(_subset("teach", "linux")) - set(_subset("run", "linux"))
    assert set(unread) <= {"appnope", "colorama", "pywinpty"} | teach_only, unread
    if platform == "darwin":
        assert "appnope" in subset  # ipykernel's macOS dependency: pip check failed without it
    if platform == "win32":
        assert "colorama" in subset
        assert profile != "teach" or "pywinpty" in subset


def test_the_python_check_knows_the_micro_version():
    spec = {"requires": ">=3.11.5,<3.12"}
    bootstrap.check_python(spec, (3, 11, 7))
    for bad in ((3, 11, 2), (3, 12, 0), (3, 10, 9)):
        with pytest.raises(SystemExit, match="asks for Python >=3.11.5,<3.12"):
            bootstrap.check_python(spec, bad)


def test_the_lock_writer_round_trips():
    compiled = ("appnope==1.0.0 ; sys_platform == 'darwin' \\\n    --hash=sha256:" + "a" * 64 + " \\\n"
                "    --hash=sha256:" + "b" * 64 + "\nnumpy==2.0.0 \\\n    --hash=sha256:" + "c" * 64 + "\n")
    entries = bootstrap.parse_compiled(compiled)
    assert entries == [{"req": "appnope==1.0.0", "marker": "sys_platform == 'darwin'",
                        "hashes": ["sha256:" + "a" * 64, "sha256:" + "b" * 64]},
                       {"req": "numpy==2.0.0", "marker": "", "hashes": ["sha256:" + "c" * 64]}]
    doc = tomllib.loads(bootstrap.lock_toml({"run": entries}, "uv 0", "uv pip compile"))
    back = [dict(e, marker=e.get("marker", "")) for e in doc["lock"]["run"]]
    assert back == entries


def test_the_stamp_records_the_pins_so_that_only_dropped_pins_are_removed():
    """A package a student installs by hand is never removed: only pins a later lock no longer has are."""
    assert bootstrap._dist("Jupyter_Server==2.21.1") == "jupyter-server" == bootstrap._dist("jupyter.server")
    stamp = REPO_ROOT / ".venv" / bootstrap.STAMP_NAME
    if not stamp.exists() or "pins" not in json.loads(stamp.read_text()):
        pytest.skip("the environment was set up before the stamp recorded its pins")
    pins = set(json.loads(stamp.read_text())["pins"])
    assert pins == {bootstrap._dist(p) for p in bootstrap.profile_packages(ENV["profiles"], "run")}


def test_the_packages_and_the_library_are_compiled_to_bytecode():
    """Where PYTHONDONTWRITEBYTECODE is set, nothing else writes bytecode: every worker, kernel and CLI call would
    compile every module it imports from source (the library's imports: about 4 s instead of 1.6 s)."""
    import importlib.util

    import matplotlib
    import numba
    import numpy
    import pandas
    import scipy

    stamp = REPO_ROOT / ".venv" / bootstrap.STAMP_NAME
    if not stamp.exists():
        pytest.skip("no set-up environment")
    assert json.loads(stamp.read_text()).get("bytecode") == bootstrap.BYTECODE
    for module in (numpy, scipy, pandas, matplotlib, numba):
        assert Path(importlib.util.cache_from_source(module.__file__)).exists(), module.__name__
    missing = [str(p.relative_to(REPO_ROOT)) for p in (REPO_ROOT / "gaitwatch_lib").rglob("*.py")
               if not Path(importlib.util.cache_from_source(str(p))).exists()]
    assert not missing, f"no bytecode (run `python3 bootstrap.py env`): {missing[:5]}"
