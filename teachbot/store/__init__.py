"""The lifelong database (DESIGN.md §8): `Store` and the building of the default database.

``from teachbot.store import Store``; see `teachbot.store.database` for the tables' meaning,
`teachbot.store.schema` for the schema and its checks, `teachbot.store.building` for the
default database built on first use, `teachbot.store.merging` for ``teachbot db import``.
"""

from teachbot.store.building import ensure_default_database
from teachbot.store.database import LABEL_PRECEDENCE, MetricInfo, Store, scene_content_hash
from teachbot.store.schema import APPLICATION_ID, SCHEMA_VERSION

# `Store.open` builds a missing database with this (the builder sits above `Store`).
Store.default_builder = ensure_default_database

__all__ = [
    "APPLICATION_ID",
    "LABEL_PRECEDENCE",
    "SCHEMA_VERSION",
    "MetricInfo",
    "Store",
    "scene_content_hash",
]
