"""Reports of stored teaching sessions for ``teachbot sessions list`` / ``show``.

Read-only: they work on sessions in any state, including one being answered by another
process right now.
"""

from __future__ import annotations

from typing import Any

from teachbot.store.database import Store


def placement_summary(store: Store, session_id: int) -> list[dict[str, Any]]:
    """A session's scored placements (`teachbot.placements`): scene, score, labels added."""
    out = []
    for result_id, scene_id, score in store.query(
        "SELECT id, scene_id, score FROM results WHERE session_id = ? AND scene_id IS NOT NULL"
        " ORDER BY id",
        (session_id,),
    ):
        labels = store.query(
            "SELECT y, COUNT(*) FROM labels WHERE session_id = ? AND source = 'teacher'"
            " AND (scene_a = ? OR scene_b = ?) GROUP BY y",
            (session_id, scene_id, scene_id),
        )
        out.append(
            {
                "result_id": result_id,
                "scene_id": scene_id,
                "score": score,
                "labels": {f"y={y}": count for y, count in labels},
            }
        )
    return out


def _answer_counts(store: Store, session_id: int) -> dict[str, int]:
    counts = dict(
        store.query(
            "SELECT COALESCE(answer, 'unanswered'), COUNT(*) FROM queries WHERE session_id = ?"
            " GROUP BY answer",
            (session_id,),
        )
    )
    return {key: counts.get(key, 0) for key in ("yes", "no", "skipped", "unanswered")}


def session_summary(store: Store, session_id: int) -> dict[str, Any]:
    """One line of ``teachbot sessions list``.

    ``answered`` counts yes and no answers (not skips); ``eps_nn`` is yes / answered so far
    (the decided value once decided), ``None`` before any answer.
    """
    row = store.session_row(session_id)
    counts = _answer_counts(store, session_id)
    answered = counts["yes"] + counts["no"]
    eps_nn = (
        row["eps_nn"]
        if row["eps_nn"] is not None
        else (counts["yes"] / answered if answered else None)
    )
    return {
        "id": row["id"],
        "relation": row["relation"],
        "teacher": row["teacher"],
        "status": row["status"],
        "started": row["started"],
        "queries": sum(counts.values()),
        "answered": answered,
        "eps_nn": eps_nn,
        "decision": row["decision"],
    }


def session_report(store: Store, session_id: int) -> dict[str, Any]:
    """Everything about a session, for ``teachbot sessions show``."""
    row = store.session_row(session_id)
    summary = session_summary(store, session_id)
    demos = []
    for index, scene_id in enumerate(row["demos"]):
        scene = store.scene(scene_id)
        demos.append(
            {
                "index": index,
                "scene_id": scene_id,
                "name": scene.name,
                "reference": scene.reference.model,
                "object": scene.object.model,
                "scene": scene.to_json(),
            }
        )
    names = dict(store.query("SELECT id, name FROM scenes"))
    relations = dict(store.query("SELECT id, relation FROM scenes"))
    queries = [
        {
            "index": q["position"],
            "demo_index": q["demo_index"],
            "scene_id": q["scene_id"],
            "scene": names[q["scene_id"]],
            "scene_relation": relations[q["scene_id"]],
            "rank": q["rank"],
            "distance": q["distance"],
            "answer": q["answer"],
            "answered_at": q["answered_at"],
        }
        for q in store.queries(session_id)
    ]
    metric_id = None
    if row["decision"] == "prior":
        metric_id = row["prior_metric_id"]
    elif row["decision"] == "local":
        metric_id = row["local_metric_id"]
    metric = None
    if metric_id is not None:
        info = store.metric_info(metric_id)
        metric = {
            "id": info.id,
            "kind": info.kind,
            "is_prior": info.is_prior,
            "preset": info.preset,
            "parameters": info.parameters,
            "note": info.note,
            "created": info.created,
        }
    results = store.results(session_id)
    labels = dict(
        store.query(
            "SELECT source, COUNT(*) FROM labels WHERE session_id = ? GROUP BY source",
            (session_id,),
        )
    )
    return {
        **summary,
        "uid": row["uid"],
        "ended": row["ended"],
        "neighbours": row["neighbours"],
        "preset": row["preset"],
        "counts": _answer_counts(store, session_id),
        "demos": demos,
        "queries": queries,
        "prior_metric_id": row["prior_metric_id"],
        "local_metric_id": row["local_metric_id"],
        "metric": metric,
        "results": results,
        "score": results[-1]["score"] if results else None,
        "labels": labels,
        "placements": placement_summary(store, session_id),
    }
