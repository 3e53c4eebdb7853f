"""Each placement is stored with the options it was searched with, and review says them."""

from __future__ import annotations

from tui_scenes import SEARCH_OPTIONS, demo_sets

from teachbot.cli import main
from teachbot.geometry import load_model
from teachbot.imitation import SearchOptions
from teachbot.store import Store
from teachbot.teaching import TeachingSession
from teachbot.tui import TeachBackend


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
