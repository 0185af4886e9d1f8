"""The one-way flow of docs/architecture.md, enforced on the import statements of every module.

markup + lexicon -> synthesis -> stimuli -> (manifest) -> study_app -> (export) -> analysis: a
package may import only the packages its layer allows. ``common`` (the input-error type, the TOML
reader, the constraint tables) is below them all and imports only the standard library. The study
app knows clips only through the manifest, so it imports neither ``stimuli`` nor ``synthesis``;
its dashboard may call ``analysis``, which calls nobody.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
OURS = {"common", "synthesis", "stimuli", "study_app", "analysis", "gesturelab"}
ALLOWED = {
    "common": set(),
    "synthesis": {"common"},
    "stimuli": {"common", "synthesis"},
    "analysis": {"common"},
    "study_app": {"common", "analysis"},
    "gesturelab": OURS - {"gesturelab"},
}


def imported_packages(path: Path) -> set[str]:
    """Top-level names of every absolute import in a module (relative ones stay in the package)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_a_package_imports_only_the_layers_below_it(package: str) -> None:
    bad = []
    for f in sorted((ROOT / package).rglob("*.py")):
        for name in imported_packages(f) & OURS - {package} - ALLOWED[package]:
            bad.append(f"{f.relative_to(ROOT)} imports {name}")
    assert not bad, "\n".join(bad)


def test_common_needs_only_the_standard_library() -> None:
    for f in sorted((ROOT / "common").rglob("*.py")):
        outside = {n for n in imported_packages(f) - {"common"} if n not in sys.stdlib_module_names}
        assert not outside, f"{f.relative_to(ROOT)} imports {sorted(outside)}"


def test_the_check_sees_a_forbidden_import(tmp_path: Path) -> None:
    f = tmp_path / "m.py"
    f.write_text("import os\nfrom stimuli.design import load_design\nfrom . import x\n")
    assert imported_packages(f) == {"os", "stimuli"}
