"""``features="sqrt"``: LMNN and GB-LMNN learning on the square roots of the histograms."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

from teachbot.errors import InputError
from teachbot.metrics import GBLMNN, LMNN, TUNED_PARAMS, load_metric, make_metric
from teachbot.metrics.baselines import euclidean_distances
from teachbot.metrics.local import fit_local_metric


def _hellinger(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    return euclidean_distances(np.sqrt(A), np.sqrt(B))


def _rewrite_header(blob: bytes, change) -> bytes:
    """The metric file ``blob`` with its JSON header passed through ``change``."""
    with np.load(io.BytesIO(blob), allow_pickle=False) as archive:
        arrays = {name: archive[name] for name in archive.files}
    header = json.loads(arrays.pop("header").tobytes())
    change(header)
    raw = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, header=raw, **arrays)
    return buffer.getvalue()


def test_the_tuned_linear_kinds_learn_on_square_roots():
    assert TUNED_PARAMS["lmnn"]["features"] == "sqrt"
    assert TUNED_PARAMS["gb-lmnn"]["features"] == "sqrt"
    assert LMNN().features == "raw" and GBLMNN().features == "raw"  # plain class defaults


@pytest.mark.parametrize("features", ["raw", "sqrt"])
def test_a_map_held_at_its_start_is_the_distance_of_its_features(small, features):
    """Pulled hard to the scaled identity, LMNN ranks as Euclidean resp. Hellinger does."""
    X, Y = small
    metric = LMNN(features=features, prior_strength=1e6).fit(X, Y)
    expected = _hellinger(X, X) if features == "sqrt" else euclidean_distances(X, X)
    D = metric.pairwise(X)
    ratio = D[expected > 0] / expected[expected > 0]
    np.testing.assert_allclose(ratio, np.median(ratio), rtol=1e-3)


@pytest.mark.parametrize("kind", [LMNN, GBLMNN])
def test_sqrt_distances_are_those_of_the_mapped_square_roots(small, kind):
    X, Y = small
    params = {"n_estimators": 5} if kind is GBLMNN else {}
    metric = kind(features="sqrt", **params).fit(X, Y)
    Z = metric.transform(X)
    np.testing.assert_allclose(
        metric.pairwise(X[:10], X), euclidean_distances(Z[:10], Z), atol=1e-12
    )
    raw = kind(features="raw", **params).fit(X, Y)
    assert not np.allclose(raw.pairwise(X[:10], X), metric.pairwise(X[:10], X))


def test_sqrt_refuses_negative_descriptors(small):
    X, Y = small
    with pytest.raises(InputError, match="non-negative"):
        LMNN(features="sqrt").fit(X - 0.5, Y)
    fitted = LMNN(features="sqrt").fit(X, Y)
    with pytest.raises(InputError, match="non-negative"):
        fitted.pairwise(X - 0.5)


@pytest.mark.parametrize("value", ["log", "", None, 1])
def test_unknown_features_are_refused(small, value):
    X, Y = small
    for kind in (LMNN, GBLMNN):
        with pytest.raises(InputError, match="features"):
            kind(features=value).fit(X, Y)


def test_starts_of_other_features_are_refused(small):
    X, Y = small
    raw = LMNN(features="raw").fit(X, Y)
    with pytest.raises(InputError, match="features"):
        LMNN(features="sqrt", init=raw).fit(X, Y)
    with pytest.raises(InputError, match="features"):
        GBLMNN(features="sqrt", linear=raw, n_estimators=2).fit(X, Y)
    LMNN(features="sqrt", init=raw.L_).fit(X, Y)  # a bare map is taken as given


@pytest.mark.parametrize("name", ["lmnn", "gb-lmnn"])
def test_saved_sqrt_metrics_load_with_their_features(small, name):
    X, Y = small
    metric = make_metric(name, **({"n_estimators": 5} if name == "gb-lmnn" else {})).fit(X, Y)
    loaded = load_metric(metric.to_bytes())
    assert loaded.features == "sqrt"
    np.testing.assert_array_equal(loaded.pairwise(X[:10], X), metric.pairwise(X[:10], X))


@pytest.mark.parametrize("name", ["lmnn", "gb-lmnn"])
def test_files_from_before_the_parameter_load_as_raw(small, name):
    """Older files have no 'features': they mapped the raw descriptor, whatever
    `make_metric` chooses today."""
    X, Y = small
    kind = LMNN if name == "lmnn" else GBLMNN
    metric = kind(features="raw", **({"n_estimators": 5} if name == "gb-lmnn" else {}))
    metric.fit(X, Y)
    old = _rewrite_header(metric.to_bytes(), lambda header: header["params"].pop("features"))
    loaded = load_metric(old)
    assert loaded.features == "raw"
    np.testing.assert_array_equal(loaded.pairwise(X[:10], X), metric.pairwise(X[:10], X))


def test_a_file_with_unknown_features_is_refused(small):
    X, Y = small
    blob = make_metric("lmnn").fit(X, Y).to_bytes()
    for value in ("log", 3, None):
        bad = _rewrite_header(blob, lambda header, v=value: header["params"].update(features=v))
        with pytest.raises(InputError, match="features"):
            load_metric(bad)


@pytest.mark.parametrize("name", ["lmnn", "gb-lmnn"])
def test_a_local_metric_keeps_the_priors_features(small, name):
    X, Y = small
    prior = make_metric(name, **({"n_estimators": 5} if name == "gb-lmnn" else {})).fit(X, Y)
    local = fit_local_metric(prior, X[:25], Y[:25, :25])
    assert local.features == prior.features == "sqrt"
