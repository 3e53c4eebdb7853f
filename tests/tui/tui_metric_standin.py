"""Stand-in for teachbot.metrics's loader while that package is still being written.

Only installed when ``teachbot.metrics`` has no ``load_metric``; remove once it lands.
"""

from __future__ import annotations

import teachbot.metrics as metrics
from teachbot.metrics.baselines import Baseline, baseline


class _Chi2(Baseline):
    def to_bytes(self) -> bytes:
        return self.kind.encode()


def install() -> None:
    if hasattr(metrics, "load_metric"):
        return

    def load_metric(blob):
        return _Chi2(kind=bytes(blob).decode())

    def make_metric(name, **params):
        return _Chi2(kind=name)

    metrics.load_metric = load_metric
    metrics.make_metric = make_metric
    metrics.baseline = lambda name: _Chi2(kind=name)
    metrics.METRIC_NAMES = ("chi2",)
    metrics.DISPLAY_NAMES = ("Chi2",)
    _ = baseline
