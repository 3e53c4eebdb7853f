"""The default preset reproduces the authors' C++ descriptor on every reference case."""

from __future__ import annotations

import numpy as np
import pytest
from core_reference import LEAVES, POSES, reference_dir, reference_leaf

from teachbot.descriptor import _describe_poses_numpy, describe, describe_poses
from teachbot.geometry import voxel_downsample

TOLERANCE = 1e-5
CASES = [(leaf, pose) for leaf in LEAVES for pose in POSES]


def test_reference_folder_holds_every_case():
    for leaf in LEAVES:
        ref = reference_leaf(leaf)
        assert set(ref.descriptors) == set(POSES) == set(ref.matrices)
        assert all(len(v) == 39 for v in ref.descriptors.values())
    assert (reference_dir() / "README.md").is_file()


@pytest.mark.parametrize(("leaf", "pose"), CASES)
def test_describe_reproduces_cpp_on_the_moved_cloud(leaf, pose):
    ref = reference_leaf(leaf)
    got = describe(ref.box, ref.moved[pose])
    np.testing.assert_allclose(got, ref.descriptors[pose], rtol=0, atol=TOLERANCE)


@pytest.mark.parametrize("leaf", LEAVES)
def test_kernel_reproduces_cpp_on_the_moved_clouds(leaf):
    ref = reference_leaf(leaf)
    for pose in POSES:
        got = describe_poses(ref.box, ref.moved[pose], np.eye(3)[None], np.zeros((1, 3)))[0]
        np.testing.assert_allclose(got, ref.descriptors[pose], rtol=0, atol=TOLERANCE)


@pytest.mark.parametrize("leaf", LEAVES)
@pytest.mark.parametrize("implementation", [describe_poses, _describe_poses_numpy])
def test_describe_poses_reproduces_cpp_from_the_pose_matrices(leaf, implementation):
    """The untransformed cylinder and the file's float32 matrices, all five poses at once.

    The C++ code transformed the cloud in float32, describe_poses does R p + t in float64:
    the moved points differ by up to 3e-8 m.  No pair of these clouds lies that close to a
    bin edge (every value agrees to ~2e-8); one pair moving would show as 1/(N·M) (1.2e-4
    at 3 cm, 1.7e-6 at 1 cm) in an angle bin.
    """
    ref = reference_leaf(leaf)
    matrices = np.stack([ref.matrices[p] for p in POSES]).astype(np.float64)
    got = implementation(ref.box, ref.cylinder, matrices[:, :3, :3], matrices[:, :3, 3])
    expected = np.stack([ref.descriptors[p] for p in POSES])
    np.testing.assert_allclose(got, expected, rtol=0, atol=TOLERANCE)


@pytest.mark.parametrize("leaf", LEAVES)
def test_the_file_matrices_move_the_cloud_as_the_cpp_code_did(leaf):
    ref = reference_leaf(leaf)
    for pose in POSES:
        m = ref.matrices[pose].astype(np.float64)
        moved = ref.cylinder @ m[:3, :3].T + m[:3, 3]
        np.testing.assert_allclose(moved, ref.moved[pose], rtol=0, atol=1e-7)


@pytest.mark.parametrize(("leaf", "size"), [("leaf0.03", 0.03), ("leaf0.01", 0.01)])
@pytest.mark.parametrize("cloud", ["box", "cylinder"])
def test_voxel_downsample_matches_pcl_voxelgrid_in_order(leaf, size, cloud):
    folder = reference_dir()
    raw = np.loadtxt(folder / f"{cloud}_raw.xyz", dtype=np.float32)
    expected = np.loadtxt(folder / leaf / f"{cloud}_downsampled.xyz", dtype=np.float32)
    got = voxel_downsample(raw, size)
    assert got.shape == expected.shape
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-6)
