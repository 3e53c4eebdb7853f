"""`SessionRows`: reading back the teaching sessions of the `Store` (DESIGN.md §8).

A mixin of `teachbot.store.database.Store`, which supplies ``connection``, ``query`` and
its lock; the sessions are written by `teachbot.teaching`.
"""

from __future__ import annotations

import json
from typing import Any

from teachbot.errors import InputError


class SessionRows:
    """The session readers of `Store`: a session's row, its queries and its results."""

    def session_row(self, session_id: int) -> dict[str, Any]:
        """A session's row as a dict (``demos`` parsed)."""
        with self._lock:
            cursor = self.connection.execute("SELECT * FROM sessions WHERE id = ?", (session_id,))
            row = cursor.fetchone()
            names = [d[0] for d in cursor.description]
        if row is None:
            raise InputError(f"no session with id {session_id}")
        data = dict(zip(names, row, strict=True))
        data["demos"] = json.loads(data["demos"])
        return data

    def session_ids(self) -> list[int]:
        return [r[0] for r in self.query("SELECT id FROM sessions ORDER BY id")]

    def queries(self, session_id: int) -> list[dict[str, Any]]:
        """A session's queries in asking order."""
        with self._lock:
            cursor = self.connection.execute(
                "SELECT position, demo_index, scene_id, rank, distance, answer, answered_at"
                " FROM queries WHERE session_id = ? ORDER BY position",
                (session_id,),
            )
            names = [d[0] for d in cursor.description]
            return [dict(zip(names, row, strict=True)) for row in cursor.fetchall()]

    def results(self, session_id: int) -> list[dict[str, Any]]:
        """A session's imitation results, oldest first."""
        with self._lock:
            cursor = self.connection.execute(
                "SELECT id, metric_id, reference_model, object_model, pose, loss, collision_free,"
                " score, created, scene_id, search_options FROM results"
                " WHERE session_id = ? ORDER BY id",
                (session_id,),
            )
            names = [d[0] for d in cursor.description]
            rows = [dict(zip(names, row, strict=True)) for row in cursor.fetchall()]
        for row in rows:
            row["pose"] = json.loads(row["pose"])
            row["search_options"] = _json_or_none(row["search_options"])
            row["collision_free"] = (
                None if row["collision_free"] is None else bool(row["collision_free"])
            )
        return rows


def _json_or_none(text: str | None) -> Any:
    """A stored JSON value; None when absent or unreadable (review shows "not recorded")."""
    if text is None:
        return None
    try:
        return json.loads(text)
    except ValueError:
        return None
