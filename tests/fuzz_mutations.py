"""A seeded mutator of JSON documents and bytes for the fuzz tests (no dependency).

`mutate_json` changes one place of a parsed document (a value replaced by one of
`NASTY_VALUES`, a key dropped or added, a list shortened or lengthened, deep nesting);
`mutate_bytes` flips, inserts, deletes or truncates bytes.  Both take a `random.Random`,
so a failing case is reproduced from its seed.
"""

from __future__ import annotations

import copy
import math
import random
from typing import Any

NASTY_VALUES: list[Any] = [
    None,
    True,
    False,
    0,
    -1,
    1,
    2**31,
    10**30,
    -(10**30),
    0.5,
    1e308,
    -1e308,
    1e-320,
    math.nan,
    math.inf,
    -math.inf,
    "",
    "x",
    "[/]",
    "\x1b[2J",
    "builtin:nope",
    "builtin:box",
    "../../etc/passwd",
    "/etc/passwd",
    "a" * 5000,
    [],
    {},
    [1, 2],
    [0.0, 0.0, 0.0],
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0],
    [[[[[]]]]],
    {"a": {"b": {"c": []}}},
]


def _places(node: Any, path: tuple = ()) -> list[tuple]:
    found = [path]
    if len(path) > 20:  # inside a deep nest: its outer levels are places enough
        return found
    if isinstance(node, dict):
        for key, value in node.items():
            found += _places(value, (*path, key))
    elif isinstance(node, list):
        for index, value in enumerate(node):
            found += _places(value, (*path, index))
    return found


def _get(node: Any, path: tuple) -> Any:
    for step in path:
        node = node[step]
    return node


def _deep(depth: int) -> Any:
    value: Any = []
    for _ in range(depth):
        value = [value]
    return value


def mutate_json(document: Any, rng: random.Random) -> Any:
    """A copy of ``document`` with one to three random changes."""
    result = copy.deepcopy(document)
    for _ in range(rng.randint(1, 3)):
        places = _places(result)
        path = rng.choice(places)
        if not path:
            if rng.random() < 0.2:
                return rng.choice(NASTY_VALUES)
            continue
        parent, key = _get(result, path[:-1]), path[-1]
        action = rng.random()
        if action < 0.55:
            parent[key] = copy.deepcopy(rng.choice(NASTY_VALUES))
        elif action < 0.7 and isinstance(parent, dict):
            del parent[key]
        elif action < 0.8 and isinstance(parent, list):
            if rng.random() < 0.5:
                parent.pop(key)
            else:
                parent.insert(key, copy.deepcopy(rng.choice(NASTY_VALUES)))
        elif action < 0.9 and isinstance(parent, dict):
            parent[rng.choice(["extra", "model", "rotation", "kind", "params"])] = copy.deepcopy(
                rng.choice(NASTY_VALUES)
            )
        else:
            parent[key] = _deep(rng.choice([10, 100, 500]))  # json.dumps stops near 1000
    return result


def deeply_nested(prefix: bytes, depth: int = 100_000) -> bytes:
    """``prefix`` followed by ``depth`` opening brackets: JSON too deep for a recursive parser."""
    return prefix + b"[" * depth + b"]" * depth


def mutate_bytes(data: bytes, rng: random.Random) -> bytes:
    """``data`` with a few bytes flipped, inserted, deleted, or cut short."""
    if rng.random() < 0.02:
        return deeply_nested(data[: rng.randrange(1, max(2, len(data)))])
    out = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        if not out:
            out += bytes([rng.randrange(256)])
            continue
        action = rng.random()
        where = rng.randrange(len(out))
        if action < 0.4:
            out[where] = rng.randrange(256)
        elif action < 0.6:
            out[where:where] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 8)))
        elif action < 0.8:
            del out[where : where + rng.randint(1, 16)]
        else:
            del out[where:]
    return bytes(out)
