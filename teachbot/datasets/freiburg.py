"""Importer for the Freiburg Spatial Relations dataset (work in progress)."""

from __future__ import annotations


def import_freiburg(directory):
    raise NotImplementedError
