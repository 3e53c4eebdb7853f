"""Saving and loading metrics: identical distances, and untrusted files never execute."""

from __future__ import annotations

import io
import json
import pickle
import zipfile

import numpy as np
import pytest

from teachbot.errors import InputError
from teachbot.metrics import METRIC_NAMES, load_metric, make_metric


@pytest.fixture(scope="module")
def fitted(small):
    X, Y = small
    params = {"gb-lmnn": {"n_estimators": 5}}
    return {name: make_metric(name, **params.get(name, {})).fit(X, Y) for name in METRIC_NAMES}


@pytest.mark.parametrize("name", METRIC_NAMES)
def test_save_load_identical_distances(fitted, small, tmp_path, name):
    X, _ = small
    metric = fitted[name]
    path = metric.save(tmp_path / f"{name}.npz")
    for loaded in (load_metric(path), load_metric(path.read_bytes()), load_metric(str(path))):
        assert type(loaded) is type(metric)
        assert loaded.name == name
        assert loaded.block_sizes == metric.block_sizes
        assert loaded.get_params() == metric.get_params()
        np.testing.assert_array_equal(loaded.pairwise(X[:20], X), metric.pairwise(X[:20], X))


def test_unfitted_baseline_round_trips():
    metric = make_metric("js", blocks=[18, 18, 3])
    loaded = load_metric(metric.to_bytes())
    assert loaded.block_sizes is None and loaded.get_params() == metric.get_params()


class _Payload:
    """Unpickling this would create the marker file."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (exec, (f"open({self.marker!r}, 'w').write('pwned')",))


def _archive(**arrays) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)  # object arrays are pickled into the .npy entries
    return buffer.getvalue()


def _header(**changes) -> np.ndarray:
    header = {
        "format": "teachbot-metric",
        "version": 1,
        "kind": "lmnn",
        "params": {},
        "block_sizes": [18, 18, 3],
    }
    header.update(changes)
    return np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)


def test_pickled_object_array_is_refused(tmp_path):
    marker = tmp_path / "pwned"
    data = _archive(header=_header(), L=np.array([_Payload(marker)], dtype=object))
    path = tmp_path / "evil.npz"
    path.write_bytes(data)
    with pytest.raises(InputError):
        load_metric(path)
    with pytest.raises(InputError):
        load_metric(data)
    assert not marker.exists()


def test_pickle_renamed_npz_is_refused(tmp_path):
    marker = tmp_path / "pwned"
    path = tmp_path / "evil.npz"
    path.write_bytes(pickle.dumps(_Payload(marker)))
    with pytest.raises(InputError):
        load_metric(path)
    assert not marker.exists()
    # The payload is real: unpickling it would have written the marker.
    pickle.loads(path.read_bytes())
    assert marker.exists()


def test_pickled_header_is_refused(tmp_path):
    marker = tmp_path / "pwned"
    data = _archive(header=np.array([_Payload(marker)], dtype=object), L=np.eye(39))
    with pytest.raises(InputError):
        load_metric(data)
    assert not marker.exists()


@pytest.mark.parametrize(
    "header",
    [
        _header(params={"k": {"__class__": "os.system"}}),
        _header(params={"k": [1, 2]}),
        _header(params={"no_such_param": 1}),
        _header(block_sizes="18,18,3"),
        _header(block_sizes=[18, 18, 2.5]),
        _header(block_sizes=None),
        _header(kind="os.system"),
        _header(kind=["lmnn"]),
        _header(format="something-else"),
        _header(version=99),
        np.frombuffer(b"not json", dtype=np.uint8),
        np.frombuffer(b"[1, 2]", dtype=np.uint8),
        np.array([1.0, 2.0]),
    ],
)
def test_malformed_headers_are_refused(header):
    with pytest.raises(InputError):
        load_metric(_archive(header=header, L=np.eye(39)))


@pytest.mark.parametrize(
    "arrays",
    [
        {},  # L missing
        {"L": np.eye(39), "extra": np.zeros(2)},
        {"L": np.eye(20)},
        {"L": np.full((39, 39), np.nan)},
        {"L": np.array(["a"] * 39)},
    ],
)
def test_malformed_arrays_are_refused(arrays):
    with pytest.raises(InputError):
        load_metric(_archive(header=_header(), **arrays))


def test_cyclic_tree_is_refused(fitted):
    metric = fitted["gb-lmnn"]
    arrays = dict(metric._arrays())
    left = arrays["tree_left"].copy()
    inner = np.nonzero(left != -1)[0]
    left[inner[0]] = inner[0]  # a node that is its own child: traversal would never end
    arrays["tree_left"] = left
    header = _header(kind="gb-lmnn", params=metric.get_params())
    with pytest.raises(InputError):
        load_metric(_archive(header=header, **arrays))


def test_chi2_lmnn_map_must_stay_stochastic(fitted):
    metric = fitted["chi2-lmnn"]
    arrays = dict(metric._arrays())
    arrays["L"] = arrays["L"] * 2.0
    header = _header(kind="chi2-lmnn", params=metric.get_params())
    with pytest.raises(InputError):
        load_metric(_archive(header=header, **arrays))


def test_not_a_metric_file(tmp_path):
    with pytest.raises(InputError):
        load_metric(tmp_path / "missing.npz")
    (tmp_path / "text.npz").write_text("hello")
    with pytest.raises(InputError):
        load_metric(tmp_path / "text.npz")
    single = io.BytesIO()
    np.save(single, np.eye(3))
    with pytest.raises(InputError):
        load_metric(single.getvalue())


def test_zip_bomb_is_refused(monkeypatch):
    import teachbot.metrics.io as metric_io

    monkeypatch.setattr(metric_io, "MAX_UNCOMPRESSED", 1000)
    data = _archive(header=_header(), L=np.zeros((39, 39)))
    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        assert sum(i.file_size for i in archive.infolist()) > 1000
    with pytest.raises(InputError, match="refusing"):
        load_metric(data)


def test_unfitted_learned_metric_cannot_be_saved(tmp_path):
    with pytest.raises(RuntimeError):
        make_metric("lmnn").save(tmp_path / "x.npz")
    assert not (tmp_path / "x.npz").exists()


def test_numpy_parameters_are_saved_as_numbers(small):
    X, Y = small
    metric = make_metric("lmnn", k=np.int64(2), margin=np.float64(1.0)).fit(X, Y)
    loaded = load_metric(metric.to_bytes())
    assert loaded.get_params()["k"] == 2
    np.testing.assert_array_equal(loaded.pairwise(X), metric.pairwise(X))
