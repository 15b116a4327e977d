"""The repository explains itself: nothing outside the tests points at a folder beside the checkout,
and every doc a doc or docstring names exists in docs/."""
from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUTSIDE = re.compile(r"shared/(spec|reference|paper|data)\b|\.\./shared\b")
SUFFIXES = (".py", ".md", ".json", ".toml", ".cfg", ".txt", ".sh", ".html")


def _files():
    for p in sorted(ROOT.rglob("*")):
        rel = p.relative_to(ROOT)
        if rel.parts[0] in ("tests", ".venv", ".git") or rel.parts[0].endswith(".egg-info") or not p.is_file():
            continue
        if p.suffix in SUFFIXES or p.name in ("run", "setup.sh"):
            yield rel, p.read_text(encoding="utf-8", errors="replace")


def test_nothing_outside_tests_refers_to_a_folder_beside_the_checkout():
    bad = [f"{rel}:{i}" for rel, text in _files() for i, line in enumerate(text.splitlines(), 1)
           if OUTSIDE.search(line)]
    assert not bad, "refers outside the repository: " + ", ".join(bad)


def test_every_doc_named_exists():
    docs = {p.name for p in (ROOT / "docs").glob("*.md")}
    named = re.compile(r"(?<![\w/.-])(?:docs/)?([a-z][\w-]*\.md)\b")
    missing = sorted({f"{rel}: {m}" for rel, text in _files() for m in named.findall(text)
                      if m not in docs and m != "README.md"})
    assert not missing, "names a doc that docs/ does not have: " + ", ".join(missing)
