"""Fixtures shared by every area: the two database back ends.

A test that takes ``db_location`` (or ``new_db_location``) runs twice: on an SQLite file and
on a PostgreSQL server database.  The PostgreSQL variant needs a server: set
``TEACHBOT_TEST_PG`` to the URL of a database the tests may log in to with the right to
create databases (``.ci/run`` starts a throw-away server and sets it); each test gets new
databases of its own, dropped afterwards.  Without the variable the PostgreSQL variants are
skipped, saying so.
"""

from __future__ import annotations

import os
import uuid
from urllib.parse import urlsplit, urlunsplit

import pytest

PG_ENV = "TEACHBOT_TEST_PG"
BACKENDS = ("sqlite", "postgresql")


def _admin_url() -> str:
    url = os.environ.get(PG_ENV)
    if not url:
        pytest.skip(
            f"PostgreSQL variant: set {PG_ENV} to a server URL, e.g. "
            "postgresql://postgres@127.0.0.1:55432/postgres (.ci/run does)"
        )
    return url


def _with_database(url: str, name: str) -> str:
    parts = urlsplit(url)
    return urlunsplit((parts.scheme, parts.netloc, f"/{name}", parts.query, ""))


@pytest.fixture(params=BACKENDS)
def backend(request) -> str:
    """``"sqlite"`` or ``"postgresql"`` (skipped without a server)."""
    if request.param == "postgresql":
        _admin_url()
    return request.param


@pytest.fixture
def new_server_location():
    """``new_server_location(name)``: a new empty database on the test server (skipped
    without one), dropped at the end of the test with any connections left to it."""
    created: list[str] = []

    def make(name: str = "db"):
        import psycopg

        from teachbot.store.location import ServerLocation

        database = f"teachbot_test_{name}_{uuid.uuid4().hex[:12]}"
        with psycopg.connect(_admin_url(), autocommit=True) as admin:
            admin.execute(f'CREATE DATABASE "{database}"')
        created.append(database)
        return ServerLocation(_with_database(_admin_url(), database))

    yield make
    if created:
        import psycopg

        with psycopg.connect(_admin_url(), autocommit=True) as admin:
            for database in created:
                admin.execute(f'DROP DATABASE IF EXISTS "{database}" WITH (FORCE)')


@pytest.fixture
def new_db_location(backend, tmp_path, new_server_location):
    """``new_db_location(name)``: a location where no database is yet, on this back end:
    a file path in ``tmp_path``, or a new empty database on the test server."""

    def make(name: str = "db"):
        if backend == "sqlite":
            return tmp_path / f"{name}.sqlite"
        return new_server_location(name)

    return make


@pytest.fixture
def db_location(new_db_location):
    """A location for one new database on each back end (see `new_db_location`)."""
    return new_db_location("db")
