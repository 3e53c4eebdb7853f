"""The lifelong database (DESIGN.md §8): `Store` and the building of the default database.

``from teachbot.store import Store``; see `teachbot.store.database` for the tables' meaning,
`teachbot.store.schema` for the schema and its checks, `teachbot.store.building` for the
default database built on first use, `teachbot.store.merging` for ``teachbot db import``,
`teachbot.store.demo_sets` for the start screen's built-in demo sets.
"""

from teachbot.store import server
from teachbot.store.building import build_default_on_server, ensure_default_database
from teachbot.store.database import LABEL_PRECEDENCE, MetricInfo, Store, scene_content_hash
from teachbot.store.location import ServerLocation
from teachbot.store.schema import APPLICATION_ID, SCHEMA_VERSION

# `Store.open` builds a missing database with these (the builders sit above `Store`), and
# `ServerLocation.exists` asks the server with this (the server module sits above it).
Store.default_builder = ensure_default_database
Store.default_server_builder = build_default_on_server
ServerLocation.probe = server.holds_knowledge_base

__all__ = [
    "APPLICATION_ID",
    "LABEL_PRECEDENCE",
    "SCHEMA_VERSION",
    "MetricInfo",
    "Store",
    "scene_content_hash",
]
