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
