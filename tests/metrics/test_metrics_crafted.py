"""Crafted metric files: every one is refused with `InputError`, quickly, before any work."""

from __future__ import annotations

import io
import json
import pickle
import time

import numpy as np
import pytest

from teachbot.errors import InputError
from teachbot.metrics import load_metric

SIZES = [18, 18, 3]
K = sum(SIZES)


def npz(header: object, **arrays: np.ndarray) -> bytes:
    raw = header if isinstance(header, bytes) else json.dumps(header).encode()
    buffer = io.BytesIO()
    np.savez_compressed(buffer, header=np.frombuffer(raw, np.uint8), **arrays)
    return buffer.getvalue()


def lmnn_header(**params) -> dict:
    base = {"k": 3, "margin": 1.0, "max_iter": 100, "max_outer": 8, "slack": 1.0}
    return {
        "format": "teachbot-metric",
        "version": 1,
        "kind": "lmnn",
        "params": {**base, **params},
        "block_sizes": SIZES,
    }


def lmnn_file(L=None, **params) -> bytes:
    return npz(lmnn_header(**params), L=np.eye(K) if L is None else L)


def trees_file(count: int) -> bytes:
    header = {**lmnn_header(), "kind": "gb-lmnn"}
    header["params"] = {"k": 3, "n_estimators": 50}
    nodes = count
    return npz(  # one output per tree node: a million trees fit in a small file
        header,
        L=np.eye(K)[:1],
        tree_offsets=np.arange(count + 1, dtype=np.int64),
        tree_left=np.full(nodes, -1, dtype=np.int64),
        tree_right=np.full(nodes, -1, dtype=np.int64),
        tree_feature=np.full(nodes, -2, dtype=np.int64),
        tree_threshold=np.full(nodes, -2.0),
        tree_value=np.zeros((nodes, 1)),
    )


def test_the_valid_files_load():
    metric = load_metric(lmnn_file())
    X = np.random.default_rng(0).random((4, K))
    assert np.all(np.isfinite(metric.pairwise(X)))
    assert load_metric(trees_file(3)).pairwise(X).shape == (4, 4)


def _nested(depth: int) -> bytes:
    inner = "[" * depth + "]" * depth
    return (
        '{"format": "teachbot-metric", "version": 1, "kind": "lmnn", "params": {"k": '
        + inner
        + "}}"
    ).encode()


CRAFTED = {
    "deeply nested header": lambda: npz(_nested(100_000), L=np.eye(K)),
    "4,300-digit integer": lambda: npz(
        (
            '{"format": "teachbot-metric", "version": 1, "kind": "lmnn", "params": {"k": '
            + "9" * 5000
            + '}, "block_sizes": [18, 18, 3]}'
        ).encode(),
        L=np.eye(K),
    ),
    "NaN in the header": lambda: npz(
        b'{"format": "teachbot-metric", "version": 1, "kind": "lmnn", "params": {"margin": NaN},'
        b' "block_sizes": [18, 18, 3]}',
        L=np.eye(K),
    ),
    "a million one-node trees": lambda: trees_file(1_000_000),
    "L = 1e308": lambda: lmnn_file(L=np.full((K, K), 1e308)),
    "L = 0": lambda: lmnn_file(L=np.zeros((K, K))),
    "L of no rows": lambda: lmnn_file(L=np.zeros((0, K))),
    "k = -5": lambda: lmnn_file(k=-5),
    "k = 'abc'": lambda: lmnn_file(k="abc"),
    "k = 2.5": lambda: lmnn_file(k=2.5),
    "max_iter = 1e12": lambda: lmnn_file(max_iter=1e12),
    "margin = -1": lambda: lmnn_file(margin=-1.0),
    "blocks = 'abc'": lambda: lmnn_file(blocks="abc"),
    "huge block sizes": lambda: npz({**lmnn_header(), "block_sizes": [10**9]}, L=np.eye(3)),
    "a raw pickle": lambda: pickle.dumps({"L": np.eye(3)}),
    "an npy, not an npz": lambda: _npy(np.eye(3)),
    "an object array": lambda: _object_npz(),
    "an array header claiming 10^12 entries": lambda: _huge_npy_header(),
    "bytes": lambda: b"\x00" * 64,
}


def _npy(array) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array)
    return buffer.getvalue()


def _object_npz() -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, header=np.array([{"x": 1}], dtype=object), L=np.eye(3))
    return buffer.getvalue()


def _huge_npy_header() -> bytes:
    import zipfile

    header = json.dumps(lmnn_header()).encode()
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        archive.writestr("header.npy", _npy(np.frombuffer(header, np.uint8)))
        big = io.BytesIO()
        np.lib.format.write_array_header_1_0(
            big, {"descr": "<f8", "fortran_order": False, "shape": (1_000_000, 1_000_000)}
        )
        archive.writestr("L.npy", b"\x93NUMPY\x01\x00" + big.getvalue()[8:] + b"\x00" * 16)
    return buffer.getvalue()


@pytest.mark.parametrize("case", sorted(CRAFTED))
def test_crafted_file_is_an_input_error(case):
    data = CRAFTED[case]()
    started = time.perf_counter()
    with pytest.raises(InputError):
        load_metric(data)
    assert time.perf_counter() - started < 5.0


def test_crafted_file_on_disk_names_the_file(tmp_path):
    path = tmp_path / "m.npz"
    path.write_bytes(lmnn_file(k=-5))
    with pytest.raises(InputError, match=str(path)) as info:
        load_metric(path)
    assert "'k'" in str(info.value)


@pytest.mark.parametrize(
    "params",
    [{"impostors": 0}, {"impostors": 10**9}, {"batch": -3}, {"batch_rounds": 0}],
)
def test_fit_schedule_parameters_of_a_saved_metric_are_bounded(params):
    from teachbot.metrics.io import check_parameters

    with pytest.raises(InputError, match="must be"):
        check_parameters(params, "crafted.npz")
    check_parameters({"batch": None, "impostors": 50, "batch_rounds": 3}, "ok.npz")
