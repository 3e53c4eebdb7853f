"""Which two library objects to offer for a placement: new ones, shaped like the demos' ones.

A teacher who showed a bottle lying on a book expects the robot to place another long
object on another flat one.  The object kinds alone (``flat``, ``container``, ...) do not
say that: a pot lid is ``flat`` like a book, but its only top face is its knob, so nothing
can lie on it.  This module compares shapes by a few facts that decide what a placement
can show — the extents as the object stands in the demo, whether it has a flat top and how
large, whether it is hollow — and ranks library pairs by how closely they resemble one
demo's pair.  Nothing here knows a relation's name: a teacher's own names never match the
generator's.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from teachbot.datasets import polygons
from teachbot.datasets.analysis import ModelInfo, model_info, posed_info
from teachbot.geometry import ObjectModel

MIN_TOP_AREA = 1e-4  # m²; smaller top faces (a knob, a marker's cap) count as this
FLAG_COST = 1.0  # a flat top or a hollow that one shape has and the other has not
KIND_COST = 1.0  # library objects of another kind than the demo's
SHOWN_COST = 0.5  # an object the session's neighbours showed: new to the demos, not to the teacher


@dataclass(frozen=True)
class ShapeFacts:
    """What a placement can do with a shape, as it stands.

    Attributes
    ----------
    extents : numpy.ndarray
        The longer and the shorter horizontal extent and the height (m).
    top_area : float
        Area of the flat top face (m², at least `MIN_TOP_AREA`; `MIN_TOP_AREA` without one).
    flat_top : bool
    hollow : bool
        Whether it has a cavity open at the top (a cup, a bowl, a drawer).
    """

    extents: np.ndarray
    top_area: float
    flat_top: bool
    hollow: bool


def shape_facts(info: ModelInfo) -> ShapeFacts:
    """The `ShapeFacts` of an analysed model (`teachbot.datasets.analysis.model_info`)."""
    span = info.vertices.max(axis=0) - info.vertices.min(axis=0)
    horizontal = sorted(span[:2], reverse=True)
    area = polygons.area(info.top_polygon) if info.flat_top else 0.0
    return ShapeFacts(
        extents=np.array([*horizontal, span[2]], dtype=float),
        top_area=max(float(area), MIN_TOP_AREA),
        flat_top=info.flat_top,
        hollow=info.cavity is not None,
    )


def posed_shape_facts(model: ObjectModel, tilt: np.ndarray | None = None) -> ShapeFacts:
    """The `ShapeFacts` of a model, upright or after the rotation ``tilt`` (a lying reference)."""
    return shape_facts(model_info(model) if tilt is None else posed_info(model, tilt))


def unlikeness(a: ShapeFacts, b: ShapeFacts) -> float:
    """How unlike two shapes are: log ratios of extents and top areas, plus flag mismatches.

    Zero for equal facts; a shape twice as large in every extent is ``3 ln 2 + ln 4 / 2``
    away (the top area counts half: it grows with the square of the size).
    """
    size = float(np.abs(np.log(a.extents / b.extents)).sum())
    top = 0.5 * abs(float(np.log(a.top_area / b.top_area)))
    flags = FLAG_COST * ((a.flat_top != b.flat_top) + (a.hollow != b.hollow))
    return size + top + flags


@dataclass(frozen=True)
class Candidate:
    """A library object that may be offered."""

    spec: str
    family: str
    kind: str | None
    facts: ShapeFacts


@dataclass(frozen=True)
class DemoPair:
    """One demo's two objects, as the placement would have to resemble them."""

    reference: ShapeFacts
    object: ShapeFacts
    reference_kind: str | None
    object_kind: str | None


