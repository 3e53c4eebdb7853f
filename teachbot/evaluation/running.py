"""What the long experiments (`generalize`, `interactive`) share: timed messages, the dataset."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any


def timed_messages(message: Callable[[str], None] | None, started: float) -> Callable[[str], None]:
    """``say(text)``: ``message`` the text after the seconds since ``started``; silent if None."""

    def say(text: str) -> None:
        if message is not None:
            message(f"[{time.perf_counter() - started:6.1f} s] {text}")

    return say


def dataset_or_default(dataset: Any, seed: int, say: Callable[[str], None]) -> Any:
    """``dataset``, or the default synthetic dataset of ``seed`` when it is None."""
    if dataset is not None:
        return dataset
    from teachbot.datasets import default_dataset

    say("generating the synthetic dataset")
    return default_dataset(seed=seed)
