"""Each relation's scenes look like what the name says (measured independently)."""

from __future__ import annotations

import numpy as np
import pytest
from dataset_helpers import inside_hull, measure, top_corners

REST = 0.012  # resting: lowest point within 12 mm of the support
TOUCH = 0.006  # leaning: within 6 mm of what it leans on


def scenes_of(dataset, relation):
    return [measure(s) for s in dataset if s.relation == relation]


def assert_resting_on_top(m):
    assert -0.004 <= m.obj[:, 2].min() - m.rim <= REST  # bottom on the reference's top
    assert inside_hull(m.ref, m.centroid)[0]  # centre of mass supported


def test_on_top(dataset):
    for m in scenes_of(dataset, "on_top"):
        assert m.tilt < 15
        rim = m.ref[m.ref[:, 2] >= m.rim - 0.002]
        if m.open_top:
            # on a container's rim, over its opening (a lid on its box)
            assert m.centroid[2] > m.rim and 0 < m.gap <= REST
            centre = rim[:, :2].mean(axis=0)
            offsets = rim[:, :2] - centre
            radii = np.linalg.norm(offsets, axis=1, keepdims=True)
            opening = centre + offsets * (1 - 0.008 / radii)  # the rim ring's inner edge, about
            assert inside_hull(m.obj, opening).all()
            continue
        assert_resting_on_top(m)
        lo, hi = m.ref[:, :2].min(axis=0), m.ref[:, :2].max(axis=0)
        assert np.all(m.obj[:, :2] >= lo - 0.003) and np.all(m.obj[:, :2] <= hi + 0.003)


def test_on_top_corner(dataset):
    for m in scenes_of(dataset, "on_top_corner"):
        assert_resting_on_top(m)
        assert m.tilt < 15
        assert inside_hull(m.obj, top_corners(m.ref)).sum() == 1  # one corner under the object


def test_inside(dataset):
    lying = 0
    for m in scenes_of(dataset, "inside"):
        assert inside_hull(m.ref, m.centroid)[0]  # centroid within the container's footprint
        assert m.centroid[2] < m.rim  # ... and below its rim
        assert m.obj[:, 2].min() >= m.table and m.obj[:, 2].min() < m.rim
        assert m.tilt < 15 or 75 <= m.tilt <= 105  # standing, or lying (a pen in a drawer)
        lying += m.tilt > 15
    assert 0 < lying < 45


def test_inside_inclined(dataset):
    for m in scenes_of(dataset, "inside_inclined"):
        assert inside_hull(m.ref, m.lowest)[0] and m.lowest[2] < m.rim  # foot in the cavity
        assert m.tilt >= 12
        assert 0 < m.gap <= TOUCH


def test_next_to(dataset):
    for m in scenes_of(dataset, "next_to"):
        assert m.obj[:, 2].min() - m.table <= REST  # on the table
        assert not inside_hull(m.ref, m.centroid)[0]  # not above the reference
        assert 0 < m.gap <= 0.10
        assert m.tilt < 15


def test_inclined(dataset):
    for m in scenes_of(dataset, "inclined"):
        assert m.obj[:, 2].min() - m.table <= REST  # foot on the table
        assert 12 <= m.tilt <= 85
        assert 0 < m.gap <= TOUCH  # leaning on the reference, not intersecting


def test_lying_on_top(dataset):
    for m in scenes_of(dataset, "lying_on_top"):
        assert_resting_on_top(m)
        assert 60 <= m.tilt <= 120


def test_upside_down_on_top(dataset):
    for m in scenes_of(dataset, "upside_down_on_top"):
        assert_resting_on_top(m)
        assert m.tilt >= 150


def test_next_to_far(dataset):
    for m in scenes_of(dataset, "next_to_far"):
        assert m.obj[:, 2].min() - m.table <= REST
        assert 0.12 <= m.gap <= 0.40


def test_over_the_edge(dataset):
    for m in scenes_of(dataset, "over_the_edge"):
        assert_resting_on_top(m)
        # The top face's extent (a lying bottle's cap or a drawer's handle is lower down).
        top = m.ref[m.ref[:, 2] >= m.rim - 0.002]
        lo, hi = top[:, :2].min(axis=0), top[:, :2].max(axis=0)
        out = np.any((m.obj_points[:, :2] < lo) | (m.obj_points[:, :2] > hi), axis=1)
        assert out.mean() > 0.08  # a good part of it hangs beyond the top face


def test_lying_next_to(dataset):
    for m in scenes_of(dataset, "lying_next_to"):
        assert m.obj[:, 2].min() - m.table <= REST
        assert 60 <= m.tilt <= 120
        assert 0 < m.gap <= 0.10


@pytest.mark.parametrize("relation", ["on_top", "inside", "next_to"])
def test_relations_differ_in_height(dataset, relation):
    # sanity: the three base relations of the paper's t-SNE experiment are apart in height
    heights = [m.centroid[2] - m.rim for m in scenes_of(dataset, relation)]
    if relation == "on_top":
        assert min(heights) > 0
    elif relation == "inside":
        assert max(heights) < 0
