"""Plain records the teaching app's screens display, and how they are made from scenes.

Nothing here touches the database: `teachbot.tui.backend` fills these records from it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rich.cells import cell_len, get_character_cell_size

from teachbot.datasets.objects import model_family
from teachbot.descriptor import DEFAULT_PRESET, get_preset
from teachbot.errors import InputError
from teachbot.geometry import BUILTIN_PREFIX
from teachbot.scene import Scene, load_scene_paths
from teachbot.viewer.wording import describe_in_words


@dataclass(frozen=True)
class SceneSummary:
    """What the app shows of a scene in text.

    Attributes
    ----------
    name : str
    reference, object : str
        The two objects' model names (``builtin:`` dropped).
    offset : tuple of float
        The object's position relative to the gravity-aligned reference frame (m).
    histograms : dict
        ``theta`` / ``phi`` / ``distance`` → the descriptor's histogram values.
    tilt : str
        The object's tilt in words (``standing``, ``leaning 30°``, ``lying``, ``upside down``).
    contact : str
        The gap between the surfaces in words (``resting on the box``, ``4 cm from the box``).
    scene : Scene or None
        The scene itself, for its picture.
    """

    name: str
    reference: str
    object: str
    offset: tuple[float, float, float]
    histograms: dict[str, list[float]] = field(default_factory=dict)
    tilt: str = ""
    contact: str = ""
    scene: Scene | None = None


@dataclass(frozen=True)
class DemoSet:
    """A ready-made set of demonstrations of one relation."""

    title: str
    relation: str
    scenes: list[Scene]


@dataclass(frozen=True)
class Placed:
    """A pose search's outcome as the placement screen shows it.

    Attributes
    ----------
    search : teachbot.imitation.SearchResult
    scene : Scene or None
        The two new objects with the object at the best pose (``None``: nothing feasible).
    summary : SceneSummary or None
        Its text summary.
    reference_spec, object_spec : str
        The two models searched with (for the scenes of the other feasible poses).
    """

    search: Any
    scene: Scene | None
    summary: SceneSummary | None
    reference_spec: str = ""
    object_spec: str = ""


SCORE_WORDS = {1.0: "good (1)", 0.5: "half right (½)", 0.0: "wrong (0)"}


def score_words(score: float | None) -> str:
    """A placement's score as the teacher gave it: ``good (1)``, ``half right (½)``…"""
    if score is None:
        return "not scored"
    return SCORE_WORDS.get(float(score), f"{score:g}")


@dataclass(frozen=True)
class SessionRow:
    """One past or unfinished session as listed in the app."""

    id: int
    relation: str
    teacher: str
    status: str
    answered: int
    queries: int
    eps_nn: float | None
    decision: str | None
    score: float | None
    started: str


def model_name(spec: str) -> str:
    """A model spec as a person reads it: ``builtin:cup`` → ``cup``, a path → its file name.

    An instance of a family (``builtin:cup@0.91x0.91x1.12``) is named by its family: the
    picture shows its size, and the scale factors would only crowd an 80-column card.
    """
    if spec.startswith(BUILTIN_PREFIX):
        return model_family(spec)
    return Path(spec).name


def summarize_scene(
    scene: Scene, descriptor: Sequence[float] | None = None, preset: str = DEFAULT_PRESET
) -> SceneSummary:
    """The text summary of ``scene``; its descriptor is computed unless given."""
    values = list(scene.descriptor(preset) if descriptor is None else descriptor)
    histograms = {
        block: [float(v) for v in values[sl]] for block, sl in get_preset(preset).blocks.items()
    }
    x, y, z = (float(v) for v in scene.relative_pose().translation)
    reference = model_name(scene.reference.model)
    words = describe_in_words(scene, reference)
    return SceneSummary(
        name=scene.name,
        reference=reference,
        object=model_name(scene.object.model),
        offset=(x, y, z),
        histograms=histograms,
        tilt=words.tilt,
        contact=words.contact,
        scene=scene,
    )


def ellipsis_split(width: int) -> tuple[int, int]:
    """How many cells `middle_ellipsis` keeps before and after the ``…`` (width ≥ 1)."""
    keep = width - 1
    head = (keep + 1) // 2
    return head, keep - head


def cells_prefix(text: str, cells: int) -> int:
    """How many characters of ``text`` fit in ``cells`` terminal cells (a wide character,
    e.g. 東, takes two)."""
    used = 0
    for count, character in enumerate(text):
        used += get_character_cell_size(character)
        if used > cells:
            return count
    return len(text)


def middle_ellipsis(text: str, width: int) -> str:
    """``text`` shortened to at most ``width`` terminal cells by an ellipsis in the middle
    (``ab…yz``)."""
    if width <= 0:
        return ""
    if cell_len(text) <= width:
        return text
    head, tail = ellipsis_split(width)
    ending = cells_prefix(text[::-1], tail)
    return text[: cells_prefix(text, head)] + "…" + (text[len(text) - ending :] if ending else "")


class PartsLine(str):
    """A line of plain text (no markup) made of a head and parts: ``searched with a, b, c``.

    `fit` shortens it to a width by shortening the longest parts in the middle (…), so
    that every part stays in view; only if that is not enough is the whole line shortened.
    """

    head: str
    parts: tuple[str, ...]
    separator: str
    SHORTEST = 5  # a part is never shortened below this many cells

    def __new__(cls, head: str, parts: Sequence[str], separator: str = ", ") -> PartsLine:
        line = super().__new__(cls, head + separator.join(parts))
        line.head, line.parts, line.separator = head, tuple(parts), separator
        return line

    def fit(self, width: int) -> str:
        """The line in at most ``width`` cells: the parts longer than a common length are
        shortened to it (the longest first), then, if need be, the whole line."""
        if cell_len(self) <= width:
            return str(self)
        lengths = [cell_len(part) for part in self.parts]
        room = width - (cell_len(self) - sum(lengths))  # what the head and separators leave
        cap = max(lengths, default=0)
        while cap > self.SHORTEST and sum(min(n, cap) for n in lengths) > room:
            cap -= 1
        spare = room - sum(min(n, cap) for n in lengths)
        parts = []
        for part, length in zip(self.parts, lengths, strict=True):
            keep = min(length, cap)
            if length > cap and spare > 0:  # what rounding left goes to the first ones
                keep, spare = keep + 1, spare - 1
            parts.append(middle_ellipsis(part, keep))
        return middle_ellipsis(self.head + self.separator.join(parts), width)


def load_scene_files(text: str) -> list[Scene]:
    """Scenes from a path the teacher typed: one scene file, several (space separated), or a folder.

    Raises
    ------
    InputError
        When nothing is given, a path does not exist, or a folder holds no ``.json`` file.
    """
    parts = text.split()
    if not parts:
        raise InputError("type a scene file or a folder of scene files")
    if Path(text.strip()).expanduser().exists():  # one path with spaces in its name
        parts = [text.strip()]
    return load_scene_paths(parts)
