"""Household objects, the synthetic spatial-relations dataset and the Freiburg importer."""

from teachbot.datasets.layout import Dataset, make_splits, write_dataset
from teachbot.datasets.objects import HOUSEHOLD_OBJECTS, object_kind
from teachbot.datasets.relations import (
    BASE_RELATIONS,
    HELD_OUT_RELATIONS,
    RELATIONS,
    classify_pose,
    classify_relation,
)

__all__ = [
    "BASE_RELATIONS",
    "HELD_OUT_RELATIONS",
    "HOUSEHOLD_OBJECTS",
    "RELATIONS",
    "Dataset",
    "candidate_poses",
    "classify_pose",
    "classify_relation",
    "default_dataset",
    "generate_dataset",
    "import_freiburg",
    "load_dataset",
    "make_splits",
    "object_kind",
    "write_dataset",
]


def __getattr__(name: str):
    # The generator and importer pull in more; load them when first asked for.
    if name in ("generate_dataset", "candidate_poses"):
        from teachbot.datasets import synthetic

        return getattr(synthetic, name)
    if name == "import_freiburg":
        from teachbot.datasets.freiburg import import_freiburg

        return import_freiburg
    if name in ("default_dataset", "load_dataset"):
        from teachbot.datasets import default

        return getattr(default, name)
    raise AttributeError(f"module 'teachbot.datasets' has no attribute {name!r}")
