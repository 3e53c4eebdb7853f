"""Fuzzing the scene parser: every mutated scene file loads or raises `InputError`.

A seeded mutator (tests/fuzz_mutations.py) changes the example scenes a few thousand times,
both as JSON documents and as bytes; the run stops early at its time budget, so the test is
bounded on a loaded machine.  A case that fails prints its seed.
"""

from __future__ import annotations

import json
import math
import random
import time
from pathlib import Path

from teachbot.errors import InputError
from teachbot.scene import load_scene
from tests.fuzz_mutations import mutate_bytes, mutate_json

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
CASES = 3000
BUDGET_SECONDS = 60.0


def _try(path: Path, seed: int, outcomes: dict[str, int]) -> None:
    try:
        scene = load_scene(path)
        scene.reference_model()
        scene.object_model()
        for placement in (scene.reference, scene.object):
            assert all(math.isfinite(v) for v in placement.pose.translation)
            assert all(abs(v) <= 100 for v in placement.pose.translation)
        outcomes["loaded"] += 1
    except InputError:
        outcomes["refused"] += 1
    except Exception as exc:  # pragma: no cover - the failure this test looks for
        raise AssertionError(f"seed {seed}: {type(exc).__name__}: {exc}") from exc


def test_mutated_scene_files_load_or_are_input_errors(tmp_path):
    bases = [json.loads(p.read_text()) for p in sorted(EXAMPLES.glob("*.json"))]
    texts = [p.read_bytes() for p in sorted(EXAMPLES.glob("*.json"))]
    outcomes = {"loaded": 0, "refused": 0}
    started = time.monotonic()
    done = 0
    for seed in range(CASES):
        if time.monotonic() - started > BUDGET_SECONDS:
            break
        rng = random.Random(seed)
        path = tmp_path / f"case{seed % 10}.json"
        if seed % 2:
            document = mutate_json(rng.choice(bases), rng)
            path.write_text(json.dumps(document))  # NaN and Infinity become JSON's extensions
        else:
            path.write_bytes(mutate_bytes(rng.choice(texts), rng))
        _try(path, seed, outcomes)
        done += 1
    assert done >= 500, f"only {done} cases in {BUDGET_SECONDS} s"
    assert outcomes["loaded"] > 0 and outcomes["refused"] > 0, outcomes
