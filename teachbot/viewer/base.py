"""The viewer interface, and the null viewer used without a browser, in tests and on failure."""

from __future__ import annotations

import html
from abc import ABC, abstractmethod
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # annotations only: `import teachbot.viewer` stays light
    from teachbot.geometry import Pose
    from teachbot.scene import Scene

# Reference objects blue, moving objects red, everywhere (0xRRGGBB).
REFERENCE_COLOUR = 0x1F5FD6
OBJECT_COLOUR = 0xD62728
CANDIDATE_OPACITY = 0.3


class Viewer(ABC):
    """Shows scenes in 3-D.  Methods never raise for viewer trouble: they degrade to no-ops
    and `message` says what happened.

    Attributes
    ----------
    url : str or None
        The page the teacher opens (``None`` without a view).
    message : str or None
        Why there is no (longer a) view, in one line; ``None`` while all is well.
    """

    url: str | None = None
    message: str | None = None

    def show_pair(
        self, left: Scene, right: Scene, left_caption: str = "", right_caption: str = ""
    ) -> None:
        """A demo and a neighbour side by side, each with its caption above it."""
        self.show_scenes([left, right], [left_caption, right_caption])

    def show_scene(self, scene: Scene, caption: str = "") -> None:
        """One scene with a caption."""
        self.show_scenes([scene], [caption])

    @abstractmethod
    def show_scenes(
        self,
        scenes: Sequence[Scene],
        captions: Sequence[str] | None = None,
        columns: int | None = None,
    ) -> None:
        """Several scenes on one table in a grid (``columns`` per row; one row by default)."""

    @abstractmethod
    def show_result(
        self, scene: Scene, candidates: Iterable[Pose | object] = (), caption: str = ""
    ) -> None:
        """The imitation result: the scene, plus further object poses drawn faint.

        ``candidates`` holds object world poses, or anything with a ``.pose`` (as
        `teachbot.imitation.Candidate`); those equal to the scene's own pose are skipped.
        """

    @abstractmethod
    def static_html(self) -> str:
        """The current view as one self-contained HTML page."""

    @abstractmethod
    def close(self) -> None:
        """Release the view (stop the server this viewer started); idempotent."""

    @property
    def available(self) -> bool:
        """True while the 3-D view works."""
        return self.message is None

    def ping(self) -> bool:
        """Check that the view still works (asks the server); False with a `message` if not."""
        return self.available

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


class NullViewer(Viewer):
    """A viewer that shows nothing: no browser, tests, ``--no-viewer``, or meshcat failing."""

    def __init__(self, message: str | None = "the 3-D view is off") -> None:
        self.url = None
        self.message = message
        self.shown: list[tuple[str, list[str]]] = []  # (what, captions): for tests

    def show_scenes(
        self,
        scenes: Sequence[Scene],
        captions: Sequence[str] | None = None,
        columns: int | None = None,
    ) -> None:
        self.shown.append(("scenes", list(captions or [])))

    def show_result(
        self, scene: Scene, candidates: Iterable[Pose | object] = (), caption: str = ""
    ) -> None:
        self.shown.append(("result", [caption]))

    def static_html(self) -> str:
        reason = html.escape(self.message or "no 3-D view")
        return (
            "<!DOCTYPE html>\n<html><head><meta charset=utf-8><title>teachbot</title></head>"
            f"<body><p>No 3-D view: {reason}</p></body></html>\n"
        )

    def close(self) -> None:
        pass
