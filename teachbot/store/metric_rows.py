"""`MetricRows`: the fitted metrics of the `Store` (DESIGN.md §8) and which is the prior.

A mixin of `teachbot.store.database.Store`, which supplies ``query``, ``transaction``,
``path`` and ``metric`` (loading a blob, through the hook tests stand in for).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from teachbot.descriptor import DEFAULT_PRESET, get_preset
from teachbot.errors import InputError
from teachbot.store import schema


def _metric_parameters(metric: Any) -> dict[str, Any]:
    get_params = getattr(metric, "get_params", None)
    if get_params is None:
        return {}
    params = {}
    for key, value in get_params(deep=False).items():
        try:
            json.dumps(value)
        except TypeError:
            value = repr(value)
        params[key] = value
    return params


@dataclass(frozen=True)
class MetricInfo:
    """A row of the metrics table without its blob."""

    id: int
    kind: str
    parameters: dict[str, Any]
    preset: str
    is_prior: bool
    created: str
    note: str | None
    training: dict[str, Any] | None = None


class MetricRows:
    """The metric methods of `Store` but loading one (`Store.metric`)."""

    def add_metric(
        self,
        metric: Any,
        prior: bool = False,
        preset: str = DEFAULT_PRESET,
        note: str | None = None,
        parameters: dict[str, Any] | None = None,
        training: dict[str, Any] | None = None,
    ) -> int:
        """Store a fitted metric; ``prior=True`` makes it the prior (older priors are kept).

        ``training``: what it was trained on, e.g. ``{"scenes": N, "labels": M}``.
        """
        parameters = _metric_parameters(metric) if parameters is None else parameters
        with self.transaction() as db:
            return db.execute(
                "INSERT INTO metrics(kind, parameters, preset, blob, is_prior, created, note,"
                " training) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    metric.name,
                    json.dumps(parameters),
                    get_preset(preset).name,
                    metric.to_bytes(),
                    int(prior),
                    schema.now(),
                    note,
                    None if training is None else json.dumps(training),
                ),
            ).lastrowid

    def metric_info(self, metric_id: int) -> MetricInfo:
        rows = self.query(
            "SELECT id, kind, parameters, preset, is_prior, created, note, training"
            " FROM metrics WHERE id = ?",
            (metric_id,),
        )
        if not rows:
            raise InputError(f"no metric with id {metric_id}")
        i, kind, parameters, preset, is_prior, created, note, training = rows[0]
        training = None if training is None else json.loads(training)
        return MetricInfo(
            i, kind, json.loads(parameters), preset, bool(is_prior), created, note, training
        )

    def prior_metric_id(self) -> int:
        rows = self.query("SELECT id FROM metrics WHERE is_prior = 1 ORDER BY id DESC LIMIT 1")
        if not rows:
            raise InputError(f"{self.path} has no prior metric; run `teachbot retrain`")
        return rows[0][0]

    def prior_metric(self) -> tuple[int, Any]:
        """(id, metric) of the current prior: the most recently stored one."""
        metric_id = self.prior_metric_id()
        return metric_id, self.metric(metric_id)

    def prior_history(self) -> list[MetricInfo]:
        return [
            self.metric_info(r[0])
            for r in self.query("SELECT id FROM metrics WHERE is_prior = 1 ORDER BY id")
        ]
