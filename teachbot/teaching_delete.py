"""Deleting a teaching session (``teachbot sessions delete``): its rows, and the demos and
local metric no other session uses."""

from __future__ import annotations

import json
from dataclasses import dataclass

from teachbot.store import Store


@dataclass(frozen=True)
class Deleted:
    """What `delete_session` removed (row counts by kind)."""

    session_id: int
    relation: str
    queries: int
    labels: int
    results: int
    demos: int
    metrics: int


def delete_session(store: Store, session_id: int) -> Deleted:
    """Remove a session: its queries and answers, labels, results, local metric, and the demos
    no other session uses.  One transaction; a retrain afterwards no longer sees any of it.

    A demo scene another session shows (as a demo or a query), or that another session's
    labels use, stays (it passes to the oldest such session when it was this one's).
    """
    row = store.session_row(session_id)  # InputError when there is no such session
    others = [
        (sid, json.loads(demos))
        for sid, demos in store.query("SELECT id, demos FROM sessions WHERE id != ?", (session_id,))
    ]
    own_scenes = [
        r[0] for r in store.query("SELECT id FROM scenes WHERE session_id = ?", (session_id,))
    ]
    with store.transaction() as db:
        queries = db.execute("DELETE FROM queries WHERE session_id = ?", (session_id,)).rowcount
        db.execute("DELETE FROM answer_log WHERE session_id = ?", (session_id,))
        labels = db.execute("DELETE FROM labels WHERE session_id = ?", (session_id,)).rowcount
        results = db.execute("DELETE FROM results WHERE session_id = ?", (session_id,)).rowcount
        removed = 0
        for scene_id in own_scenes:
            users = [sid for sid, demos in others if scene_id in demos]
            users += [
                r[0]
                for r in db.execute(
                    "SELECT session_id FROM queries WHERE scene_id = ?"
                    " UNION SELECT session_id FROM labels WHERE scene_a = ? OR scene_b = ?",
                    (scene_id, scene_id, scene_id),
                ).fetchall()
                if r[0] is not None
            ]
            if users:
                db.execute("UPDATE scenes SET session_id = ? WHERE id = ?", (min(users), scene_id))
                continue
            db.execute("DELETE FROM descriptors WHERE scene_id = ?", (scene_id,))
            db.execute("DELETE FROM labels WHERE scene_a = ? OR scene_b = ?", (scene_id, scene_id))
            db.execute("DELETE FROM scenes WHERE id = ?", (scene_id,))
            removed += 1
        # the studies of its placements (`teachbot.study`) go with it
        db.execute(
            "DELETE FROM study_placements WHERE study_id IN"
            " (SELECT id FROM studies WHERE session_id = ?)",
            (session_id,),
        )
        db.execute("DELETE FROM studies WHERE session_id = ?", (session_id,))
        db.execute("DELETE FROM sessions WHERE id = ?", (session_id,))
        metrics = 0
        local = row["local_metric_id"]
        if local is not None:
            shared = db.execute(
                "SELECT COUNT(*) FROM sessions WHERE local_metric_id = ? OR prior_metric_id = ?",
                (local, local),
            ).fetchone()[0]
            used = db.execute(
                "SELECT COUNT(*) FROM results WHERE metric_id = ?", (local,)
            ).fetchone()[0]
            prior = db.execute("SELECT is_prior FROM metrics WHERE id = ?", (local,)).fetchone()
            if not shared and not used and prior is not None and not prior[0]:
                metrics = db.execute("DELETE FROM metrics WHERE id = ?", (local,)).rowcount
    return Deleted(session_id, row["relation"], queries, labels, results, removed, metrics)
