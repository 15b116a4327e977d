"""docs/design.md (and docs/house-rules.md) cannot go stale silently.

- every dotted name in backticks (`calibration.glove.apply.apply_calibration`, `session_store.SessionStore`,
  `MarkerData.mirrored()`) and every name a code block's line starts with names something that exists: the
  module is imported with the `handcal.` prefix and the rest is looked up with getattr;
- every path in backticks under one of the checkout's folders (`calibration/glove/apply.py`, `core/`) exists;
- every test named in backticks (`test_...`) is defined in tests/;
- every package of the tree (a folder with an __init__.py) is named in design.md;
- design.md shows docs/data-flow.svg, and every file or folder the picture names exists;
- docs/house-rules.md has the rules 1 to 9, and every citation of a house rule anywhere in the checkout
  gives a number among them and points at docs/house-rules.md.

A dotted name is resolved as: its longest prefix that is one of our modules (`calibration.pipeline`), or
the end of exactly those module names (`session_store` -> `app.services.session_store`), or a class defined
in one of our modules (`MarkerData`); then getattr for the rest (dataclass fields and attributes set in
`__init__` count). Spans that are file names (`session.json`) or of other libraries (`os.replace`) are left
alone.
"""
from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import re
import xml.etree.ElementTree as ET
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
CHECKED_DOCS = ("design.md", "house-rules.md")
PACKAGES = ("core", "hand_model", "devices", "calibration", "app")
FOLDERS = PACKAGES + ("tests", "benchmarks", "docs", ".ci")
NAMESPACE = "handcal"
# the roots of names that are not ours
OTHER = {"os", "np", "numpy", "scipy", "time", "threading", "json", "pathlib", "pylsl", "ezc3d", "trimesh",
         "PySide6", "pyqtgraph", "hid", "sys", "subprocess", "opensim", "math", "shutil", "jsonschema"}
# the ends of names that are file names, not code
FILE_ENDS = {"json", "html", "csv", "c3d", "tsv", "trc", "mot", "osim", "md", "py", "svg", "png", "cfg", "toml",
             "txt", "xml", "log"}
DOTTED = re.compile(r"^[A-Za-z_]\w*(?:[.:][A-Za-z_]\w*)+(?:\(.*\))?$")
PATH = re.compile(r"^\.?[a-z_][\w-]*(?:/[\w.-]+)*/?$")
RULE_CITE = re.compile(r"[Hh]ouse rules?\s+(\d+(?:(?:\s*,\s*|\s+and\s+|\s*-\s*|\s*–\s*)\d+)*)")
TEXT_SUFFIXES = (".py", ".md", ".toml", ".cfg", ".txt", ".sh", ".html", ".json")


@cache
def _modules() -> dict[str, Path]:
    """Dotted module name (without the namespace) -> file, for every module of the five packages."""
    mods = {}
    for pkg in PACKAGES:
        for p in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(p.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join(parts)] = p
    return mods


@cache
def _top_level_names() -> dict[str, tuple[str, ...]]:
    """Name defined at a module's top level (def, class, assignment) -> the modules that define it."""
    found: dict[str, list[str]] = {}
    for mod, path in _modules().items():
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            names = []
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                names = [node.name]
            elif isinstance(node, ast.Assign):
                names = [t.id for t in node.targets if isinstance(t, ast.Name)]
            elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                names = [node.target.id]
            for n in names:
                found.setdefault(n, []).append(mod)
    return {k: tuple(v) for k, v in found.items()}


def _import(mod: str):
    return importlib.import_module(f"{NAMESPACE}.{mod}")


def _has(obj, name: str) -> bool:
    if hasattr(obj, name):
        return True
    if dataclasses.is_dataclass(obj) and name in {f.name for f in dataclasses.fields(obj)}:
        return True
    if inspect.isclass(obj):
        try:
            source = inspect.getsource(obj)
        except (OSError, TypeError):
            return False
        return re.search(rf"\bself\.{re.escape(name)}\s*[:=]", source) is not None
    return False


def _missing(obj, rest) -> str | None:
    """The first of the names `rest` (a getattr chain from obj) that is not there, None when all are."""
    for i, name in enumerate(rest):
        if not _has(obj, name):
            return ".".join(rest[:i + 1])
        obj = getattr(obj, name, None)
        if obj is None:            # a dataclass field or an attribute set in __init__: nothing below to check
            return None
    return None


