"""A tiny stand-in metric and small databases for the teaching tests.

The stand-in is Euclidean with the metric interface (fit / pairwise / kneighbors /
to_bytes); a "fit" records how many examples it saw, so a test can tell a local metric from
the prior.  `install()` points the store's metric loader and the session's metric factory at
it; subprocess helpers call it too.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from teachbot.geometry import Pose, box_mesh, register_builtin
from teachbot.scene import Placement, Scene
from teachbot.store import Store
from teachbot.store.building import populate

register_builtin("test-block", lambda: box_mesh([0.1, 0.1, 0.1]))


class StandInMetric:
    name = "standin"

    def __init__(self, fitted_on: int = 0) -> None:
        self.fitted_on = fitted_on

    def get_params(self, deep: bool = True) -> dict:
        return {"fitted_on": self.fitted_on}

    def set_params(self, **params) -> StandInMetric:
        for key, value in params.items():
            setattr(self, key, value)
        return self

    def fit(self, X, Y) -> StandInMetric:
        X = np.asarray(X)
        Y = Y.to_dense() if hasattr(Y, "to_dense") else np.asarray(Y)
        assert Y.shape == (len(X), len(X))
        self.fitted_on = len(X)
        self.last_Y = Y
        return self

    def pairwise(self, A, B=None) -> np.ndarray:
        A = np.asarray(A, dtype=float)
        B = A if B is None else np.asarray(B, dtype=float)
        return np.sqrt(((A[:, None, :] - B[None, :, :]) ** 2).sum(-1))

    def kneighbors(self, X, X_ref, k, exclude_self=False):
        d = self.pairwise(X, X_ref)
        order = np.argsort(d, axis=1, kind="stable")[:, :k]
        return np.take_along_axis(d, order, axis=1), order

    def to_bytes(self) -> bytes:
        buffer = io.BytesIO()
        np.savez(
            buffer,
            header=np.frombuffer(
                json.dumps({"kind": self.name, "n": self.fitted_on}).encode(), np.uint8
            ),
        )
        return buffer.getvalue()


def load_standin(blob: bytes) -> StandInMetric:
    with np.load(io.BytesIO(blob), allow_pickle=False) as data:
        header = json.loads(bytes(data["header"]).decode())
    return StandInMetric(header["n"])


def install(monkeypatch=None) -> None:
    """Use the stand-in metric for loading and for local metrics."""
    import teachbot.store.database as database
    import teachbot.store.retraining as retraining
    import teachbot.teaching as teaching

    hooks = [
        (database, "_load_metric", load_standin),
        (teaching, "_fit_local_metric", lambda prior, X, Y: StandInMetric().fit(X, Y)),
        (retraining, "_make_metric", lambda kind: StandInMetric()),
    ]
    for module, name, value in hooks:
        if monkeypatch is None:
            setattr(module, name, value)
        else:
            monkeypatch.setattr(module, name, value)


def block_scene(name: str, x: float = 0.0, relation: str | None = None) -> Scene:
    """A scene of two test blocks (its geometry is never described: descriptors are given)."""
    return Scene(
        name,
        Placement("builtin:test-block", Pose()),
        Placement("builtin:test-block", Pose(np.array([x, 0.0, 0.2]))),
        relation=relation,
    )


def line_descriptors(positions) -> np.ndarray:
    """1-D positions as 3-D descriptors: distances are |p - q|."""
    positions = np.asarray(positions, dtype=float)
    return np.stack([positions, np.zeros_like(positions), np.zeros_like(positions)], axis=1)


def make_store(path: Path, positions, relations) -> tuple[Store, list[int]]:
    """A small database: scenes at 1-D ``positions`` with ``relations``, a stand-in prior."""
    store = Store.create_empty(path)
    scenes = [block_scene(f"s{i}", i * 0.01, r) for i, r in enumerate(relations)]
    X = line_descriptors(positions)
    ids = populate(store, scenes, X, StandInMetric().fit(X, np.eye(len(X))), preset="iros2017")
    return store, ids


def run_main(capsys, *args) -> tuple[int, str, str]:
    """``teachbot ARGS`` in this process: (exit code, stdout, stderr)."""
    from teachbot.cli import main

    capsys.readouterr()
    try:
        main(list(args))
        code = 0
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err
