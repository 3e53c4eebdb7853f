"""Where a knowledge base lives: an SQLite file (a path) or a PostgreSQL server (a URL).

``--db`` and ``TEACHBOT_DB`` take either.  A URL may carry a password, so a `ServerLocation`
prints as its *masked* form (no password, no ``password=`` parameter): it is safe to put in
messages, logs and ``--json`` output, and only `ServerLocation.url` holds what was given.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar
from urllib.parse import parse_qsl, urlencode, urlsplit, urlunsplit

from teachbot.errors import InputError

URL_SCHEMES = ("postgresql", "postgres")
_SECRET_PARAMETERS = frozenset({"password", "passfile", "sslpassword"})


def is_server_url(text: str) -> bool:
    """Whether ``text`` is a PostgreSQL URL (``postgresql://…`` or ``postgres://…``)."""
    scheme, sep, _ = str(text).partition("://")
    return bool(sep) and scheme.lower() in URL_SCHEMES


def mask_url(url: str) -> str:
    """``url`` without its password (in the user part or as a parameter)."""
    parts = urlsplit(url)
    netloc = parts.netloc
    if "@" in netloc:
        user, _, host = netloc.rpartition("@")
        netloc = f"{user.partition(':')[0]}@{host}"
    query = urlencode(
        [(k, v) for k, v in parse_qsl(parts.query) if k.lower() not in _SECRET_PARAMETERS]
    )
    return urlunsplit((parts.scheme, netloc, parts.path, query, ""))


@dataclass(frozen=True)
class ServerLocation:
    """A PostgreSQL database given by URL; ``str()`` is the masked URL."""

    url: str = field(repr=False)

    def __post_init__(self) -> None:
        if not is_server_url(self.url):
            raise InputError(f"not a PostgreSQL URL: {mask_url(self.url)}")
        if not urlsplit(self.url).path.strip("/"):
            raise InputError(f"{mask_url(self.url)} names no database (postgresql://HOST/DBNAME)")

    def __str__(self) -> str:
        return mask_url(self.url)

    def __repr__(self) -> str:
        return f"ServerLocation({str(self)!r})"

    # ``probe(location)``: whether the server database holds a knowledge base; `teachbot.store`
    # sets it to `server.holds_knowledge_base` (the server module sits above this one).
    probe: ClassVar[Callable[[ServerLocation], bool] | None] = None

    def exists(self) -> bool:
        """Whether the server database holds a teachbot knowledge base already."""
        if ServerLocation.probe is None:
            raise RuntimeError("no server probe (import teachbot.store)")
        return ServerLocation.probe(self)


Location = Path | ServerLocation


def parse_location(value: str | Path | ServerLocation) -> Location:
    """A ``--db`` value as a `Path` or a `ServerLocation`."""
    if isinstance(value, ServerLocation | Path):
        return value
    return ServerLocation(value) if is_server_url(value) else Path(value)