def resolve(name: str) -> str | None:
    """None when `name` names something of ours that exists (or is not ours to check), else why not."""
    name = re.sub(r"\(.*\)$", "", name).replace(":", ".")
    parts = name.split(".")
    if parts[0] == NAMESPACE:
        parts = parts[1:]
    if parts[0] in OTHER or parts[-1] in FILE_ENDS:
        return None
    mods = _modules()
    for i in range(len(parts), 0, -1):           # the longest prefix that is a module of ours
        if ".".join(parts[:i]) in mods:
            mod = ".".join(parts[:i])
            gone = _missing(_import(mod), parts[i:])
            return None if gone is None else f"{mod} has no {gone}"
    for i in range(len(parts) - 1, 0, -1):       # a module's name given by its end (session_store.X)
        tail = "." + ".".join(parts[:i])
        cands = [m for m in mods if m.endswith(tail)]
        if cands:
            if any(_missing(_import(m), parts[i:]) is None for m in cands):
                return None
            return f"no module ending in {tail[1:]} ({', '.join(cands)}) has {'.'.join(parts[i:])}"
    owners = _top_level_names().get(parts[0], ())
    if owners:                                   # a class (or function) of ours, then its attributes
        if any(_missing(getattr(_import(m), parts[0]), parts[1:]) is None for m in owners):
            return None
        return f"{parts[0]} (in {', '.join(owners)}) has no {'.'.join(parts[1:])}"
    return "names no module, class or function of handcal"


def _spans(text: str):
    """Backticked spans outside code blocks, and the code blocks' lines, each with its line number
    (a block fenced as ```text is a picture, and left alone)."""
    spans, blocks = [], []
    in_block = picture = False
    for ln, line in enumerate(text.splitlines(), 1):
        if line.lstrip().startswith("```"):
            in_block = not in_block
            picture = in_block and line.strip() == "```text"
            continue
        if in_block:
            if not picture:
                blocks.append((ln, line))
        else:
            spans += [(ln, s) for s in re.findall(r"`([^`\n]+)`", line)]
    return spans, blocks


def _block_names(blocks):
    """Names a code block checks: the name a line starts with (`session_io.load_session(`,
    `class StreamSource:`), and a line's `.method` names, looked up on the class last named."""
    out, last = [], None
    for ln, line in blocks:
        m = re.match(r"^\s*(?:class\s+)?([A-Za-z_][\w.]*)\s*[(:]", line)
        if m and not re.match(r"^\s+[a-z_]\w*\s*:", line):   # `  kind: ...` is an attribute, not a name
            out.append((ln, m.group(1)))
            parts = m.group(1).split(".")
            while len(parts) > 1 and parts[-1][0].islower():    # `X.fit(` then `  .poses(`: methods of X
                parts.pop()
            last = ".".join(parts)
            for extra in re.findall(r";\s*([A-Za-z_][\w.]*)\(", line):
                out.append((ln, extra))
        elif last and line.lstrip().startswith("."):
            out += [(ln, f"{last}.{meth}") for meth in re.findall(r"(?:^|;)\s*\.(\w+)", line.strip())]
    return out


def _findings(doc: str) -> list[str]:
    text = (DOCS / doc).read_text(encoding="utf-8")
    spans, blocks = _spans(text)
    bad = []
    tests = {n.name for p in (ROOT / "tests").glob("test_*.py")
             for n in ast.parse(p.read_text(encoding="utf-8")).body if isinstance(n, ast.FunctionDef)}
    for ln, span in spans:
        span = span.strip()
        if PATH.match(span) and "/" in span and span.split("/")[0] in FOLDERS:
            if not (ROOT / span).exists():
                bad.append(f"docs/{doc}:{ln}: `{span}`: no such file or folder")
        elif re.fullmatch(r"test_\w+", span):
            if span not in tests:
                bad.append(f"docs/{doc}:{ln}: `{span}`: no such test in tests/")
        elif DOTTED.match(span):
            why = resolve(span)
            if why:
                bad.append(f"docs/{doc}:{ln}: `{span}`: {why}")
    for ln, name in _block_names(blocks):
        if "." in name:
            why = resolve(name)
        else:
            why = None if name in _top_level_names() else "defined at no module's top level"
        if why:
            bad.append(f"docs/{doc}:{ln}: code block names {name}: {why}")
    return bad


