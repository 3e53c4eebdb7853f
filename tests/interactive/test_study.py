"""`teachbot study`: a whole study driven with keys, blind until the report (issue 16)."""

from __future__ import annotations

import asyncio
import html
import json
import re

import pytest

from teachbot.cli import main
from teachbot.errors import InputError
from teachbot.imitation import Grid, SearchOptions
from teachbot.metrics import DISPLAY_NAMES, METRIC_NAMES
from teachbot.store import Store
from teachbot.study import Study, plan_placements, score_statistics, study_report
from teachbot.teaching import TeachingSession
from teachbot.tui.screens.study import StudyApp, StudyReportScreen, StudyScreen
from tests.interactive.conftest import RELATION

METHODS = ("euclidean", "chi2", "lmnn")
FAST_SEARCH = SearchOptions(
    grid=Grid(step=0.05), rotations=2, require_support=True, match_tilt=True
)
NAMES = {*METRIC_NAMES, *DISPLAY_NAMES.values(), "metric"}


def _decided_session(store, setup) -> TeachingSession:
    session = TeachingSession.start(store, RELATION, "pilot", setup.demos, descriptors=setup.demo_X)
    while (query := session.current) is not None:
        session.answer(query.scene.relation == RELATION)
    session.decide()
    return session


def _screen_text(app) -> str:
    """Everything the terminal shows, as text."""
    svg = app.export_screenshot()
    text = html.unescape(re.sub(r"<[^>]+>", " ", svg.split("</style>")[-1]))
    return re.sub(r"\s+", " ", text)


def _names_on(text: str) -> set[str]:
    return {n for n in NAMES if re.search(rf"(?<![\w-]){re.escape(n)}(?![\w-])", text, re.I)}


def _study(store, setup, seed: int = 3) -> Study:
    session = _decided_session(store, setup)
    placements = plan_placements(
        store, session.id, setup.reference, setup.object, METHODS, search_options=FAST_SEARCH
    )
    assert set(placements) == set(METHODS)
    return Study.create(
        store, session.id, setup.reference, setup.object, placements, teacher="pilot", seed=seed
    )


def test_pilot_runs_a_whole_study_blind_and_the_report_matches(setup, database, capsys):
    keys = [("y", "g"), ("h",), ("n", "w")]  # position → keys pressed
    given = [(1.0, True), (0.5, None), (0.0, False)]
    with Store.open(database, create=False) as store:
        study = _study(store, setup)
        hidden = [r[0] for r in store.query(
            "SELECT method FROM study_placements WHERE study_id = ? ORDER BY position", (study.id,)
        )]  # fmt: skip
        assert sorted(hidden) == sorted(METHODS)
        app = StudyApp(study, "iros2017")

        async def drive() -> str:
            async with app.run_test(size=(100, 30)) as pilot:
                await pilot.pause()
                for position, pressed in enumerate(keys):
                    assert isinstance(app.screen, StudyScreen)
                    text = _screen_text(app)
                    assert f"Placement {position + 1} of 3" in text
                    assert _names_on(text) == set(), text  # blind
                    for key in pressed:
                        await pilot.press(key)
                        await pilot.pause()
                        if isinstance(app.screen, StudyScreen):
                            assert _names_on(_screen_text(app)) == set()
                await pilot.pause()
                assert isinstance(app.screen, StudyReportScreen)
                return _screen_text(app)

        report_text = asyncio.run(drive())
        for method in METHODS:
            assert DISPLAY_NAMES[method] in report_text
        revealed = study.reveal()
        assert [r["method"] for r in revealed] == hidden
        assert [(r["score"], r["human"]) for r in revealed] == given
        expected = {m: score for m, (score, _) in zip(hidden, given, strict=True)}
        report = study_report(store)
    assert report["studies"] == 1
    assert {row["kind"]: (row["mean"], row["n"]) for row in report["methods"]} == {
        m: (s, 1) for m, s in expected.items()
    }
    assert report["human"] == 0.5  # one yes, one no, one unanswered
    main(["study", "report", "--json", "--db", str(database)])
    assert json.loads(capsys.readouterr().out) == report


def test_order_is_random_per_study_and_scores_aggregate(setup, database):
    with Store.open(database, create=False) as store:
        orders, scores = set(), {m: [] for m in METHODS}
        for seed in range(4):
            study = _study(store, setup, seed=seed)
            assert study.current.scene is not None
            with pytest.raises(InputError, match="hidden"):
                study.reveal()
            for position in range(3):
                study.score([1.0, 0.5, 0.0][(position + seed) % 3])
            shown = study.reveal()
            orders.add(tuple(r["method"] for r in shown))
            for row in shown:
                scores[row["method"]].append(row["score"])
            with pytest.raises(InputError, match="finished"):
                study.score(1.0)
        assert len(orders) > 1  # not one fixed order
        report = {row["kind"]: row for row in study_report(store)["methods"]}
        for method, values in scores.items():
            assert {k: report[method][k] for k in ("mean", "sem", "n")} == score_statistics(values)


def test_bad_scores_are_refused(setup, database):
    with Store.open(database, create=False) as store:
        study = _study(store, setup)
        for bad in (2, 0.7, True, "1"):
            with pytest.raises(InputError):
                study.score(bad)
        with pytest.raises(InputError):
            study.score(1.0, human="yes")
        assert study.current.position == 0


def test_study_command_refuses_bad_input_and_reports_nothing_yet(database, capsys):
    for argv in (
        ["study", "--db", str(database), "--metrics", "nope"],
        ["study", "--db", str(database)],  # no session has finished its queries
    ):
        with pytest.raises(SystemExit) as exit_info:
            main(argv)
        assert exit_info.value.code == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
    main(["study", "report", "--json", "--db", str(database)])
    payload = json.loads(capsys.readouterr().out)
    assert payload == {"judge": "people", "studies": 0, "methods": [], "human": None}
