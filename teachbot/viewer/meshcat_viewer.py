"""The meshcat viewer.

Every mesh is uploaded once per place it is drawn at (scene slot, role, object model) under
a stable path; after that, switching to another query only moves nodes (``set_transform``)
and shows or hides them (the ``visible`` property), and only what changed is sent.  That
keeps a switch to a few small messages: no page reload, no flicker.

Every client call is a blocking zmq request; one lock serialises them, so the viewer may be
called from any thread (the TUI calls it from a worker).  A server that stops answering
turns the viewer into a no-op with a `message` (reported once through ``notify``).
"""

from __future__ import annotations

import hashlib
import math
import re
import threading
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np

from teachbot.geometry import ObjectModel, Pose
from teachbot.scene import Placement, Scene
from teachbot.viewer.base import (
    CANDIDATE_OPACITY,
    OBJECT_COLOUR,
    REFERENCE_COLOUR,
    NullViewer,
    Viewer,
)
from teachbot.viewer.captions import caption_png
from teachbot.viewer.layout import CAMERA_FOV, Cell, Layout, grid_layout, posed_bounds
from teachbot.viewer.server import ServerProcess

CALL_TIMEOUT = 10.0  # s for one request to the server
REPLY_POLL_MS = 50  # how often a wait for a reply checks that our server still runs
TABLE_COLOUR = 0xD8CCB4
BACKGROUND_TOP = [0.98, 0.98, 0.98]
BACKGROUND_BOTTOM = [0.80, 0.82, 0.85]
CAPTION_THICKNESS = 0.002
ROOT = "teachbot"
CAMERA = "/Cameras/default/rotated/<object>"


def import_meshcat():
    """Import meshcat, hiding the one DeprecationWarning its import raises with pyzmq ≥ 17."""
    warnings.filterwarnings(
        "ignore", message="zmq.eventloop.ioloop is deprecated", category=DeprecationWarning
    )
    import meshcat
    import meshcat.commands
    import meshcat.geometry
    import meshcat.path
    import meshcat.visualizer

    return meshcat


def _translation(offset: np.ndarray) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, 3] = offset
    return matrix


def _model_key(placement: Placement, base_dir: Path | None) -> str:
    """A stable, path-safe node name for an object model."""
    spec = placement.model
    if not spec.startswith("builtin:"):
        path = Path(spec)
        if base_dir is not None and not path.is_absolute():
            path = base_dir / path
        spec = str(path.resolve())
    readable = re.sub(r"[^A-Za-z0-9]+", "_", spec.rsplit("/", 1)[-1]).strip("_")[:32]
    return f"{readable}_{hashlib.sha1(spec.encode()).hexdigest()[:8]}"


def _candidate_poses(scene: Scene, candidates: Iterable[Pose | object]) -> list[Pose]:
    poses = []
    for candidate in candidates:
        pose = getattr(candidate, "pose", candidate)
        if not isinstance(pose, Pose):
            raise TypeError(f"a candidate must be a Pose or have a .pose, got {type(candidate)}")
        if not pose == scene.object.pose:
            poses.append(pose)
    return poses


