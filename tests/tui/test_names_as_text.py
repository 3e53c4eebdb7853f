"""The review screens show names with markup or escapes as text (no crash, no raw escapes)."""

from __future__ import annotations

from tui_helpers import run_async, settle

from teachbot.store import Store
from teachbot.store.schema import now

RELATION = "[/]on [b]top"
TEACHER = "\x1b]0;title\x07[@click=app.quit]eve[/]"


def _add_session(db_path) -> None:
    with Store.open(db_path, create=False) as store:
        store.execute(
            "INSERT INTO sessions(uid, relation, teacher, status, started, neighbours, preset,"
            " leaf) VALUES ('odd', ?, ?, 'finished', ?, 8, 'iros2017', 0.03)",
            (RELATION, TEACHER, now()),
        )


@run_async
async def test_review_shows_markup_names_as_text(make_app, db_path):
    _add_session(db_path)
    app = make_app(review=True)
    async with app.run_test(size=(100, 24)) as pilot:
        await settle(pilot)
        table = app.screen.query_one("#session-table")
        assert table.row_count == 1
        details = str(app.screen.query_one("#session-details").render())
        assert "'[/]on [b]top' taught by [@click=app.quit]eve[/]" in details
        assert "\x1b" not in details and "\x07" not in details
        await pilot.press("enter")
        await settle(pilot)
        lines = str(app.screen.query_one("#detail-lines").render())
        assert "[/]on [b]top" in lines
    assert app.return_code in (None, 0)
