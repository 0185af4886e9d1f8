"""The shared fixtures work: a real Chromium page and a real PostgreSQL round trip."""

import sqlalchemy as sa

from gesturelab.cli import SUBCOMMANDS, main


def test_chromium_renders_a_page(browser):
    page = browser.new_page()
    page.set_content("<h1 id='t'>gesturelab</h1>")
    assert page.inner_text("#t") == "gesturelab"
    page.close()


def test_postgres_round_trip(postgres_url):
    eng = sa.create_engine(postgres_url)
    with eng.begin() as c:
        c.execute(sa.text("CREATE TABLE t (x int)"))
        c.execute(sa.text("INSERT INTO t VALUES (41), (1)"))
        assert c.execute(sa.text("SELECT sum(x) FROM t")).scalar() == 42
    eng.dispose()


def test_cli_lists_every_contract_subcommand():
    for name in ["lexicon", "synth", "features", "stimuli", "serve", "export", "analyze", "demo"]:
        assert name in SUBCOMMANDS
    assert main.name == "main"


def test_the_repository_stands_alone():
    """No tracked file points outside the repository for its rules or contracts: a clone has only
    the repository, so docs/reference.md and docs/contracts.md are the ones cited."""
    import subprocess
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    files = subprocess.run(["git", "ls-files", "-z"], cwd=root, capture_output=True, check=True,
                           text=True).stdout.split("\0")
    outside = ("shared/" + "REFERENCE.md", "shared/" + "CONTRACTS.md", "../" + "shared")
    hits = []
    for name in filter(None, files):
        path = root / name
        if not path.is_file():
            continue
        text = path.read_bytes().decode("utf-8", errors="replace")
        hits += [f"{name}: {o}" for o in outside if o in text]
    assert not hits, hits
    for doc in ("docs/reference.md", "docs/contracts.md"):
        assert (root / doc).is_file()
