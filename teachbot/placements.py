"""Scored placements become knowledge: a scene of the database with labels (issue 16).

A placement the teacher scored is the most telling label the robot can get: it is exactly
where the metric and the search decided something about new objects.  So every scored
placement is stored as a scene (source ``placement``, the session's id) and labelled against
the session's demos with the teacher's source:

* good (1) → y = 1 to every demo, to every neighbour the teacher said yes to and to the
  scenes of D that carry the session's relation (they all show it; `placement_partners`),
  and the scene carries the session's relation;
* wrong (0) → y = 0 to them (a hard negative: the metric ranked it first);
* half (0.5) → the scene is stored without labels and without a relation.

`weigh_placements` gives these labels `PLACEMENT_WEIGHT` times the weight of a dataset
label in a fit (`teachbot retrain` and the generalization experiment's retrain use it; a
session's local metric, re-learned after a scored placement, weighs its pairs the same,
`weigh_last`): a handful of them must move a map fitted on hundreds of scenes.

Scoring again replaces the previous labels.  Like the demos, the scene joins the database D
when its session is finished (`Store.scene_ids`), so `teachbot retrain` learns from its
labels; within the session, `TeachingSession.local_problem` adds it to D* (good as a yes,
wrong as a no), so placing again pushes the next search away from a wrong placement.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from teachbot.errors import InputError
from teachbot.geometry import DEFAULT_LEAF, Pose
from teachbot.scene import Placement, Scene
from teachbot.store import Store

if TYPE_CHECKING:
    from teachbot.metrics.labels import Labels

PLACEMENT_SOURCE = "placement"
GOOD, HALF, WRONG = 1.0, 0.5, 0.0
SCORES = (WRONG, HALF, GOOD)
#: The weight of a scored placement's labels in a fit (`weigh_placements`; dataset labels
#: and answers weigh 1); chosen with ``teachbot eval generalize --feedback`` on dev seeds
#: (README, "Learning from scored placements").
PLACEMENT_WEIGHT = 30.0
#: Label a placement against the scenes of D that carry the session's relation too (at
#: most `RELATION_PARTNERS` of them, the latest), not only the demos and yes-neighbours.
LABEL_RELATION_SCENES = True
RELATION_PARTNERS = 100


def label_of_score(score: float) -> int | None:
    """The similarity label a score gives the placed scene and the demos (half: none)."""
    if isinstance(score, bool) or score not in SCORES:
        raise InputError(f"a score is 0, 0.5 or 1, got {score!r}")
    return None if score == HALF else int(score)


def placement_scene(
    reference_spec: str, object_spec: str, pose: Pose, name: str = "placement"
) -> Scene:
    """The scene of a placement: the reference upright at the origin, the object at ``pose``.

    This is the frame the pose search works in (`teachbot.imitation.search_pose`).
    """
    return Scene(
        name=name,
        reference=Placement(reference_spec, Pose.identity()),
        object=Placement(object_spec, pose),
        source=PLACEMENT_SOURCE,
    )


def _pose_from_json(data: dict[str, Any]) -> Pose:
    return Pose(np.asarray(data["translation"], float), np.asarray(data["rotation"], float))


def record_scored_placement(
    store: Store,
    session_id: int,
    result_id: int,
    score: float,
    demo_ids: Sequence[int],
    relation: str,
    preset: str,
    leaf: float = DEFAULT_LEAF,
) -> int:
    """Store result ``result_id`` as a scene and label it by ``score`` against the demos and
    the neighbours the teacher said yes to.

    The scene is created on the first score and relabelled on later ones.  Its descriptor is
    cached under the session's preset, so the session's local metric can use it at once.

    Returns
    -------
    int
        The placement's scene id.
    """
    y = label_of_score(score)
    rows = store.query(
        "SELECT reference_model, object_model, pose, scene_id FROM results"
        " WHERE id = ? AND session_id = ?",
        (result_id, session_id),
    )
    if not rows:
        raise InputError(f"session {session_id} has no result {result_id}")
    reference, obj, pose, scene_id = rows[0]
    scene = placement_scene(reference, obj, _pose_from_json(json.loads(pose)))
    descriptor = None if scene_id is not None else scene.descriptor(preset, leaf)
    partners = placement_partners(store, session_id, demo_ids, relation)
    pairs = [(scene_id, d) for d in partners] if scene_id is not None else []
    with store.transaction() as db:
        if scene_id is None:
            scene_id = store.add_scene(
                scene,
                relation=relation if y == 1 else None,
                source=PLACEMENT_SOURCE,
                session_id=session_id,
            )
            store.put_descriptors([scene_id], descriptor[None, :], preset, leaf)
            db.execute("UPDATE results SET scene_id = ? WHERE id = ?", (scene_id, result_id))
        else:
            db.execute(
                "UPDATE scenes SET relation = ? WHERE id = ?",
                (relation if y == 1 else None, scene_id),
            )
            store.remove_labels(pairs, "teacher", session_id)
        if y is not None:
            store.add_labels([(scene_id, d, y) for d in partners], "teacher", session_id)
    return scene_id


def placement_partners(
    store: Store, session_id: int, demo_ids: Sequence[int], relation: str
) -> list[int]:
    """The scenes a placement is labelled against: the session's demos, the neighbours the
    teacher said yes to and, under `LABEL_RELATION_SCENES`, the scenes of D that carry the
    session's relation (earlier sessions' demos and good placements)."""
    partners = list(dict.fromkeys(int(d) for d in demo_ids))
    said_yes = store.query(
        "SELECT DISTINCT scene_id FROM queries WHERE session_id = ? AND answer = 'yes'",
        (session_id,),
    )
    partners += [int(r[0]) for r in said_yes]
    if LABEL_RELATION_SCENES:
        in_database = set(store.scene_ids(in_database=True))
        same = store.query(
            "SELECT id FROM scenes WHERE relation = ?"
            " AND (session_id IS NULL OR session_id <> ?) ORDER BY id DESC",
            (relation, session_id),
        )
        partners += [int(r[0]) for r in same if int(r[0]) in in_database][:RELATION_PARTNERS]
    return list(dict.fromkeys(partners))


def weigh_placements(
    store: Store, scene_ids: Sequence[int], labels: Labels, weight: float = PLACEMENT_WEIGHT
) -> Labels:
    """``labels`` (of ``scene_ids``) with ``weight`` on every pair that has a placement scene."""
    placed = {
        int(r[0])
        for r in store.query("SELECT id FROM scenes WHERE source = ?", (PLACEMENT_SOURCE,))
    }
    examples = [t for t, scene_id in enumerate(scene_ids) if int(scene_id) in placed]
    return labels.weigh(examples, weight) if examples else labels


def weigh_last(Y: np.ndarray, count: int, weight: float = PLACEMENT_WEIGHT) -> Labels:
    """A dense Y* (a session's local problem) as `Labels` with ``weight`` on every pair of
    its last ``count`` examples (the scored placements, `TeachingSession.local_problem`).

    The pairs are stated explicitly: `Labels.from_dense` would keep a partition as groups,
    which weigh 1.  With ``weight`` 1 a fit gives what it gives on Y itself.
    """
    from teachbot.metrics.labels import Labels

    a, b = np.nonzero(np.triu(~np.isnan(Y), k=1))
    pairs = np.column_stack([a, b, Y[a, b].astype(np.int64)])
    last = np.arange(len(Y) - count, len(Y))
    return Labels.create(len(Y), None, pairs).weigh(last, weight)


def placement_answers(store: Store, session_id: int) -> list[tuple[int, bool]]:
    """(scene id, good?) of the session's placements scored good or wrong, oldest first."""
    return [
        (int(scene_id), score == GOOD)
        for scene_id, score in store.query(
            "SELECT scene_id, score FROM results WHERE session_id = ? AND scene_id IS NOT NULL"
            " AND score IN (0, 1) ORDER BY id",
            (session_id,),
        )
    ]


def delete_session_placements(store: Store, session_id: int) -> int:
    """Remove a session's placement scenes, their labels and descriptors (for session deletion).

    The results stay (their ``scene_id`` is cleared); returns how many scenes were removed.
    A placement that a later session asked about as a neighbour is still referenced by that
    session's query, and the foreign key refuses the deletion.
    """
    with store.transaction() as db:
        ids = [
            r[0]
            for r in db.execute(
                "SELECT id FROM scenes WHERE session_id = ? AND source = ?",
                (session_id, PLACEMENT_SOURCE),
            ).fetchall()
        ]
        for scene_id in ids:
            db.execute("UPDATE results SET scene_id = NULL WHERE scene_id = ?", (scene_id,))
            db.execute("DELETE FROM labels WHERE scene_a = ? OR scene_b = ?", (scene_id, scene_id))
            db.execute("DELETE FROM descriptors WHERE scene_id = ?", (scene_id,))
            db.execute("DELETE FROM scenes WHERE id = ?", (scene_id,))
    return len(ids)
