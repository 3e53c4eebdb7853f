"""`Store`: the lifelong SQLite database of DESIGN.md §8.

One file in WAL mode with foreign keys on.  Every write happens inside `Store.transaction`
(``BEGIN IMMEDIATE`` … ``COMMIT``), so a process killed at any moment leaves the file as it
was after the last committed transaction, and a second process (a reader such as
``teachbot sessions list``, or another writer) waits on the busy timeout instead of failing.

Or a PostgreSQL server shared by a fleet (`teachbot.store.server`): the same SQL runs there
through the dialect layer (`teachbot.store.dialect`), whose ``BEGIN IMMEDIATE`` takes an
advisory lock, so writers take turns as on a file while readers never wait.

The database D of the paper is every scene that is not a demonstration of an unfinished
session: the base dataset plus the demos of finished sessions (`Store.scene_ids`).
"""

from __future__ import annotations

import functools
import hashlib
import json
import sqlite3
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from teachbot.descriptor import DEFAULT_PRESET, get_preset
from teachbot.errors import InputError
from teachbot.geometry import BUILTIN_PREFIX, DEFAULT_LEAF
from teachbot.scene import Placement, Scene, scene_from_json
from teachbot.store import schema, sqlite_files
from teachbot.store.dialect import ServerConnection
from teachbot.store.label_rows import LABEL_PRECEDENCE, LabelRows
from teachbot.store.location import ServerLocation, parse_location
from teachbot.store.metric_rows import MetricInfo, MetricRows
from teachbot.store.neighbour_cache import NeighbourQueries, ReferenceCache, SceneIdsCache
from teachbot.store.schema import now
from teachbot.store.session_rows import SessionRows

# LABEL_PRECEDENCE and MetricInfo live with the methods they serve; importable from here too.
__all__ = [
    "BUSY_TIMEOUT_MS",
    "LABEL_PRECEDENCE",
    "MetricInfo",
    "Store",
    "holding",
    "scene_content_hash",
]

BUSY_TIMEOUT_MS = 30_000
# Fewer descriptors than this are read by id, more by one scan of the preset's rows.
_FEW = 2000


def _load_metric(blob: bytes):
    """Load a metric blob (npz, no pickle); a module-level hook so tests can stand in."""
    from teachbot.metrics import load_metric

    return load_metric(blob)


def _round(values: Iterable[float]) -> list[float]:
    return [round(float(v), 9) + 0.0 for v in values]


def _absolute_model(model: str, base_dir: Path | None) -> str:
    if model.startswith(BUILTIN_PREFIX):
        return model
    path = Path(model)
    if not path.is_absolute() and base_dir is not None:
        path = Path(base_dir) / path
    return str(path.resolve()) if base_dir is not None or path.is_absolute() else model


def scene_content_hash(scene: Scene) -> str:
    """Hash of a scene's models and poses (not its name): equal scenes have equal hashes."""
    content = {
        part: {
            "model": placement.model,
            "translation": _round(placement.pose.translation),
            "rotation": _round(placement.pose.rotation),
        }
        for part, placement in (("reference", scene.reference), ("object", scene.object))
    }
    return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()


def holding(purpose: str) -> Callable:
    """Decorator: ``function(store, ...)`` runs holding ``store.exclusive(purpose)``."""

    def decorate(function: Callable) -> Callable:
        @functools.wraps(function)
        def run(store: Store, *args, **kwargs):
            with store.exclusive(purpose):
                return function(store, *args, **kwargs)

        return run

    return decorate


