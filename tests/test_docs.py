"""The project's own documentation in ``docs/``: cited pages exist, no outside source is cited.

(a) Every ``docs/<page>.md`` that the library, the notebooks, the tests or the
    README cite exists; a cited section title (``docs/<page>.md, "Title"``)
    or defect number (``docs/lab-code-defects.md, D10``) exists in that page.
(b) No file of the project cites the team's shared notes, a path into the
    shared documentation folder or the shared data folder's README (the data
    sets are described in docs/datasets.md): the project stands on its own.
    (Reading real recordings from the shared data folder is allowed.) The forbidden
    strings are built from parts so that this file does not trip its own check.
(c) Every page starts with a ``# `` title, ``docs/README.md`` links every
    other page, and every link between the pages (with its ``#anchor``)
    resolves. What the pages name in the code exists: every repository path
    (``gaitwatch_lib/...``, ``tests/...``) and every dotted name of the
    library (``io.recording.demultiplex_magnetometer``), so that a page
    does not go on naming a function after it moved.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from gaitwatch_lib.paths import REPO_ROOT

DOCS = REPO_ROOT / "docs"
TEXT_SUFFIXES = {".py", ".md", ".toml", ".ipynb", ".txt", ".rst", ".cfg", ".ini", ".json", ".csv", ".tsv"}
SKIP_PARTS = {"__pycache__", ".ipynb_checkpoints"}


def _files(*roots: str) -> list[Path]:
    out = []
    for name in roots:
        root = REPO_ROOT / name
        if root.is_file():
            out.append(root)
            continue
        if not root.is_dir():
            continue
        for p in sorted(root.rglob("*")):
            if p.is_file() and p.suffix in TEXT_SUFFIXES and not SKIP_PARTS & set(p.parts):
                out.append(p)
    return out


def _text(path: Path) -> str:
    return path.read_text(encoding="utf-8", errors="replace")


def _rel(path: Path) -> str:
    return path.relative_to(REPO_ROOT).as_posix()


# a citation: docs/<page>.md, not part of a longer path (such as another folder's docs/)
CITATION = re.compile(r"(?<![\w./-])docs/([\w.-]+?)\.md")
# a cited section: docs/<page>.md, "Title"  (also with backticks or the word "section")
CITED_SECTION = re.compile(r"(?<![\w./-])docs/([\w.-]+?)\.md`?\s*,?\s*(?:sections?\s+)?\"([^\"]+)\"")
CITED_DEFECT = re.compile(r"(?<![\w./-])docs/lab-code-defects\.md`?\s*,?\s*(?:section\s+)?(D\d+)\b")
CITING_ROOTS = ("gaitwatch_lib", "notebooks", "tests", "README.md")


def _normalise(text: str) -> str:
    """Join a title wrapped over lines of a docstring or a ``#`` comment."""
    text = text.replace("\\n", " ")
    text = re.sub(r"\n\s*#:?\s*", " ", text)
    return " ".join(text.split()).strip()


def _headings(page: Path) -> list[str]:
    return [m.group(2).strip() for m in re.finditer(r"^(#{1,6})\s+(.+?)\s*#*\s*$", _text(page), re.M)]


def _slug(heading: str) -> str:
    """GitHub's anchor for a heading."""
    s = heading.strip().lower()
    s = re.sub(r"[^\w\- ]", "", s)
    return s.replace(" ", "-")


def _citations():
    found = []
    for path in _files(*CITING_ROOTS):
        for m in CITATION.finditer(_text(path)):
            found.append((_rel(path), m.group(1)))
    return found


def _pages() -> list[Path]:
    return sorted(DOCS.glob("*.md"))


# --------------------------------------------------------------------------
# (a) cited pages, sections and defects exist
# --------------------------------------------------------------------------

def test_docs_folder_exists_with_an_index():
    assert DOCS.is_dir(), "docs/ is missing"
    assert (DOCS / "README.md").is_file(), "docs/README.md (the index) is missing"


def test_every_cited_docs_page_exists():
    missing = sorted({f"{src}: docs/{name}.md" for src, name in _citations()
                      if not (DOCS / f"{name}.md").is_file()})
    assert not missing, "cited but not in docs/:\n" + "\n".join(missing)


def test_every_cited_section_exists():
    bad = []
    for path in _files(*CITING_ROOTS):
        text = _text(path)
        for m in CITED_SECTION.finditer(text):
            page = DOCS / f"{m.group(1)}.md"
            if not page.is_file():
                continue  # reported by test_every_cited_docs_page_exists
            title = _normalise(m.group(2))
            heads = [_normalise(h) for h in _headings(page)]
            if title not in heads:
                bad.append(f"{_rel(path)}: docs/{m.group(1)}.md has no section {title!r}")
        for m in CITED_DEFECT.finditer(text):
            heads = _headings(DOCS / "lab-code-defects.md") if (DOCS / "lab-code-defects.md").is_file() else []
            if not any(re.match(rf"{m.group(1)}\b", h) for h in heads):
                bad.append(f"{_rel(path)}: docs/lab-code-defects.md has no defect {m.group(1)}")
    assert not bad, "\n".join(bad)


# --------------------------------------------------------------------------
# (b) nothing outside the repository is cited
# --------------------------------------------------------------------------

_SHARED = "shared"
_NOTES = "ref" + "erence"
FORBIDDEN = {
    "the shared notes by name": re.compile(_NOTES + r"[\s_-]+" + "facts", re.I),
    "a path into the shared docs folder": re.compile(_SHARED + r"[\\/]+" + "docs", re.I),
    "the shared docs folder built in code": re.compile(_SHARED + r"_dir\(\)\s*/\s*['\"]" + "docs", re.I),
    "the manual's file by name": re.compile("gaitwatch-user-" + "manual", re.I),
    "the shared data folder's README": re.compile("data" + r"[\\/]+" + "real" + r"[\\/]+" + "README", re.I),
}
CHECKED_ROOTS = ("gaitwatch_lib", "notebooks", "tests", "README.md", "docs")


