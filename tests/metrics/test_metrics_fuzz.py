"""Fuzzing `load_metric`: every mutated metric file loads (and measures) or is an `InputError`.

Valid files of every kind (a baseline, LMNN, χ²-LMNN and GB-LMNN, fitted on a small
problem) are mutated a few thousand times by a seeded mutator: their JSON header as a
document, their arrays (shapes, dtypes, values), and the archive's bytes.  A file that loads
must also give finite or infinite (never an exception) distances.  The run stops at its
time budget; a failing case prints its seed.
"""

from __future__ import annotations

import io
import json
import random
import time
import zipfile

import numpy as np
import pytest

from teachbot.errors import InputError
from teachbot.metrics import GBLMNN, LMNN, Chi2LMNN, baseline, load_metric
from tests.fuzz_mutations import NASTY_VALUES, mutate_bytes, mutate_json
from tests.metrics.metric_synthetic import make_histograms, similarity_from_labels

CASES = 3000
BUDGET_SECONDS = 90.0


@pytest.fixture(scope="module")
def valid_files() -> list[bytes]:
    X, labels = make_histograms(n=24, classes=3, seed=0)
    Y = similarity_from_labels(labels)
    metrics = [
        baseline("chi2"),
        LMNN(max_iter=5, max_outer=1).fit(X, Y),
        Chi2LMNN(max_iter=5, max_outer=1).fit(X, Y),
        GBLMNN(n_estimators=3, lmnn_max_iter=5, max_depth=2, min_samples_leaf=2).fit(X, Y),
    ]
    return [m.to_bytes() for m in metrics]


def _arrays(blob: bytes) -> dict[str, np.ndarray]:
    with np.load(io.BytesIO(blob), allow_pickle=False) as data:
        return {name: data[name] for name in data.files}


def _pack(arrays: dict[str, np.ndarray]) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def _mutate_array(array: np.ndarray, rng: random.Random) -> np.ndarray:
    choice = rng.random()
    if choice < 0.25 and array.size:
        out = np.array(array, dtype=np.float64)
        out.flat[rng.randrange(out.size)] = rng.choice([np.nan, np.inf, 1e308, -1e308, 0.0, 1e7])
        return out
    if choice < 0.45:
        return array.reshape(-1)[: rng.randrange(array.size + 1)] if array.size else array
    if choice < 0.6:
        return array.astype(rng.choice([np.int8, np.float32, np.uint64, np.complex128, np.bool_]))
    if choice < 0.75 and array.size and array.dtype.kind in "iu":
        out = np.array(array, dtype=np.int64)
        out.flat[rng.randrange(out.size)] = rng.choice([-5, -1, 0, 10**6, 2**40])
        return out
    if choice < 0.9:
        return np.zeros(rng.choice([(0,), (3, 3), (1, 1000), (2, 2, 2)]))
    return np.array(["text"])


def mutate_metric(blob: bytes, rng: random.Random) -> bytes:
    arrays = _arrays(blob)
    kind = rng.random()
    if kind < 0.35:
        header = json.loads(bytes(arrays["header"]).decode())
        mutated = mutate_json(header, rng)
        try:
            raw = json.dumps(mutated).encode()
        except (ValueError, RecursionError):
            raw = b"{"
        arrays["header"] = np.frombuffer(raw, np.uint8)
        return _pack(arrays)
    if kind < 0.7:
        name = rng.choice(sorted(arrays))
        if rng.random() < 0.15:
            del arrays[name]
        elif rng.random() < 0.1:
            arrays[rng.choice(["extra", "L", "margin", "tree_value"])] = np.array(
                [rng.choice([v for v in NASTY_VALUES if isinstance(v, int | float)])]
            )
        else:
            arrays[name] = _mutate_array(arrays[name], rng)
        return _pack(arrays)
    if kind < 0.8:  # a valid archive with an entry that is no .npy
        buffer = io.BytesIO()
        with zipfile.ZipFile(buffer, "w") as archive:
            archive.writestr("header.npy", mutate_bytes(blob[:200], rng))
        return buffer.getvalue()
    return mutate_bytes(blob, rng)


def test_mutated_metric_files_load_or_are_input_errors(valid_files):
    X = np.random.default_rng(1).dirichlet(np.ones(18), size=5)
    X = np.hstack([X, np.random.default_rng(2).dirichlet(np.ones(18), 5), np.full((5, 3), 1 / 3)])
    outcomes = {"loaded": 0, "refused": 0}
    started = time.monotonic()
    done = 0
    for seed in range(CASES):
        if time.monotonic() - started > BUDGET_SECONDS:
            break
        rng = random.Random(seed)
        data = mutate_metric(rng.choice(valid_files), rng)
        try:
            metric = load_metric(data)
        except InputError:
            outcomes["refused"] += 1
        except Exception as exc:  # pragma: no cover - the failure this test looks for
            raise AssertionError(f"seed {seed}: {type(exc).__name__}: {exc}") from exc
        else:
            outcomes["loaded"] += 1
            with np.errstate(all="ignore"):
                try:
                    width = metric.n_features_ if metric.block_sizes else X.shape[1]
                    distances = metric.pairwise(X[:, :width])
                except InputError:
                    pass  # a baseline whose blocks do not fit these descriptors says so
                else:
                    assert distances.shape == (5, 5), f"seed {seed}"
                    assert not np.any(np.isnan(distances)), f"seed {seed}: NaN distances"
        done += 1
    assert done >= 500, f"only {done} cases in {BUDGET_SECONDS} s"
    assert outcomes["loaded"] > 0 and outcomes["refused"] > 0, outcomes
