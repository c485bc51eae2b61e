#!/usr/bin/env python3
"""Set up the project's environment from environment.toml and run its commands.

Standard library only, so it runs on a fresh machine with nothing but Python:

    python3 bootstrap.py reports        # build every report from the default study
    python3 bootstrap.py test           # run the whole test suite
    python3 bootstrap.py lab            # JupyterLab on the repository, the project kernel by default
    python3 bootstrap.py env [PROFILE]  # only create / update an environment
    python3 bootstrap.py run -- ARGS    # any `gaitwatch` command in the run environment

Each command first makes sure the profile's virtual environment (inside the
repository) holds exactly the pins of environment.toml and the project,
editable, with the Jupyter kernel "gaitwatch" registered inside it. When
nothing changed since the last set-up this check takes milliseconds.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import venv
from pathlib import Path

if sys.version_info < (3, 11):
    sys.exit(f"bootstrap.py needs Python >= 3.11 (tomllib); this is {sys.version.split()[0]}")

import tomllib  # noqa: E402

ROOT = Path(__file__).resolve().parent
ENV_FILE = ROOT / "environment.toml"
STAMP_NAME = ".gaitwatch-env.json"
KERNEL_NAME = "gaitwatch"


def load_profiles() -> tuple[dict, dict]:
    with open(ENV_FILE, "rb") as fh:
        cfg = tomllib.load(fh)
    return cfg["python"], cfg["profiles"]


def profile_packages(profiles: dict, name: str) -> list[str]:
    if name not in profiles:
        sys.exit(f"environment.toml: no profile {name!r}; profiles are {sorted(profiles)}")
    prof = profiles[name]
    pkgs = list(profile_packages(profiles, prof["extends"])) if "extends" in prof else []
    return pkgs + list(prof.get("packages", []))


def check_python(spec: dict) -> None:
    req = spec.get("requires", "")
    v = sys.version_info[:2]
    for part in filter(None, (p.strip() for p in req.split(","))):
        op = part.rstrip("0123456789.")
        want = tuple(int(x) for x in part[len(op):].split("."))[:2]
        ok = {">=": v >= want, "<": v < want, "==": v == want, ">": v > want, "<=": v <= want}.get(op, True)
        if not ok:
            sys.exit(f"environment.toml asks for Python {req}; this is {sys.version.split()[0]} "
                     f"({sys.executable})")


def venv_python(venv_dir: Path) -> Path:
    return venv_dir / ("Scripts/python.exe" if os.name == "nt" else "bin/python")


def fingerprint(pkgs: list[str]) -> str:
    h = hashlib.sha256()
    h.update(sys.version.encode())
    h.update("\n".join(pkgs).encode())
    h.update((ROOT / "pyproject.toml").read_bytes())
    return h.hexdigest()


def run(cmd, **kw) -> None:
    print("+", " ".join(str(c) for c in cmd), flush=True)
    subprocess.run([str(c) for c in cmd], check=True, **kw)


def ensure(profile: str = "run", quiet: bool = False) -> Path:
    """Create or update the profile's environment; return its Python."""
    spec, profiles = load_profiles()
    check_python(spec)
    pkgs = profile_packages(profiles, profile)
    venv_dir = ROOT / profiles[profile].get("venv", f".venv-{profile}")
    py = venv_python(venv_dir)
    stamp = venv_dir / STAMP_NAME
    fp = fingerprint(pkgs)
    if py.exists() and stamp.exists():
        try:
            if json.loads(stamp.read_text()).get("fingerprint") == fp:
                return py
        except (OSError, ValueError):
            pass
    print(f"bootstrap: setting up the {profile!r} environment in {venv_dir.relative_to(ROOT)}/",
          flush=True)
    if not py.exists():
        venv.EnvBuilder(with_pip=True, clear=False).create(venv_dir)
    req = venv_dir / "requirements.lock"
    req.write_text("\n".join(pkgs) + "\n")
    pip = [py, "-m", "pip", "--disable-pip-version-check", "-qq"]
    run(pip + ["install", "--no-deps", "-r", req])
    # remove anything a previous pin set installed that is no longer pinned
    wanted = {p.split("==")[0].lower().replace("_", "-") for p in pkgs} | {"pip", "gaitwatch-lib"}
    out = subprocess.run([str(py), "-m", "pip", "list", "--format=json"], check=True,
                         capture_output=True, text=True).stdout
    extra = [d["name"] for d in json.loads(out) if d["name"].lower().replace("_", "-") not in wanted]
    if extra:
        run(pip + ["uninstall", "-y"] + extra)
    run(pip + ["install", "--no-deps", "--no-build-isolation", "-e", ROOT])
    run([py, "-m", "pip", "check"])
    run([py, "-m", "ipykernel", "install", "--prefix", venv_dir, "--name", KERNEL_NAME,
         "--display-name", "GaitWatch (project)"], stdout=subprocess.DEVNULL)
    # The kernel's own log (its TCP notice, "KeyboardInterrupt caught" at every shutdown) would
    # print on the console for every report; cell errors still reach the reports and the console.
    spec = venv_dir / "share" / "jupyter" / "kernels" / KERNEL_NAME / "kernel.json"
    doc = json.loads(spec.read_text())
    if "--IPKernelApp.log_level=CRITICAL" not in doc["argv"]:
        doc["argv"].append("--IPKernelApp.log_level=CRITICAL")
        spec.write_text(json.dumps(doc, indent=1))
    if profile == "teach":
        write_teach_config(venv_dir)
    stamp.write_text(json.dumps({"fingerprint": fp, "profile": profile}))
    return py