@pytest.mark.parametrize("root", CHECKED_ROOTS)
def test_no_citation_outside_the_repository(root):
    hits = []
    for path in _files(root):
        text = _text(path)
        for what, rx in FORBIDDEN.items():
            for m in rx.finditer(text):
                line = text.count("\n", 0, m.start()) + 1
                hits.append(f"{_rel(path)}:{line}: {what} ({m.group(0)!r})")
    assert not hits, ("cite docs/<page>.md instead (see docs/README.md):\n" + "\n".join(hits))


# --------------------------------------------------------------------------
# (c) the pages themselves
# --------------------------------------------------------------------------

def test_there_are_pages_besides_the_index():
    assert len([p for p in _pages() if p.name != "README.md"]) >= 1


@pytest.mark.parametrize("page", _pages(), ids=lambda p: p.name)
def test_page_starts_with_a_title(page):
    first = _text(page).lstrip("\ufeff").splitlines()[0] if _text(page).strip() else ""
    assert first.startswith("# ") and first[2:].strip(), f"{page.name}: first line must be '# Title', is {first!r}"


def test_index_links_every_page():
    index = _text(DOCS / "README.md")
    linked = set(re.findall(r"\]\(\s*(?:\./)?([\w.-]+\.md)(?:#[^)]*)?\s*\)", index))
    missing = sorted(p.name for p in _pages() if p.name != "README.md" and p.name not in linked)
    assert not missing, f"docs/README.md does not link: {missing}"


@pytest.mark.parametrize("page", _pages(), ids=lambda p: p.name)
def test_links_between_pages_resolve(page):
    bad = []
    for target, anchor in re.findall(r"\]\(\s*([^)#\s]*)(?:#([^)\s]*))?\s*\)", _text(page)):
        if re.match(r"[a-z]+:", target):
            continue  # an external URL
        dest = page if not target else (page.parent / target)
        if not dest.is_file():
            bad.append(f"{target}: no such file")
            continue
        if anchor and dest.suffix == ".md" and anchor not in {_slug(h) for h in _headings(dest)}:
            bad.append(f"{target}#{anchor}: no such section in {dest.name}")
    assert not bad, f"{page.name}:\n" + "\n".join(bad)


@pytest.mark.parametrize("page", _pages(), ids=lambda p: p.name)
def test_headings_are_unique(page):
    heads = [_slug(h) for h in _headings(page)]
    dupes = sorted({h for h in heads if heads.count(h) > 1})
    assert not dupes, f"{page.name}: repeated headings {dupes} (citations must be unambiguous)"


# --------------------------------------------------------------------------
# (c) what the pages name in the code exists
# --------------------------------------------------------------------------

REPO_PATH = re.compile(r"(?<![\w/.-])((?:gaitwatch_lib|tests|notebooks|data)/[\w/.-]*[\w/])")
DOTTED = re.compile(r"`([A-Za-z_]\w*(?:\.\w+)+)`")
FILE_SUFFIXES = {"py", "md", "toml", "mat", "tsv", "txt", "c3d", "csv", "json", "hdf5", "ipynb", "CSV"}


def _library_top_names() -> set[str]:
    pkg = REPO_ROOT / "gaitwatch_lib"
    return {p.stem for p in pkg.iterdir() if not p.name.startswith("__")
            and (p.suffix == ".py" or (p.is_dir() and (p / "__init__.py").is_file()))}


def _top_level_names(path: Path) -> set[str]:
    """Names a module defines or imports at its top level (read, not imported)."""
    tree = ast.parse(_text(path))
    names = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            for target in (node.targets if isinstance(node, ast.Assign) else [node.target]):
                names |= {n.id for n in ast.walk(target) if isinstance(n, ast.Name)}
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names |= {(a.asname or a.name).split(".")[0] for a in node.names}
    return names


def _resolve(dotted: str) -> bool:
    """Whether ``[gaitwatch_lib.]module.path[.name]`` exists in the library's source."""
    parts = dotted.split(".")
    if parts[0] != "gaitwatch_lib":
        parts = ["gaitwatch_lib"] + parts
    for cut in range(len(parts), 0, -1):
        base = REPO_ROOT.joinpath(*parts[:cut])
        module = base.with_suffix(".py") if base.with_suffix(".py").is_file() else base / "__init__.py"
        if not module.is_file():
            continue
        rest = parts[cut:]
        if not rest:
            return True
        if rest[0] in _top_level_names(module):
            return True
        sub = base / rest[0]  # a submodule of a package
        return sub.with_suffix(".py").is_file() or (sub / "__init__.py").is_file()
    return False


@pytest.mark.parametrize("page", _pages(), ids=lambda p: p.name)
def test_repository_paths_named_exist(page):
    missing = sorted({m for m in REPO_PATH.findall(_text(page)) if not (REPO_ROOT / m).exists()})
    assert not missing, f"{page.name} names paths that do not exist: {missing}"


@pytest.mark.parametrize("page", _pages(), ids=lambda p: p.name)
def test_library_names_named_exist(page):
    top = _library_top_names() | {"gaitwatch_lib"}
    names = {d for d in DOTTED.findall(_text(page))
             if d.split(".")[0] in top and d.rsplit(".", 1)[-1] not in FILE_SUFFIXES}
    missing = sorted(d for d in names if not _resolve(d))
    assert not missing, f"{page.name} names what the library does not have: {missing}"
