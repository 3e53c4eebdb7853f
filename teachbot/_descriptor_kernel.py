"""numba kernel behind `teachbot.descriptor.describe_poses` (private).

The kernel returns, per pose, the *cumulative* counts that the histograms follow from:

* for each angle-edge cosine c_j (decreasing), how many pairs have cos < c_j, and how many
  pairs have a defined angle at all (bin b then holds C_b − C_{b+1});
* for each distance edge e_j, how many pairs lie within e_j (h_d follows by the counting
  trick of DESIGN.md §4, no sort).

Layout for SIMD: the reference cloud is held as separate contiguous coordinate arrays
(structure of arrays) and the innermost loops run over the reference points with no
branches (selects only) and no scatter: one loop fills per-pair values of a moved object
point against every reference point, and one short loop per bin edge counts the pairs
below that edge (a vectorised integer reduction).  Cosines are compared without sqrt:
cos < c ⇔ x·|x|/den < c·|c| for cos = x / sqrt(den), one division per pair and angle.

Arithmetic is float64 throughout, so the kernel bins every pair as the numpy reference
path does (up to rounding at the 1e-16 level for a pair sitting on an edge).  A float32
variant was tried: on random poses of the reference clouds it moved angle pairs across
edges in 4 % of the poses at 3 cm leaf (up to 2.3e-4 per bin) and in 85 % at 1 cm, and
that first version was not faster; float64 meets the speed goal (benchmarks/descriptor.py).

Poses are not grouped by rotation: moving the M object points costs 9·M operations per
pose against about a hundred per pair for N·M pairs; single-threaded at 3 cm leaf, 60 % of
the time is the angle-edge counting, which no shared product saves.  Forming
d = R q + t − p_k per pair keeps |d|² free of the cancellation in |q|² − 2 p·q + |p|².
"""

from __future__ import annotations

import numba
import numpy as np

# Sentinel for "angle undefined": larger than every edge (c·|c| ≤ 1), and than _DEFINED.
_UNDEFINED = 4.0
_DEFINED = 2.0


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=False, boundscheck=False)
def _count_below(values, n, edges, out, strict):
    """out[j] += #values[:n] < edges[j] (strict) or <= edges[j]; vectorised reductions."""
    for j in range(edges.shape[0]):
        edge = edges[j]
        count = 0
        if strict:
            for i in range(n):
                count += values[i] < edge
        else:
            for i in range(n):
                count += values[i] <= edge
        out[j] += count


@numba.njit(parallel=True, cache=True, nogil=True, error_model="numpy", fastmath=False)
def pose_counts(
    ref,  # (3, N) float64 reference points, one row per coordinate
    rel,  # (3, N) float64 r = p_k − centroid
    r_squared,  # (N,) |r|²
    n1_squared,  # (N,) |r × g|², 0 where r ∥ g (φ undefined)
    object_points,  # (M, 3) float64, object frame
    rotations,  # (P, 3, 3)
    translations,  # (P, 3)
    angle_edges,  # (E,) float64 c_j·|c_j| of the bin-edge cosines, decreasing
    distance_edges,  # (D,) float64 squared-distance thresholds (inclusive)
    phi_sign,  # +1.0: n2 = d × r; −1.0: n2 = r × d
    parallel_eps,  # sin² below this counts as parallel
    tiny,  # |r|²|d|² at or below this: θ undefined
    threads,  # numba.get_num_threads() of the caller
):
    """Cumulative pair counts per pose: (theta (P, E+1), phi (P, E+1), distance (P, D)).

    Column E of the angle counts holds the number of pairs whose angle is defined.
    """
    n = ref.shape[1]
    m_count = object_points.shape[0]
    poses = rotations.shape[0]
    e_count = angle_edges.shape[0]
    theta_counts = np.zeros((poses, e_count + 1), dtype=np.int64)
    phi_counts = np.zeros((poses, e_count + 1), dtype=np.int64)
    distance_counts = np.zeros((poses, distance_edges.shape[0]), dtype=np.int64)
    defined = np.array([_DEFINED])
    px, py, pz = ref[0], ref[1], ref[2]
    rx, ry, rz = rel[0], rel[1], rel[2]
    chunks = min(poses, 8 * threads)
    # Pairs of several object points are counted together (about 1,000 at a time), so the
    # set-up and horizontal sum of each count loop are amortised when N is small.
    rows = max(1, min(m_count, 1024 // n))
    for chunk in numba.prange(chunks):
        # Per-thread scratch: one value per pair of a block of object points.
        s_theta = np.empty(rows * n)
        s_phi = np.empty(rows * n)
        d_squared = np.empty(rows * n)
        st2 = s_theta.reshape(rows, n)
        sp2 = s_phi.reshape(rows, n)
        dd2 = d_squared.reshape(rows, n)
        for pose in range(chunk * poses // chunks, (chunk + 1) * poses // chunks):
            rot = rotations[pose]
            tx, ty, tz = translations[pose, 0], translations[pose, 1], translations[pose, 2]
            t_theta = theta_counts[pose]
            t_phi = phi_counts[pose]
            t_dist = distance_counts[pose]
            for first in range(0, m_count, rows):
                block = min(rows, m_count - first)
                for row in range(block):
                    m = first + row
                    ox, oy, oz = object_points[m, 0], object_points[m, 1], object_points[m, 2]
                    qx = rot[0, 0] * ox + rot[0, 1] * oy + rot[0, 2] * oz + tx
                    qy = rot[1, 0] * ox + rot[1, 1] * oy + rot[1, 2] * oz + ty
                    qz = rot[2, 0] * ox + rot[2, 1] * oy + rot[2, 2] * oz + tz
                    # Rows of 2-D views keep every index provably non-negative, which
                    # the vectoriser needs (a flat base + k index defeated it: 2× slower).
                    srow = st2[row]
                    prow = sp2[row]
                    drow = dd2[row]
                    for k in range(n):
                        dx = qx - px[k]
                        dy = qy - py[k]
                        dz = qz - pz[k]
                        dd = dx * dx + dy * dy + dz * dz
                        rd = rx[k] * dx + ry[k] * dy + rz[k] * dz
                        rr = r_squared[k]
                        den_theta = rr * dd
                        st = rd * abs(rd) / den_theta
                        srow[k] = st if den_theta > tiny else _UNDEFINED
                        # Lagrange / Binet–Cauchy with g = (0, 0, −1): no cross products.
                        n2_sq = den_theta - rd * rd
                        n12 = phi_sign * (rr * dz - rz[k] * rd)
                        n1_sq = n1_squared[k]
                        sp = n12 * abs(n12) / (n1_sq * n2_sq)
                        ok = (n1_sq > 0.0) & (n2_sq > parallel_eps * den_theta)
                        prow[k] = sp if ok else _UNDEFINED
                        drow[k] = dd
                used = block * n
                _count_below(s_theta, used, angle_edges, t_theta, True)
                _count_below(s_phi, used, angle_edges, t_phi, True)
                _count_below(s_theta, used, defined, t_theta[e_count:], True)
                _count_below(s_phi, used, defined, t_phi[e_count:], True)
                _count_below(d_squared, used, distance_edges, t_dist, False)
    return theta_counts, phi_counts, distance_counts