class MeshcatViewer(Viewer):
    """Scenes in a meshcat browser view.

    Parameters
    ----------
    zmq_url, web_url : str
        The server's zmq endpoint and the page to open.
    server : ServerProcess, optional
        The server this viewer started and stops on `close`; ``None`` for a server someone
        else runs (``--meshcat URL``), which is left running.
    notify : callable, optional
        Called once, with the message, if the view fails after opening.
    """

    def __init__(
        self,
        zmq_url: str,
        web_url: str,
        server: ServerProcess | None = None,
        notify: Callable[[str], None] | None = None,
        timeout: float = CALL_TIMEOUT,
    ) -> None:
        self._meshcat = import_meshcat()
        import zmq

        self._zmq = zmq
        self.url = web_url
        self.message = None
        self.zmq_url = zmq_url
        self._server = server
        self._notify = notify
        self._lock = threading.RLock()
        # Our own client socket rather than meshcat.Visualizer: its constructor asks the
        # server for its URL without a timeout and prints to stdout, and its requests wait
        # forever for a reply from a server that died.
        self._socket = zmq.Context.instance().socket(zmq.REQ)
        self._socket.setsockopt(zmq.LINGER, 0)
        self._socket.setsockopt(zmq.SNDTIMEO, int(timeout * 1000))
        self._socket.connect(zmq_url)
        self._root_path = self._meshcat.path.Path(("meshcat",))
        self._timeout = timeout
        self.commands_sent = 0  # drawing commands the server took (each reaches every open page)
        # What the browser has, so that only changes are sent.
        self._uploaded: set[str] = set()
        self._visible: dict[str, bool | None] = {}  # None: unknown
        self._transforms: dict[str, np.ndarray] = {}
        self._shown_model: dict[str, str] = {}
        self._captions: dict[str, str] = {}
        self._geometry: dict[str, object] = {}
        self._slots = 0
        self._candidate_slots: dict[int, int] = {}
        self._camera: np.ndarray | None = None
        self._layout: Layout | None = None
        self._set_up()

    # ------------------------------------------------------------------ public

    @property
    def server_pid(self) -> int | None:
        """PID of the server this viewer started (``None`` when connected to another's)."""
        return None if self._server is None else self._server.pid

    def show_scenes(
        self,
        scenes: Sequence[Scene],
        captions: Sequence[str] | None = None,
        columns: int | None = None,
    ) -> None:
        scenes = list(scenes)
        captions = list(captions or [])
        captions += [""] * (len(scenes) - len(captions))
        with self._lock:
            if not self.available or not scenes:
                return
            bounds = [posed_bounds(scene) for scene in scenes]
            layout = grid_layout(bounds, columns, previous=self._layout)
            for slot, (scene, cell) in enumerate(zip(scenes, layout.cells, strict=True)):
                self._place_scene(slot, scene, cell, [])
                self._place_caption(slot, captions[slot], cell, layout)
            self._finish(len(scenes), layout)

    def show_result(
        self, scene: Scene, candidates: Iterable[Pose | object] = (), caption: str = ""
    ) -> None:
        poses = _candidate_poses(scene, candidates)
        with self._lock:
            if not self.available:
                return
            layout = grid_layout([posed_bounds(scene, poses)], previous=self._layout)
            self._place_scene(0, scene, layout.cells[0], poses)
            self._place_caption(0, caption, layout.cells[0], layout)
            self._finish(1, layout)

    def static_html(self) -> str:
        with self._lock:
            if self.available:
                page = self._request([b"get_scene"])
                if page is not None:
                    return page.decode("utf-8")
            return NullViewer(self.message).static_html()

    def ping(self) -> bool:
        with self._lock:
            return self._request([b"url"]) is not None

    def close(self) -> None:
        with self._lock:
            if self.message is None:
                self.message = "the viewer is closed"
            self._close_socket()
            if self._server is not None:
                self._server.stop()

    # ------------------------------------------------------------------ requests

    def _fail(self, message: str) -> None:
        if self.message is not None:
            return
        self.message = message
        self._close_socket()
        if self._notify is not None:
            self._notify(message)

    def _close_socket(self) -> None:
        if not self._socket.closed:
            self._socket.close(linger=0)

    def _server_stopped(self) -> bool:
        if self._server is None or self._server.alive():
            return False
        self._fail(f"the meshcat server stopped (exit code {self._server.process.returncode})")
        return True

    def _request(self, frames: list[bytes]) -> bytes | None:
        """One request to the server and its reply; on any failure, stop using the server."""
        if self.message is not None or self._server_stopped():
            return None
        zmq = self._zmq
        try:
            self._socket.send_multipart(frames)
            deadline = time.monotonic() + self._timeout
            while not self._socket.poll(REPLY_POLL_MS):
                if self._server_stopped():
                    return None
                if time.monotonic() > deadline:
                    self._fail(
                        f"the meshcat server stopped answering (no reply in {self._timeout:g} s)"
                    )
                    return None
            return self._socket.recv()
        except zmq.ZMQError as exc:
            self._fail(f"lost the meshcat server ({exc})")
        return None

    def _send(self, command: object) -> None:
        data = command.lower()
        packed = self._meshcat.visualizer.umsgpack.packb(data)
        if self._request([data["type"].encode(), data["path"].encode(), packed]) is not None:
            self.commands_sent += 1

    def _set_object(self, path: str, geometry: object, material: object = None) -> None:
        commands = self._meshcat.commands
        self._send(commands.SetObject(geometry, material, self._root_path.append(path)))

    def _set_property(self, path: str, key: str, value: object) -> None:
        commands = self._meshcat.commands
        self._send(commands.SetProperty(key, value, self._root_path.append(path)))

    def _set_transform(self, path: str, matrix: np.ndarray) -> None:
        previous = self._transforms.get(path)
        if previous is not None and np.array_equal(previous, matrix):
            return
        commands = self._meshcat.commands
        self._send(commands.SetTransform(matrix, self._root_path.append(path)))
        self._transforms[path] = matrix.copy()

    def _set_visible(self, path: str, visible: bool) -> None:
        if self._visible.get(path, True) == visible:
            return
        self._set_property(path, "visible", visible)
        self._visible[path] = visible

    # ------------------------------------------------------------------ drawing

    def _set_up(self) -> None:
        g = self._meshcat.geometry
        self._set_property("/Background", "top_color", BACKGROUND_TOP)
        self._set_property("/Background", "bottom_color", BACKGROUND_BOTTOM)
        self._set_property("/Grid", "visible", False)
        self._set_property("/Axes", "visible", False)
        self._set_property(CAMERA, "fov", CAMERA_FOV)
        table = g.MeshLambertMaterial(color=TABLE_COLOUR)
        self._set_object(f"{ROOT}/table", g.Box([1.0, 1.0, 1.0]), table)

    def _material(self, kind: str):
        g = self._meshcat.geometry
        if kind == "reference":
            return g.MeshLambertMaterial(color=REFERENCE_COLOUR)
        if kind == "object":
            return g.MeshLambertMaterial(color=OBJECT_COLOUR)
        return g.MeshLambertMaterial(
            color=OBJECT_COLOUR, opacity=CANDIDATE_OPACITY, transparent=True, depthWrite=False
        )

    def _mesh_geometry(self, key: str, model: ObjectModel):
        geometry = self._geometry.get(key)
        if geometry is None:
            # Split vertices at sharp edges so boxes stay flat-shaded and cups smooth.
            shaded = model.mesh.smooth_shaded
            geometry = self._meshcat.geometry.TriangularMeshGeometry(shaded.vertices, shaded.faces)
            self._geometry[key] = geometry
        return geometry

    def _place_model(self, group: str, key: str, model: ObjectModel, pose: Pose, kind: str) -> None:
        node = f"{group}/{key}"
        # Pose first, then show the new model, then hide the old one: the browser may draw
        # between two messages, and must never draw the object missing or misplaced.
        self._set_transform(node, pose.matrix)
        if node not in self._uploaded:
            self._set_object(node, self._mesh_geometry(key, model), self._material(kind))
            self._uploaded.add(node)
            self._visible[node] = True
        self._set_visible(node, True)
        shown = self._shown_model.get(group)
        if shown is not None and shown != node:
            self._set_visible(shown, False)
        self._shown_model[group] = node

    def _place_scene(self, slot: int, scene: Scene, cell: Cell, candidates: list[Pose]) -> None:
        path = f"{ROOT}/slot{slot}"
        self._set_visible(path, True)
        self._set_transform(path, _translation(cell.offset))
        reference_key = _model_key(scene.reference, scene.base_dir)
        object_key = _model_key(scene.object, scene.base_dir)
        self._place_model(
            f"{path}/reference",
            reference_key,
            scene.reference_model(),
            scene.reference.pose,
            "reference",
        )
        self._place_model(
            f"{path}/object", object_key, scene.object_model(), scene.object.pose, "object"
        )
        for index, pose in enumerate(candidates):
            group = f"{path}/candidates/{index}"
            self._set_visible(group, True)
            self._place_model(group, object_key, scene.object_model(), pose, "candidate")
        for index in range(len(candidates), self._candidate_slots.get(slot, 0)):
            self._set_visible(f"{path}/candidates/{index}", False)
        self._candidate_slots[slot] = max(len(candidates), self._candidate_slots.get(slot, 0))

    def _place_caption(self, slot: int, text: str, cell: Cell, layout: Layout) -> None:
        path = f"{ROOT}/caption{slot}"
        if not text:
            self._set_visible(path, False)
            return
        png, aspect = caption_png(text)
        height = cell.caption_height
        width = height * aspect
        if width > cell.caption_max_width:
            width, height = cell.caption_max_width, cell.caption_max_width / aspect
        # Upright, facing the camera: the panel's normal (+z) turns to point at it.  The
        # panel is a unit square scaled by the transform, so a new size costs no upload.
        c, s = math.cos(layout.caption_tilt), math.sin(layout.caption_tilt)
        matrix = _translation(cell.caption_position)
        matrix[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]) @ np.diag(
            [width, height, 1.0]
        )
        self._set_transform(path, matrix)
        if self._captions.get(path) != text:
            g = self._meshcat.geometry
            texture = g.ImageTexture(image=g.PngImage(png))
            material = g.MeshBasicMaterial(map=texture)
            self._set_object(path, g.Box([1.0, 1.0, CAPTION_THICKNESS]), material)
            self._captions[path] = text
            # A new object does not clear a hidden node in the open page (it does in the
            # server's copy, which a reloaded page gets): say "visible" again either way.
            self._visible[path] = None
        self._set_visible(path, True)

    def _finish(self, slots: int, layout: Layout) -> None:
        for slot in range(slots, self._slots):
            self._set_visible(f"{ROOT}/slot{slot}", False)
            self._set_visible(f"{ROOT}/caption{slot}", False)
        self._slots = max(self._slots, slots)
        self._layout = layout
        table = _translation(layout.table_center)
        table[:3, :3] = np.diag(layout.table_size)
        self._set_transform(f"{ROOT}/table", table)
        self._set_transform(ROOT, layout.root_matrix)
        # The camera is re-aimed only when the framing changes, so a teacher's own
        # orbiting survives switching between similar queries.
        if self._camera is None or not np.allclose(self._camera, layout.camera_position, atol=1e-3):
            x, y, z = layout.camera_position
            # meshcat's camera sits in a frame rotated to y-up: (x, y, z) -> (x, z, -y)
            self._set_property(CAMERA, "position", [float(x), float(z), float(-y)])
            self._camera = layout.camera_position.copy()
