"""The documentation's pointers into the code stay true: every test a page names
(``tests/test_x.py::test_name``, the verifying test of a deviation) exists, and no
file of the repository refers to documents outside it.

Independent route: the test files' syntax trees and the repository's files, read
as text, against the pages' references."""

from __future__ import annotations

import ast
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The internal notes the project was written from (spelled in parts, so that this
#: file does not name them itself).
NOTES = ("EQUATIONS", "CONTROL", "DESIGN", "PITFALLS", "ROBUST", "ENGINES", "STYLE")
OUTSIDE = (*(f"{n}.md" for n in NOTES), "../" + "shared")


def test_every_test_a_page_names_exists():
    pages = [p for p in (ROOT / "docs").rglob("*.md") if "_build" not in p.parts]
    refs = {
        (page.name, m.group(1), m.group(2))
        for page in pages
        for m in re.finditer(r"tests/(test_\w+)\.py(?:::(\w+))?", page.read_text())
    }
    assert len(refs) > 20
    missing = []
    for page, module, name in sorted(refs, key=str):
        path = ROOT / "tests" / f"{module}.py"
        if not path.is_file():
            missing.append((page, module, name))
            continue
        defined = {n.name for n in ast.walk(ast.parse(path.read_text())) if
                   isinstance(n, ast.FunctionDef)}  # fmt: skip
        if name and name not in defined:
            missing.append((page, module, name))
    assert not missing, missing


def test_nothing_refers_to_documents_outside_the_repository():
    files = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    hits = []
    for name in files:
        path = ROOT / name
        if path.suffix in (".png", ".parquet", ".svg", ".inv", ".fmu") or name == __file__:
            continue
        if path.resolve() == Path(__file__).resolve():
            continue
        try:
            text = path.read_text()
        except (UnicodeDecodeError, OSError):
            continue
        hits += [(name, word) for word in OUTSIDE if word in text]
    assert not hits, hits
