"""The paper's Fig. 6: LMNN trained on three relations, all scenes embedded with t-SNE."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from teachbot.errors import InputError

TRAIN_RELATIONS = ("on_top", "inside", "next_to")


def _key(name: str) -> str:
    return "_".join(str(name).lower().replace("-", " ").replace("_", " ").split())


def resolve_relations(requested: Sequence[str], available: Sequence[str]) -> list[str]:
    """The dataset's names for ``requested`` ("on top" finds ``on_top``); InputError if absent."""
    by_key = {_key(name): name for name in available}
    missing = [name for name in requested if _key(name) not in by_key]
    if missing:
        raise InputError(
            f"no scenes of {missing} (relations here: {', '.join(sorted(set(available)))})"
        )
    return [by_key[_key(name)] for name in requested]


def tsne_embedding(
    X: np.ndarray,
    relations: Sequence[str],
    train_relations: Sequence[str] = TRAIN_RELATIONS,
    seed: int = 0,
    metric_params: dict[str, Any] | None = None,
) -> np.ndarray:
    """2-D t-SNE of all scenes mapped by an LMNN fitted on ``train_relations`` only.

    Parameters
    ----------
    X : (N, K) descriptors
    relations : N relation names
    train_relations : the relations LMNN learns from (Y = equality of relation)

    Returns
    -------
    (N, 2) embedding.
    """
    from sklearn.manifold import TSNE
    from threadpoolctl import threadpool_limits

    from teachbot.metrics import LMNN

    relations = np.asarray(relations, dtype=object)
    train_relations = resolve_relations(train_relations, list(relations))
    train = np.isin(relations, list(train_relations))
    Y = (relations[train][:, None] == relations[train][None, :]).astype(float)
    metric = LMNN(**(metric_params or {})).fit(X[train], Y)
    mapped = metric.transform(X)
    perplexity = float(min(30.0, max(2.0, (len(X) - 1) / 3)))
    tsne = TSNE(n_components=2, perplexity=perplexity, random_state=seed, init="pca", n_jobs=1)
    # One thread: t-SNE's OpenMP threads spin against each other on a busy machine (10× slower).
    with threadpool_limits(limits=1):
        return tsne.fit_transform(mapped)


def plot_tsne(
    embedding: np.ndarray,
    relations: Sequence[str],
    train_relations: Sequence[str],
    out: str | Path,
) -> Path:
    """Scatter plot of the embedding coloured by relation (trained ones filled, new hollow)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    relations = np.asarray(relations, dtype=object)
    names = list(train_relations) + sorted(set(relations) - set(train_relations))
    colours = plt.get_cmap("tab10")
    fig, ax = plt.subplots(figsize=(7, 6), dpi=120)
    for number, name in enumerate(names):
        mask = relations == name
        trained = name in train_relations
        colour = colours(number % 10)
        ax.scatter(
            embedding[mask, 0],
            embedding[mask, 1],
            s=18,
            marker="o" if trained else "^",
            facecolors=colour if trained else "none",
            edgecolors=colour,
            linewidths=1.0,
            label=f"{name}{'' if trained else ' (new)'}",
        )
    ax.set_title("t-SNE of scenes mapped by LMNN (trained on the filled relations)")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.legend(loc="best", fontsize=8, frameon=False)
    fig.tight_layout()
    try:
        fig.savefig(out)
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot write {out}: {exc}") from None
    finally:
        plt.close(fig)
    return out
