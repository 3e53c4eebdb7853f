"""The datasets teachbot opens on its own: the default (synthetic) one, and a dataset folder
in either format.

Apart from `layout` because they sit above the generator and the Freiburg importer, which
both build on `layout`'s `Dataset`.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from teachbot.datasets.freiburg import import_freiburg
from teachbot.datasets.layout import SCENES_DIR, Dataset, load_layout


def load_dataset(directory: str | Path) -> Dataset:
    """Read a dataset folder (the layout of `teachbot.datasets.layout`), or a Freiburg
    dataset folder as distributed (``scenes.txt`` and ``objects/``, read by
    `teachbot.datasets.import_freiburg`).

    Raises
    ------
    InputError
        A missing or malformed file; the message names the file (and line).
    """
    root = Path(directory)
    if root.is_dir() and not (root / SCENES_DIR).is_dir() and (root / "scenes.txt").is_file():
        return import_freiburg(root)  # the Freiburg dataset as distributed
    return load_layout(root)


@lru_cache(maxsize=4)
def default_dataset(seed: int = 0) -> Dataset:
    """The synthetic dataset (546 base + 5 × 30 held-out scenes), generated once per process."""
    from teachbot.datasets.synthetic import generate_dataset

    return generate_dataset(seed=seed)
