"""Each placement is stored with the options it was searched with, and review says them
(on one line at 80 columns)."""

from __future__ import annotations

from tui_helpers import assert_nothing_cut, press, run_async, settle
from tui_scenes import SEARCH_OPTIONS, demo_sets

from teachbot.cli import main
from teachbot.geometry import load_model
from teachbot.imitation import SearchOptions
from teachbot.store import Store
from teachbot.teaching import TeachingSession
from teachbot.tui import TeachBackend
from teachbot.tui.records import PartsLine
from teachbot.tui.screens.review import ReviewScreen
from teachbot.tui.screens.session_detail import SessionDetailScreen
from teachbot.tui.widgets import FitLines


def _placed_session(store: Store, options: SearchOptions) -> TeachingSession:
    session = TeachingSession.start(store, "high above", "ada", demo_sets()[0].scenes, 3)
    while session.current is not None:
        session.answer(True)
    session.decide()
    result = session.imitate(
        load_model("builtin:tui_small_box"), load_model("builtin:tui_cup"), options
    )
    assert result.poses and session.state == "placed"
    return session


def test_the_options_are_stored_with_the_result_and_shown(db_path, capsys):
    options = SEARCH_OPTIONS.replace(require_support=True, upright_yaws=1)
    with Store.open(db_path, create=False) as store:
        session = _placed_session(store, options)
        stored = store.results(session.id)[-1]["search_options"]
        # The session's own preset and leaf are what the search used.
        expected = options.replace(preset=session.preset, leaf=session.leaf)
        assert SearchOptions.from_json(stored) == expected
        lines = TeachBackend(store).session_lines(session.id)
    assert any("searched with" in line and "upright_yaws=1" in line for line in lines)
    try:
        main(["sessions", "show", str(session.id), "--db", str(db_path)])
    except SystemExit as exc:
        assert exc.code in (0, None)
    out = capsys.readouterr().out
    assert "searched with the paper's search with" in out
    assert "require_support=True" in out and "upright_yaws=1" in out


def test_results_stored_before_the_options_say_so(db_path):
    with Store.open(db_path, create=False) as store:
        session = _placed_session(store, SEARCH_OPTIONS)
        with store.transaction() as db:
            db.execute(
                "UPDATE results SET search_options = NULL WHERE session_id = ?", (session.id,)
            )
        lines = TeachBackend(store).session_lines(session.id)
    assert "searched with search options not recorded" in lines


@run_async
async def test_review_shows_the_options_on_one_line_at_80x24(make_app, db_path):
    options = SEARCH_OPTIONS.replace(upright_yaws=1)  # with the grid: 97 characters
    with Store.open(db_path, create=False) as store:
        session = _placed_session(store, options)
        session.score(1.0)
        session.finish()
    app = make_app(review=True)
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(pilot)
        for screen_type, key, widget_id in (
            (ReviewScreen, None, "#session-details"),
            (SessionDetailScreen, "enter", "#detail-lines"),
        ):
            if key:
                await press(pilot, key)
            assert isinstance(app.screen, screen_type)
            details = app.screen.query_one(widget_id, FitLines)
            shown = str(details.render()).splitlines()
            assert details.region.height == len(details.lines) == len(shown)  # none wrapped
            assert_nothing_cut(app.screen)
            searched = next(line for line in shown if line.startswith("searched with"))
            # every option stays in view; the longest value (the grid) is shortened
            grid, *rest = searched.removeprefix("searched with ").split(", ")
            assert grid.startswith("grid x") and "…" in grid and grid.endswith("step 0.05")
            assert rest == ["rotations=2", "top=2", "upright_yaws=1"]


def test_a_parts_line_shortens_its_longest_parts_first():
    line = PartsLine("searched with ", ["g" * 40, "h" * 30, "top=2"])
    assert line == "searched with " + ", ".join(line.parts) and len(line) == 93
    assert line.fit(93) == line and line.fit(200) == line
    fitted = line.fit(78)  # 15 too many: the 40 and the 30 shortened to 28 and 27
    head, g, h, top = fitted[:14], *fitted[14:].split(", ")
    assert len(fitted) == 78 and head == "searched with " and top == "top=2"
    assert (g, h) == ("g" * 14 + "…" + "g" * 13, "h" * 13 + "…" + "h" * 13)
    assert len(line.fit(30)) == 30 and "…" in line.fit(30)  # parts at their shortest: the line


def test_shortening_counts_terminal_cells_not_characters():
    """A wide character (東) takes two cells: a shortened line never overflows its width."""
    from rich.cells import cell_len
    from rich.text import Text

    from teachbot.tui.records import middle_ellipsis
    from teachbot.tui.widgets import _fit

    name = "東京の台所 kitchen 東京の台所"  # 29 cells in 19 characters
    assert cell_len(name) == 29 and len(name) == 19
    for width in range(1, 40):
        short = middle_ellipsis(name, width)
        assert cell_len(short) <= width
        assert short == name if width >= 29 else "…" in short
        styled = _fit(Text.from_markup(f"[b]{name}[/b]"), width)
        assert styled.cell_len <= width and styled.plain == short
    assert middle_ellipsis(name, 11) == "東京…台所"  # 9 cells: the next 東 or の would not fit
    line = PartsLine("searched with ", ["東" * 30, "h" * 30, "top=2"])
    assert cell_len(line.fit(40)) <= 40 and line.fit(40).endswith(", top=2")