def write_teach_config(venv_dir: Path) -> Path:
    """JupyterLab's server settings inside the teaching environment.

    New notebooks get the project's kernel (the only one offered: a notebook
    on the environment's generic ``python3`` kernel could not import the
    library). The file lives in the environment (``etc/jupyter``), so it holds
    however JupyterLab is started from it.
    """
    cfg = venv_dir / "etc" / "jupyter" / "jupyter_server_config.json"
    cfg.parent.mkdir(parents=True, exist_ok=True)
    doc = {"MappingKernelManager": {"default_kernel_name": KERNEL_NAME},
           "KernelSpecManager": {"allowed_kernelspecs": [KERNEL_NAME]}}
    cfg.write_text(json.dumps(doc, indent=1) + "\n")
    return cfg


def install_notebook_filter(py: Path, root: Path = ROOT) -> bool:
    """Keep notebook outputs out of every commit: nbstripout as this checkout's git filter.

    A notebook run in JupyterLab (which autosaves every 2 minutes) carries
    its outputs, 1 MB and more; the filter strips them, and execution counts,
    when a notebook is staged, so the repository keeps the sources only while
    the student's working copy keeps what they ran. Installed in the
    checkout's own git configuration (``nbstripout --install``:
    ``filter.nbstripout`` in ``.git/config``, ``*.ipynb`` in
    ``.git/info/attributes``), with the environment's Python, keeping the
    cells' ids. Returns False
    (and says so) when the project is not a git checkout.
    """
    if not (root / ".git").exists():
        print("bootstrap: not a git checkout: notebook outputs are not stripped at commit", flush=True)
        return False
    run([py, "-m", "nbstripout", "--install"], cwd=root)
    # the same filter, keeping the cells' ids (nbstripout renumbers them by default: every commit
    # of a student's would rewrite every id of the sources)
    strip = f'"{Path(py).as_posix()}" -m nbstripout --keep-id'
    run(["git", "-C", root, "config", "filter.nbstripout.clean", strip])
    run(["git", "-C", root, "config", "diff.ipynb.textconv", strip + " -t"])
    return True


def lab_command(py: Path, root: Path = ROOT) -> list:
    """The JupyterLab command: rooted at the repository (notebooks, data and reports visible), opening notebooks/."""
    return [py, "-m", "jupyterlab", f"--ServerApp.root_dir={root}", "--LabApp.default_url=/lab/tree/notebooks"]


def main(argv: list[str]) -> int:
    cmd = argv[0] if argv else "help"
    rest = argv[1:]
    if rest[:1] == ["--"]:
        rest = rest[1:]
    if cmd == "env":
        ensure(rest[0] if rest else "run")
        return 0
    if cmd == "reports":
        py = ensure("run")
        return subprocess.call([str(py), "-m", "gaitwatch_lib", "reports", *rest], cwd=ROOT)
    if cmd == "test":
        py = ensure("run")
        return subprocess.call([str(py), "-m", "pytest", *rest], cwd=ROOT)
    if cmd == "run":
        py = ensure("run")
        return subprocess.call([str(py), "-m", "gaitwatch_lib", *rest], cwd=ROOT)
    if cmd == "lab":
        py = ensure("teach")
        install_notebook_filter(py)
        env = dict(os.environ, JUPYTER_PATH=str(py.parent.parent / "share" / "jupyter"))
        extra = ["--allow-root"] if hasattr(os, "geteuid") and os.geteuid() == 0 else []
        return subprocess.call([str(c) for c in lab_command(py)] + extra + list(rest), cwd=ROOT, env=env)
    print(__doc__)
    return 0 if cmd in ("help", "-h", "--help") else 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