def rank_pairs(
    demos: Sequence[DemoPair],
    candidates: Sequence[Candidate],
    excluded: Callable[[Candidate], bool],
    shown: Callable[[Candidate], bool],
) -> list[tuple[float, str, str]]:
    """Library pairs ranked by how closely they resemble a demo's pair, best first.

    Parameters
    ----------
    demos : sequence of DemoPair
    candidates : sequence of Candidate
    excluded : callable
        Candidates never offered (the families of the demos: those are not new).
    shown : callable
        Candidates offered at a cost `SHOWN_COST` (families the session's neighbours showed).

    Returns
    -------
    list of (cost, reference spec, object spec)
        Each pair's cost is its best over the demos: the unlikeness of the two objects to
        the demo's two, plus `KIND_COST` for each of another kind and `SHOWN_COST` for each
        shown; the two are of different families.  Ties keep the library's order.
    """
    allowed = [c for c in candidates if not excluded(c)]

    def cost(candidate: Candidate, facts: ShapeFacts, kind: str | None) -> float:
        extra = KIND_COST * (candidate.kind != kind) + SHOWN_COST * shown(candidate)
        return unlikeness(candidate.facts, facts) + extra

    ranked = []
    for reference in allowed:
        for obj in allowed:
            if obj.family == reference.family:
                continue
            best = min(
                cost(reference, demo.reference, demo.reference_kind)
                + cost(obj, demo.object, demo.object_kind)
                for demo in demos
            )
            ranked.append((best, reference.spec, obj.spec))
    ranked.sort(key=lambda row: row[0])  # stable: ties keep the library's order
    return ranked


def demo_pair(scene) -> DemoPair:
    """The `DemoPair` of a scene (`teachbot.scene.Scene`): its reference as it stands in
    the scene (lying, leaning), its object as modelled (the search matches its tilt)."""
    from teachbot.datasets.objects import object_kind
    from teachbot.datasets.relations import reference_tilt

    return DemoPair(
        reference=posed_shape_facts(scene.reference_model(), reference_tilt(scene)),
        object=posed_shape_facts(scene.object_model()),
        reference_kind=object_kind(scene.reference.model),
        object_kind=object_kind(scene.object.model),
    )


def library_candidates(names: Sequence[str]) -> list[Candidate]:
    """The `Candidate` of each built-in library model name."""
    from teachbot.datasets.objects import model_family, model_spec, object_kind
    from teachbot.geometry import load_model

    out = []
    for name in names:
        spec = model_spec(name)
        out.append(
            Candidate(
                spec, model_family(spec), object_kind(name), posed_shape_facts(load_model(spec))
            )
        )
    return out


def suggest_new_pair(
    demos: Sequence, names: Sequence[str], shown_families: set[str]
) -> tuple[str, str]:
    """The library pair (reference spec, object spec) to offer for placing ``demos``' relation.

    Parameters
    ----------
    demos : sequence of teachbot.scene.Scene
        The session's demos; their families are not offered (unless nothing else is left).
    names : sequence of str
        The library's model names, in the order ties are broken.
    shown_families : set of str
        Families the session's other scenes showed: offered only when they resemble the
        demos' objects by `SHOWN_COST` more than new ones.

    Returns
    -------
    tuple of str
        The best pair of `rank_pairs`; without demos, the library's first two models.
    """
    from teachbot.datasets.objects import model_family

    candidates = library_candidates(names)
    if len({c.family for c in candidates}) < 2:
        raise ValueError("the library needs models of at least two families")
    if not demos:
        return candidates[0].spec, next(
            c.spec for c in candidates[1:] if c.family != candidates[0].family
        )
    pairs = [demo_pair(scene) for scene in demos]
    demo_families = {model_family(s.reference.model) for s in demos} | {
        model_family(s.object.model) for s in demos
    }
    ranked = rank_pairs(
        pairs,
        candidates,
        excluded=lambda c: c.family in demo_families,
        shown=lambda c: c.family in shown_families,
    )
    if not ranked:  # every family was a demo's: offer the closest ones anyway
        ranked = rank_pairs(
            pairs, candidates, excluded=lambda c: False, shown=lambda c: c.family in shown_families
        )
    return ranked[0][1], ranked[0][2]
