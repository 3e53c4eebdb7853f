"""Ensure a database exists with a slow stand-in builder that logs each build.

usage: python build_worker.py DB LOG   (DB: a file, or a PostgreSQL URL)
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from standin import line_descriptors, make_store

from teachbot.store import Store, server
from teachbot.store.building import ensure_default_database
from teachbot.store.location import is_server_url


def slow_builder(path: Path, progress) -> None:
    with open(sys.argv[2], "a") as log:
        log.write(f"{os.getpid()}\n")
    time.sleep(1.0)
    store, _ = make_store(path, [0.0, 1.0, 2.0], ["a", "a", "b"])
    store.close()


if __name__ == "__main__":
    assert line_descriptors  # imported for the builtin model registration side effect
    if is_server_url(sys.argv[1]):  # the first use of an empty server database
        server.default_builder = slow_builder
        Store.open(sys.argv[1]).close()
    else:
        ensure_default_database(Path(sys.argv[1]), builder=slow_builder)
    print("ok", flush=True)