class Store(LabelRows, MetricRows, SessionRows, NeighbourQueries):
    """The teachbot database.

    Use `Store.open`; a `Store` is a context manager that closes its connection.  Its labels,
    metrics and session readers are in `LabelRows`, `MetricRows` and `SessionRows`, its
    neighbour queries in `NeighbourQueries`.
    """

    def __init__(self, connection: sqlite3.Connection, path: Path) -> None:
        self._connection = connection
        self.path = path
        self._lock = threading.RLock()
        self._depth = 0
        # (preset, leaf, definition) -> {scene id: vector}: a stored descriptor never
        # changes for its key, so a long-lived store (the TUI) reads each one once
        self._descriptor_cache: dict[tuple[str, float, str], dict[int, np.ndarray]] = {}
        # the last matrix returned, per key: D grows at its end, so the next request for
        # D (neighbour retrieval) only stacks the new rows under it
        self._last_matrix: dict[tuple[str, float, str], tuple[np.ndarray, np.ndarray]] = {}
        # D's ids and D prepared per metric, between the neighbour queries of a session
        self._database_ids = SceneIdsCache()
        self._references = ReferenceCache()

    # ------------------------------------------------------------------ opening

    # ``builder(path, progress=...)`` makes a missing database file; `teachbot.store` sets
    # it to `building.ensure_default_database` (the builder uses `Store`, so this module
    # does not import it).
    default_builder: ClassVar[Callable[..., None] | None] = None
    # ``builder(connection, location, progress)`` fills an empty server database with the
    # default knowledge base; `teachbot.store` sets it to `building.build_default_on_server`.
    default_server_builder: ClassVar[Callable[..., None] | None] = None

    @classmethod
    def open(cls, path: str | Path | ServerLocation, create: bool = True, progress=None) -> Store:
        """Open a database, creating the default one when the file does not exist.

        Parameters
        ----------
        path : path
            The database file.
        create : bool
            Build the default database (synthetic dataset + LMNN prior) if ``path`` is
            missing; otherwise a missing file is an `InputError`.
        progress : callable, optional
            ``progress(message: str)``, told what the first-use build is doing.

        Raises
        ------
        InputError
            Missing file (``create=False``), a path that is no regular file (FIFO, device,
            a folder under a file), a file or folder that cannot be written, or a file that
            is not a teachbot database, is corrupt, or has a newer schema.  Such a file is
            left byte-for-byte unchanged.

        A PostgreSQL URL (``postgresql://user@host/dbname``, or a `ServerLocation`) opens
        the knowledge base on that server instead (`teachbot.store.server`); an empty
        server database is built like a missing file.
        """
        location = parse_location(path)
        if isinstance(location, ServerLocation):
            return cls._open_server(location, create, progress)
        path = Path(path)
        if not sqlite_files.check_database_path(path):
            if not create:
                raise InputError(f"no database at {path}")
            sqlite_files.check_creatable(path)
            if cls.default_builder is None:
                raise RuntimeError("no builder of the default database (import teachbot.store)")
            cls.default_builder(path, progress=progress)
        return cls._open_existing(path)

    @classmethod
    def _open_existing(cls, path: Path) -> Store:
        sqlite_files.check_database_path(path)
        schema.check_file_header(path)
        sqlite_files.check_writable(path)
        connection = None
        try:
            connection = cls._connect(path)
            schema.validate_connection(connection, path)
            sqlite_files.check_columns(connection, path)
            connection.execute("PRAGMA journal_mode = WAL")
            schema.migrate(connection)
        except BaseException as exc:
            if connection is not None:
                connection.close()
            if isinstance(exc, sqlite3.DatabaseError):
                raise InputError(
                    f"{path} is a corrupt or unreadable database ({exc}); nothing was changed"
                ) from None
            raise
        return cls(connection, path)

    @classmethod
    def _open_server(cls, location: ServerLocation, create: bool, progress) -> Store:
        from teachbot.store import server

        connection = server.connect(location)
        try:
            if server.inspect(connection, location) == "empty":
                if not create:
                    raise InputError(f"no teachbot database at {location} (it is empty)")
                if cls.default_server_builder is None:
                    raise RuntimeError("no builder of the default database (import teachbot.store)")
                cls.default_server_builder(connection, location, progress)
                server.inspect(connection, location)
            server.migrate(connection)
        except BaseException:
            connection.close()
            raise
        return cls(connection, str(location))

    @classmethod
    def create_empty(cls, path: str | Path | ServerLocation) -> Store:
        """Create a new database with the current schema and nothing in it.

        Raises
        ------
        InputError
            If ``path`` already exists (a server database: is not empty).
        """
        location = parse_location(path)
        if isinstance(location, ServerLocation):
            from teachbot.store import server

            connection = server.connect(location)
            try:
                server.initialise(connection, location, cls)
            except BaseException:
                connection.close()
                raise
            return cls(connection, str(location))
        path = Path(path)
        if path.exists():
            raise InputError(f"{path} already exists")
        connection = cls._connect(path)
        connection.execute("PRAGMA journal_mode = WAL")
        schema.migrate(connection)
        return cls(connection, path)

    @staticmethod
    def _connect(path: Path) -> sqlite3.Connection:
        connection = sqlite3.connect(
            str(path), timeout=BUSY_TIMEOUT_MS / 1000, isolation_level=None, check_same_thread=False
        )
        try:
            connection.execute(f"PRAGMA busy_timeout = {BUSY_TIMEOUT_MS}")
            connection.execute("PRAGMA foreign_keys = ON")
            # FULL: a committed answer survives a power cut, not only a killed process.
            connection.execute("PRAGMA synchronous = FULL")
        except BaseException:
            connection.close()
            raise
        return connection

    def close(self) -> None:
        """Close the connection (idempotent)."""
        if self._connection is not None:
            self._connection.close()
            self._connection = None

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    # ------------------------------------------------------------------ plumbing

    @property
    def connection(self) -> sqlite3.Connection:
        if self._connection is None:
            raise RuntimeError("the store is closed")
        return self._connection

    @contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        """One write transaction; nested uses join the outermost one."""
        with self._lock:
            if self._depth:
                self._depth += 1
                try:
                    yield self.connection
                finally:
                    self._depth -= 1
                return
            self.connection.execute("BEGIN IMMEDIATE")
            self._depth = 1
            try:
                yield self.connection
            except BaseException:
                self._depth = 0
                self.connection.execute("ROLLBACK")
                raise
            self._depth = 0
            self.connection.execute("COMMIT")

    def execute(self, sql: str, parameters: Sequence[Any] = ()) -> sqlite3.Cursor:
        with self._lock:
            return self.connection.execute(sql, parameters)

    def query(self, sql: str, parameters: Sequence[Any] = ()) -> list[sqlite3.Row]:
        """Rows as tuples (read-only helper)."""
        with self._lock:
            return self.connection.execute(sql, parameters).fetchall()

    @property
    def schema_version(self) -> int:
        if self.is_server:
            from teachbot.store import server

            with self._lock:
                return server.header_version(self.connection)
        return self.query("PRAGMA user_version")[0][0]

    @property
    def is_server(self) -> bool:
        """Whether this knowledge base is on a PostgreSQL server (else an SQLite file)."""
        return isinstance(self.connection, ServerConnection)

    @contextmanager
    def exclusive(self, purpose: str) -> Iterator[None]:
        """Hold a lock named ``purpose`` across processes and robots, or refuse at once.

        Guards work longer than one transaction (``teachbot retrain``): a file takes an
        ``flock`` on ``FILE.PURPOSE-lock`` beside it, a server an advisory lock; both are
        released when the holder exits or dies.

        Raises
        ------
        InputError
            Another process holds it.
        """
        busy = InputError(f"another {purpose} is running on {self.path}; nothing was changed")
        if self.is_server:
            from teachbot.store.server import SessionLock

            with self._lock:
                lock = SessionLock(self.connection, purpose)
                if not lock.acquire(wait=False):
                    raise busy
            try:
                yield
            finally:
                with self._lock:
                    lock.release()
            return
        import fcntl

        with open(Path(f"{self.path}.{purpose}-lock"), "a+") as handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise busy from None
            yield

    # ------------------------------------------------------------------ objects and scenes

    def object_id(self, spec: str) -> int:
        """Id of an object model spec, added if new."""
        with self.transaction() as db:
            row = db.execute("SELECT id FROM objects WHERE spec = ?", (spec,)).fetchone()
            if row:
                return row[0]
            name = (
                spec[len(BUILTIN_PREFIX) :] if spec.startswith(BUILTIN_PREFIX) else Path(spec).stem
            )
            return db.execute(
                "INSERT INTO objects(spec, name) VALUES (?, ?)", (spec, name)
            ).lastrowid

    def add_scene(
        self,
        scene: Scene,
        *,
        relation: str | None = None,
        source: str | None = None,
        session_id: int | None = None,
        label_group: str | None = None,
    ) -> int:
        """Store a scene; mesh paths are made absolute.  Returns its id.

        ``relation`` and ``source`` default to the scene's own.  ``label_group``: the
        scene's relation class as a label (dataset scenes): it is similar to every scene
        of the same group and dissimilar to every scene of another group, without a label
        row per pair.
        """
        reference = Placement(
            _absolute_model(scene.reference.model, scene.base_dir), scene.reference.pose
        )
        obj = Placement(_absolute_model(scene.object.model, scene.base_dir), scene.object.pose)
        relation = scene.relation if relation is None else relation
        source = scene.source if source is None else source
        stored = Scene(scene.name, reference, obj, relation=relation, source=source)
        poses = {"reference": reference.pose.to_json(), "object": obj.pose.to_json()}
        with self.transaction() as db:
            return db.execute(
                "INSERT INTO scenes(name, reference_id, object_id, poses, relation, source,"
                " session_id, scene_json, content_hash, created, label_group)"
                " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    scene.name,
                    self.object_id(reference.model),
                    self.object_id(obj.model),
                    json.dumps(poses),
                    relation,
                    source or "unknown",
                    session_id,
                    json.dumps(stored.to_json()),
                    scene_content_hash(stored),
                    now(),
                    label_group,
                ),
            ).lastrowid

    def scene(self, scene_id: int) -> Scene:
        """The stored scene with this id."""
        rows = self.query(
            "SELECT scene_json, relation, source FROM scenes WHERE id = ?", (scene_id,)
        )
        if not rows:
            raise InputError(f"no scene with id {scene_id}")
        data, relation, source = rows[0]
        scene = scene_from_json(json.loads(data), f"scene {scene_id}", None, check_models=False)
        scene.relation, scene.source = relation, source
        return scene

    def scenes(self, scene_ids: Sequence[int]) -> list[Scene]:
        return [self.scene(i) for i in scene_ids]

    def scene_ids(self, in_database: bool = True) -> list[int]:
        """Scene ids in id order.

        ``in_database``: only the database D — base scenes and demos of finished sessions,
        not the demos of a session still in progress.
        """
        if not in_database:
            return [r[0] for r in self.query("SELECT id FROM scenes ORDER BY id")]
        return self._database_ids.get(self._change_token(), self._read_database_ids)

    def _read_database_ids(self) -> list[int]:
        return [
            r[0]
            for r in self.query(
                # two index scans instead of a join per scene: 2.6× faster at 50,000 scenes
                "SELECT id FROM scenes WHERE session_id IS NULL UNION ALL"
                " SELECT id FROM scenes WHERE session_id IN"
                " (SELECT id FROM sessions WHERE status = 'finished') ORDER BY 1"
            )
        ]

    def scene_relations(self, scene_ids: Sequence[int]) -> list[str | None]:
        return self._scene_column("relation", scene_ids)

    def scene_names(self, scene_ids: Sequence[int]) -> list[str]:
        return self._scene_column("name", scene_ids)

    def _scene_column(self, column: str, scene_ids: Sequence[int]) -> list[Any]:
        """One column of these scenes, in order; reads only their rows unless they are many
        (an oracle or a query card asks for a few scenes of a lifetime's database)."""
        wanted = list(dict.fromkeys(int(i) for i in scene_ids))
        select = f"SELECT id, {column} FROM scenes"  # column: one of the two above
        if len(wanted) > _FEW:
            values = dict(self.query(select))
        else:
            values = {}
            for s in range(0, len(wanted), 500):
                part = wanted[s : s + 500]
                marks = ", ".join("?" * len(part))
                values.update(self.query(f"{select} WHERE id IN ({marks})", part))
        return [values[i] for i in scene_ids]

    def count(self, table: str) -> int:
        if table not in schema.EXPECTED_TABLES:
            raise ValueError(f"unknown table {table}")
        return self.query(f"SELECT COUNT(*) FROM {table}")[0][0]

    # ------------------------------------------------------------------ descriptors

    def put_descriptors(
        self,
        scene_ids: Sequence[int],
        X: np.ndarray,
        preset: str = DEFAULT_PRESET,
        leaf: float = DEFAULT_LEAF,
    ) -> None:
        """Cache descriptors computed elsewhere (e.g. a dataset's)."""
        definition = json.dumps(get_preset(preset).to_json(), sort_keys=True)
        name = get_preset(preset).name
        X = np.asarray(X, dtype="<f8")
        with self.transaction() as db:
            db.executemany(
                "INSERT INTO descriptors(scene_id, preset, leaf, preset_json, vector)"
                " VALUES (?, ?, ?, ?, ?) ON CONFLICT(scene_id, preset, leaf) DO UPDATE SET"
                " preset_json = excluded.preset_json, vector = excluded.vector",
                [
                    (int(i), name, float(leaf), definition, x.tobytes())
                    for i, x in zip(scene_ids, X, strict=True)
                ],
            )

    def descriptors(
        self,
        scene_ids: Sequence[int],
        preset: str = DEFAULT_PRESET,
        leaf: float = DEFAULT_LEAF,
    ) -> np.ndarray:
        """Descriptors of scenes (N, K), from the cache or computed and cached.

        A cached vector computed with a different definition of the preset is recomputed.
        """
        definition = json.dumps(get_preset(preset).to_json(), sort_keys=True)
        name = get_preset(preset).name
        key = (name, float(leaf), definition)
        ids = np.asarray(scene_ids, dtype=np.int64)
        last_ids, last_matrix = self._last_matrix.get(key, (np.zeros(0, np.int64), None))
        if (
            not self._depth
            and last_matrix is not None
            and len(ids) >= len(last_ids) > 0
            and np.array_equal(ids[: len(last_ids)], last_ids)
        ):
            rest = self._read_descriptors(ids[len(last_ids) :].tolist(), preset, leaf, key)
            matrix = np.concatenate([last_matrix, rest]) if len(rest) else last_matrix
            self._last_matrix[key] = (ids, matrix)
            return matrix.copy()
        matrix = self._read_descriptors(scene_ids, preset, leaf, key)
        if not self._depth and len(ids) > _FEW:
            self._last_matrix[key] = (ids, matrix.copy())
        return matrix

    def _read_descriptors(
        self, scene_ids: Sequence[int], preset: str, leaf: float, key: tuple[str, float, str]
    ) -> np.ndarray:
        name, _, definition = key
        cached = self._descriptor_cache.setdefault(key, {})
        if self._depth:  # inside a transaction that may yet roll back: read, do not keep
            cached = dict(cached)
        wanted = [i for i in dict.fromkeys(scene_ids) if i not in cached]
        if wanted:
            select = (
                "SELECT scene_id, vector FROM descriptors"
                " WHERE preset = ? AND leaf = ? AND preset_json = ?"
            )
            if len(wanted) > _FEW:
                chunks = [(select, (name, float(leaf), definition))]
            else:
                chunks = [
                    (
                        select + f" AND scene_id IN ({', '.join('?' * len(part))})",
                        (name, float(leaf), definition, *part),
                    )
                    for part in (wanted[s : s + 500] for s in range(0, len(wanted), 500))
                ]
            for sql, parameters in chunks:
                for scene_id, vector in self.query(sql, parameters):
                    cached[scene_id] = np.frombuffer(vector, dtype="<f8")
        missing = [i for i in wanted if i not in cached]
        if missing:
            computed = np.array([self.scene(i).descriptor(preset, leaf) for i in missing])
            self.put_descriptors(missing, computed, preset, leaf)
            cached.update(zip(missing, computed, strict=True))
        size = get_preset(preset).size
        if not scene_ids:
            return np.zeros((0, size))
        return np.array([cached[i] for i in scene_ids], dtype=np.float64)

    # ------------------------------------------------------------------ metrics (`MetricRows`)

    def _load_metric_blob(self, blob: bytes):
        return _load_metric(blob)  # the module's hook, looked up at each call

    def metric(self, metric_id: int):
        """The metric with this id, loaded without pickle (through the `_load_metric` hook)."""
        rows = self.query("SELECT blob FROM metrics WHERE id = ?", (metric_id,))
        if not rows:
            raise InputError(f"no metric with id {metric_id}")
        return _load_metric(bytes(rows[0][0]))
