"""Every key a file format declares is documented on its page: a key added to a table without a
word in the docs fails here, not in a researcher's hands."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from analysis.exclude import EXCLUSIONS
from common.spec import Table
from stimuli.design import DESIGN
from study_app.config import STUDY_CONFIG
from synthesis.agents import AGENT_FILE

DOCS = Path(__file__).resolve().parents[2] / "docs"


def keys(table: Table, prefix: str = "") -> list[str]:
    """Every named key of a table and of its named sub-tables (free-form keys excluded)."""
    out = []
    for name, spec in table.fields.items():
        out.append(prefix + name)
        if isinstance(spec, Table):
            out.extend(keys(spec, f"{prefix}{name}."))
    return out


@pytest.mark.parametrize(("table", "page", "skip"), [
    (DESIGN, "design-format.md", set()),
    (STUDY_CONFIG, "study-config.md", {"texts.", "options.", "explanations."}),
    (EXCLUSIONS, "study-config.md", set()),
    (AGENT_FILE, "model.md", {"expressivity."}),
])
def test_every_declared_key_is_documented(table: Table, page: str, skip: set[str]) -> None:
    text = (DOCS / page).read_text(encoding="utf-8")
    missing = []
    for dotted in keys(table):
        if any(dotted.startswith(s) for s in skip):
            continue
        leaf = dotted.rsplit(".", 1)[-1]
        if not re.search(rf"`{re.escape(leaf)}`|\b{re.escape(leaf)}\s*=|\[{re.escape(leaf)}[\].]", text):
            missing.append(dotted)
    assert not missing, f"{page} does not document: {', '.join(missing)}"
