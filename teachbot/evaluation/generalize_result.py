"""The generalization experiment's results: the candidates' losses and their average
precision, per-step records, mAP curves, JSON and the plot.

A run's name is its metric kind, or ``KIND+feedback`` for the run in which the oracle scored
each session's best candidate (`teachbot.evaluation.feedback`); with both runs of a kind the
JSON has ``feedback_gain``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from teachbot.descriptor import DEFAULT_PRESET
from teachbot.errors import InputError

#: How a candidate's loss aggregates its distances to the session's demos: "min" is paper
#: eq. 2 (the nearest demo, each demo a mode of the relation), "mean" their mean.
LOSSES = ("min", "mean")
DEFAULT_LOSS = "min"


def average_precision(losses: np.ndarray, correct: np.ndarray) -> float:
    """Average precision of ranking candidates by ascending loss.

    Tied losses form one rank (scikit-learn's convention), so ties cannot favour either
    class by the candidates' order.
    """
    from sklearn.metrics import average_precision_score

    correct = np.asarray(correct, dtype=bool)
    if not correct.any():
        raise ValueError("average precision needs at least one correct candidate")
    return float(average_precision_score(correct, -np.asarray(losses, dtype=float)))


def candidate_losses(
    demo_descriptors: np.ndarray, metric, descriptors: np.ndarray, loss: str = DEFAULT_LOSS
) -> np.ndarray:
    """(C,) the candidates' losses under ``metric``: paper eq. 2 ("min") or the mean distance.

    See `LOSSES`.
    """
    if loss == "min":
        from teachbot.imitation import loss_of_descriptors

        return loss_of_descriptors(demo_descriptors, metric, descriptors)
    if loss == "mean":
        demos = np.atleast_2d(np.asarray(demo_descriptors, dtype=float))
        candidates = np.atleast_2d(np.asarray(descriptors, dtype=float))
        return np.asarray(metric.pairwise(candidates, demos), dtype=float).mean(axis=1)
    raise InputError(f"--loss must be one of {', '.join(LOSSES)}, got {loss!r}")


@dataclass
class StepRecord:
    kind: str
    order: int
    step: int
    relation: str
    average_precision: float
    eps_nn: float | None
    used_prior: bool
    seconds: float


@dataclass
class GeneralizeResult:
    """Mean average precision per metric and step, averaged over orders and relations."""

    metrics: list[str]
    relations: list[str]
    objects: dict[str, tuple[str, str]]
    demos: list[int]  # cumulative demos per relation after each step
    records: list[StepRecord]
    orders: int
    seed: int
    seconds: float
    timings: dict[str, dict[str, float]] = field(default_factory=dict)
    loss: str = DEFAULT_LOSS  # how the candidates were ranked (`LOSSES`)
    preset: str = DEFAULT_PRESET  # the descriptor's

    def mean_ap(self, kind: str) -> np.ndarray:
        """(steps,) mAP over orders and relations."""
        return np.array(
            [
                np.mean(
                    [r.average_precision for r in self.records if r.kind == kind and r.step == s]
                )
                for s in range(len(self.demos))
            ]
        )

    def spread(self, kind: str) -> np.ndarray:
        """(steps,) standard error over orders of the relation-averaged AP."""
        out = []
        for s in range(len(self.demos)):
            per_order = [
                np.mean(
                    [
                        r.average_precision
                        for r in self.records
                        if r.kind == kind and r.step == s and r.order == o
                    ]
                )
                for o in sorted({r.order for r in self.records if r.kind == kind})
            ]
            out.append(
                np.std(per_order, ddof=1) / np.sqrt(len(per_order)) if len(per_order) > 1 else 0.0
            )
        return np.array(out)

    def to_json(self) -> dict:
        from teachbot.evaluation.feedback import FEEDBACK_SUFFIX

        display = _display_name

        per_metric = {}
        for kind in self.metrics:
            mine = [r for r in self.records if r.kind == kind]
            per_metric[kind] = {
                "name": display(kind),
                "map": self.mean_ap(kind).round(4).tolist(),
                "stderr": self.spread(kind).round(4).tolist(),
                "per_relation": {
                    rel: [
                        round(
                            float(
                                np.mean(
                                    [
                                        r.average_precision
                                        for r in mine
                                        if r.relation == rel and r.step == s
                                    ]
                                )
                            ),
                            4,
                        )
                        for s in range(len(self.demos))
                    ]
                    for rel in self.relations
                },
                "local_metric_share": [
                    round(float(np.mean([not r.used_prior for r in mine if r.step == s])), 3)
                    for s in range(len(self.demos))
                ],
                "mean_eps_nn": [
                    round(
                        float(
                            np.mean(
                                [r.eps_nn for r in mine if r.step == s and r.eps_nn is not None]
                            )
                        ),
                        3,
                    )
                    for s in range(len(self.demos))
                ],
                "seconds": self.timings.get(kind, {}),
            }
        payload = {
            "experiment": "generalize",
            "orders": self.orders,
            "seed": self.seed,
            "loss": self.loss,
            "preset": self.preset,
            "relations": self.relations,
            "objects": {rel: list(pair) for rel, pair in self.objects.items()},
            "demos": self.demos,
            "metrics": per_metric,
            "seconds": round(self.seconds, 2),
        }
        if any(name.endswith(FEEDBACK_SUFFIX) for name in self.metrics):
            payload["feedback_gain"] = feedback_gain(payload)
        return payload


def _display_name(name: str) -> str:
    """``LMNN`` for ``lmnn``, ``LMNN + feedback`` for ``lmnn+feedback``."""
    from teachbot.evaluation.feedback import FEEDBACK_SUFFIX, base_kind
    from teachbot.metrics import DISPLAY_NAMES

    kind = base_kind(name)
    shown = DISPLAY_NAMES.get(kind, kind) if isinstance(DISPLAY_NAMES, dict) else kind
    return f"{shown} + feedback" if name.endswith(FEEDBACK_SUFFIX) else shown


def feedback_gain(payload: dict) -> dict[str, list[float]]:
    """Per metric with both runs: mAP with feedback minus without, per step (JSON payload)."""
    from teachbot.evaluation.feedback import FEEDBACK_SUFFIX

    metrics = payload["metrics"]
    return {
        kind: [
            round(a - b, 4)
            for a, b in zip(
                metrics[kind + FEEDBACK_SUFFIX]["map"], metrics[kind]["map"], strict=True
            )
        ]
        for kind in metrics
        if kind + FEEDBACK_SUFFIX in metrics
    }


def plot_generalize(result: GeneralizeResult, path: str | Path) -> Path:
    """mAP against cumulative demos per metric (the paper's Fig. 6), written to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for kind in result.metrics:
        label = _display_name(kind)
        ax.errorbar(
            result.demos,
            result.mean_ap(kind),
            yerr=result.spread(kind),
            marker="o",
            capsize=3,
            label=label,
        )
    ax.set_xlabel("demonstrations of the relation seen so far")
    ax.set_ylabel("mean average precision")
    ax.set_title(
        f"Generalizing to new objects ({result.orders} orders × {len(result.relations)} relations)"
    )
    ax.set_ylim(0.0, 1.0)
    ax.set_xticks(result.demos)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=150)
    plt.close(fig)
    return path
