"""The user docs resolve inside the repository: every relative link of README.md and docs/*.md points at
a file (and heading) that exists, every repository path they name in backticks exists, and none cites
design notes that are not in the repository."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").glob("*.md")),
        *sorted((ROOT / "evaltool").rglob("README.md"))]
LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)|!\[[^\]]*\]\(([^)\s]+)\)")
#: a path in backticks that names a file or folder of this repository
REPO_PATH = re.compile(r"`((?:evaltool|tests|benchmarks|docs|reports)/[A-Za-z0-9_./*-]+)`")
#: files some text cited that live outside the repository
OUTSIDE = ("METHOD.md", "HELPERS.md", "LIBRARY-NOTES", "PRIOR-ART.md", "AGENT-LOOP.md", "STYLE.md")


def _slug(heading: str) -> str:
    """GitHub's anchor of a Markdown heading."""
    text = re.sub(r"[`*_]", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    text = re.sub(r"```.*?```", "", path.read_text(), flags=re.S)
    return {_slug(m) for m in re.findall(r"^#+\s+(.*)$", text, flags=re.M)}


def _links(path: Path) -> list[str]:
    text = re.sub(r"```.*?```", "", path.read_text(), flags=re.S)
    return [a or b for a, b in LINK.findall(text)]


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_links_resolve(doc):
    broken = []
    for target in _links(doc):
        if re.match(r"[a-z]+:", target):
            continue  # a URL
        file, _, anchor = target.partition("#")
        dest = (doc.parent / file).resolve() if file else doc
        if not dest.exists():
            broken.append(target)
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
            broken.append(f"{target} (no such heading)")
    assert not broken, f"{doc.relative_to(ROOT)}: {broken}"


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_repository_paths_exist(doc):
    text = doc.read_text()
    missing = []
    for ref in REPO_PATH.findall(text):
        ref = ref.rstrip(".")
        if ref.startswith(("reports/out", "datasets/build")):
            continue  # outputs, made by the commands
        if any(c in ref for c in "*<>"):
            if not list(ROOT.glob(ref)):
                missing.append(ref)
        elif not (ROOT / ref).exists():
            missing.append(ref)
    assert not missing, f"{doc.relative_to(ROOT)} names paths that do not exist: {sorted(set(missing))}"


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_citations_of_notes_outside_the_repository(doc):
    text = doc.read_text()
    cited = [name for name in OUTSIDE if name in text]
    assert not cited, f"{doc.relative_to(ROOT)} cites {cited}, which are not in the repository"