def test_every_name_the_design_docs_give_exists():
    bad = [b for doc in CHECKED_DOCS for b in _findings(doc)]
    assert not bad, ("names in the design docs that do not exist (rename them in the doc, or write a "
                     "file field or another library's name so that it is not a dotted name):\n  "
                     + "\n  ".join(bad))


def test_every_package_is_named_in_design_md():
    text = (DOCS / "design.md").read_text(encoding="utf-8")
    packages = sorted(str(p.parent.relative_to(ROOT).as_posix()) for pkg in PACKAGES
                      for p in (ROOT / pkg).rglob("__init__.py"))
    missing = [p for p in packages if f"`{p}/`" not in text]
    assert not missing, ("packages design.md does not name (as `path/`, with a line on what each holds): "
                         + ", ".join(missing))


def test_the_data_flow_picture_is_shown_and_names_what_exists():
    design = (DOCS / "design.md").read_text(encoding="utf-8")
    assert "](data-flow.svg)" in design, "docs/design.md does not show docs/data-flow.svg"
    svg = ET.parse(DOCS / "data-flow.svg").getroot()
    text = " ".join(t.text or "" for t in svg.iter("{http://www.w3.org/2000/svg}text"))
    named = set(re.findall(rf"\b(?:{'|'.join(PACKAGES)})/[\w./]*[\w/]", text))
    assert len(named) > 10, f"docs/data-flow.svg names only {sorted(named)}"
    missing = sorted(p for p in named if not (ROOT / p).exists())
    assert not missing, "docs/data-flow.svg names files or folders that do not exist: " + ", ".join(missing)


def test_house_rules_are_numbered_one_to_nine():
    text = (DOCS / "house-rules.md").read_text(encoding="utf-8")
    numbers = [int(n) for n in re.findall(r"^## (\d+)\. ", text, re.MULTILINE)]
    assert numbers == list(range(1, 10)), f"docs/house-rules.md's rules are numbered {numbers}, expected 1 to 9"
    enforced = text.count("*Enforced by:*")
    assert enforced == 9, f"docs/house-rules.md: {enforced} rules say what enforces them, expected all 9"


def _text_files():
    for p in sorted(ROOT.rglob("*")):
        rel = p.relative_to(ROOT)
        if (rel.parts[0] in (".git", ".venv") or rel.parts[0].endswith(".egg-info") or not p.is_file()
                or "__pycache__" in rel.parts):
            continue
        if p.suffix in TEXT_SUFFIXES or p.name == "run":
            yield rel, p.read_text(encoding="utf-8", errors="replace")


def cited_rules(text: str):
    """(line number, rule numbers, the citation points at docs/house-rules.md) of every citation in text."""
    lines = text.splitlines()
    for i, line in enumerate(lines):
        for m in RULE_CITE.finditer(line):
            numbers = [int(n) for n in re.findall(r"\d+", m.group(1))]
            near = line[m.end():] + " " + (lines[i + 1] if i + 1 < len(lines) else "")
            yield i + 1, numbers, "house-rules.md" in near


def test_every_house_rule_cited_exists_and_points_at_the_rules():
    bad = []
    for rel, text in _text_files():
        for ln, numbers, points in cited_rules(text):
            wrong = [n for n in numbers if not 1 <= n <= 9]
            if wrong:
                bad.append(f"{rel.as_posix()}:{ln}: house rule {wrong} (the rules are 1 to 9, docs/house-rules.md)")
            if not points and rel.as_posix() != "docs/house-rules.md":
                bad.append(f"{rel.as_posix()}:{ln}: cites a house rule without naming docs/house-rules.md after it")
    assert not bad, "house rule citations:\n  " + "\n  ".join(bad)


def test_the_checks_find_what_is_wrong():
    assert resolve("calibration.glove.apply.apply_calibration") is None
    assert resolve("calibration.apply.apply_calibration")            # the old home is gone
    assert resolve("session_store.SessionStore") is None
    assert resolve("MarkerData.mirrored()") is None
    assert resolve("MarkerData.no_such_method")
    assert resolve("session.json") is None and resolve("os.replace") is None
    assert resolve("handcal.app.cli.main:main") is None
    house = "house"                                     # so that this file cites no rule itself
    cites = list(cited_rules(f"see {house} rule 5 (docs/house-rules.md)\n{house} rules 2 and 12\n"))
    assert cites == [(1, [5], True), (2, [2, 12], False)]
