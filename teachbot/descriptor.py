"""The pairwise-relation descriptor (paper §4 and the authors' released code; DESIGN.md §4).

For every pair (p_k in P_k, p_l in P_l), with c the centroid of P_k, r = p_k - c and
d = p_l - p_k:

* θ = ∠(r, d), binned in h_θ;
* φ = ∠(n1, n2) with n1 = r × g (g = (0, 0, -1)) and n2 = d × r (preset ``iros2017``, the
  authors' code) or r × d (preset ``paper-text``), binned in h_φ;
* |d|, of which only the smallest fraction of all pairs is binned in h_d.

f(s) = [h_θ, h_φ, h_d], each histogram normalised to sum 1.  Pairs whose angle is undefined
(zero-length r or d, r parallel to g, d parallel to r) are left out of that histogram.

Cosines and distances come from inner products (Lagrange / Binet–Cauchy, no cross
products); bins are found by comparing the cosine with precomputed bin-edge cosines (no
arccos), and h_d by counting pairs under each distance edge (no sort).  `describe` runs the
plain numpy path; `describe_poses` runs a numba kernel (`teachbot._descriptor_kernel`,
float64, parallel over poses) that bins every pair the same way, 20–30 times faster per
CPU-second than describing one pose at a time (benchmarks/descriptor.py).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from teachbot.footprint import SHARES as FOOTPRINT_SHARES
from teachbot.footprint import footprint_frame, footprint_histograms

GRAVITY = np.array([0.0, 0.0, -1.0])
# sin²(angle) below this counts as parallel: the plane normal of φ is undefined.
_PARALLEL_EPS = 1e-12


@dataclass(frozen=True)
class Preset:
    """Bins of the descriptor.

    Attributes
    ----------
    name : str
    angle_bins : int
        Number of equal bins over [0°, 180°] for h_θ and for h_φ.
    distance_edges : tuple of float
        Upper edges (m, inclusive) of the h_d bins; one more bin takes the rest.
    nearest_fraction : float
        h_d counts the smallest ``nearest_fraction`` of all pair distances (at least one).
    n2_is_d_cross_r : bool
        True for n2 = d × r (the authors' code), False for r × d (the paper's prose).
    orientation : bool
        Append h_o: the angle between g and each object point's offset from the object's
        centroid, over the angle bins.  Not in the paper: it says how the object itself is
        turned (upright, lying, upside down), which h_θ, h_φ and h_d, all taken from the
        reference's points, barely see.
    footprint : bool
        Append h_c (`teachbot.footprint`): the shares of the object's points inside the
        reference's footprint, beyond one of its sides, beyond one of its corners.  Not in
        the paper either: it tells over an edge from on a corner.
    """

    name: str
    angle_bins: int = 18
    distance_edges: tuple[float, ...] = (0.06, 0.20)
    nearest_fraction: float = 0.01
    n2_is_d_cross_r: bool = True
    orientation: bool = False
    footprint: bool = False

    def __post_init__(self) -> None:
        if self.angle_bins < 1:
            raise ValueError("angle_bins must be at least 1")
        if list(self.distance_edges) != sorted(self.distance_edges) or any(
            e <= 0 for e in self.distance_edges
        ):
            raise ValueError("distance_edges must be positive and increasing")
        if not 0 < self.nearest_fraction <= 1:
            raise ValueError("nearest_fraction must lie in (0, 1]")

    @property
    def size(self) -> int:
        """Length K of the descriptor."""
        return sum(self.block_sizes)

    @property
    def core_size(self) -> int:
        """Length of h_θ, h_φ and h_d, the paper's blocks (h_o and h_c come after them)."""
        return sum(self.block_sizes[:3])

    @property
    def blocks(self) -> dict[str, slice]:
        """Slices of h_θ, h_φ, h_d (then h_o with ``orientation``, h_c with ``footprint``)."""
        names = ("theta", "phi", "distance")
        names += ("orientation",) * self.orientation + ("footprint",) * self.footprint
        edges = np.cumsum([0, *self.block_sizes])
        return {
            name: slice(int(a), int(b))
            for name, a, b in zip(names, edges[:-1], edges[1:], strict=False)
        }

    @property
    def block_sizes(self) -> tuple[int, ...]:
        sizes = (self.angle_bins, self.angle_bins, len(self.distance_edges) + 1)
        sizes += (self.angle_bins,) * self.orientation
        return sizes + (FOOTPRINT_SHARES,) * self.footprint

    @property
    def cosine_edges(self) -> np.ndarray:
        """cos(kπ/B), k = 1…B−1, decreasing: a cosine's bin is the number of edges above it."""
        k = np.arange(1, self.angle_bins)
        return np.cos(k * np.pi / self.angle_bins)

    def nearest_count(self, pairs: int) -> int:
        """How many of ``pairs`` pair distances enter h_d."""
        return max(1, int(pairs * self.nearest_fraction))

    def to_json(self) -> dict:
        return {
            "name": self.name,
            "angle_bins": self.angle_bins,
            "distance_edges": list(self.distance_edges),
            "nearest_fraction": self.nearest_fraction,
            "n2_is_d_cross_r": self.n2_is_d_cross_r,
            # only when set: the authors' presets keep the JSON (and database keys) they had
            **({"orientation": True} if self.orientation else {}),
            **({"footprint": True} if self.footprint else {}),
        }

    @classmethod
    def from_json(cls, data: dict) -> Preset:
        return cls(
            name=str(data["name"]),
            angle_bins=int(data["angle_bins"]),
            distance_edges=tuple(float(e) for e in data["distance_edges"]),
            nearest_fraction=float(data["nearest_fraction"]),
            n2_is_d_cross_r=bool(data["n2_is_d_cross_r"]),
            orientation=bool(data.get("orientation", False)),
            footprint=bool(data.get("footprint", False)),
        )


PRESETS: dict[str, Preset] = {
    # The authors' released C++ code: 39 values, the default.
    "iros2017": Preset("iros2017"),
    # The paper's prose: 20° bins, 6 cm distance bins (twenty up to 1.2 m, then the rest:
    # 9 + 9 + 21 = 39 values, as the paper states), the smallest 10 %, n2 = r × d.
    "paper-text": Preset(
        "paper-text",
        angle_bins=9,
        distance_edges=tuple(round(0.06 * i, 2) for i in range(1, 21)),
        nearest_fraction=0.10,
        n2_is_d_cross_r=False,
    ),
    # The authors' 39 values and h_o, how the object itself is turned: 57 values.
    "iros2017-oriented": Preset("iros2017-oriented", orientation=True),
    # … and h_c, where the object lies over the reference's footprint: 60 values.
    "iros2017-extended": Preset("iros2017-extended", orientation=True, footprint=True),
}
DEFAULT_PRESET = "iros2017"


def get_preset(preset: str | Preset) -> Preset:
    """A `Preset` from its name (``iros2017``, ``paper-text``) or itself."""
    if isinstance(preset, Preset):
        return preset
    try:
        return PRESETS[preset]
    except KeyError:
        raise ValueError(
            f"unknown descriptor preset '{preset}' (known: {', '.join(PRESETS)})"
        ) from None


def custom_preset(base: str | Preset = DEFAULT_PRESET, **changes) -> Preset:
    """A preset with some bins changed, e.g. ``custom_preset(angle_bins=12)``."""
    return replace(get_preset(base), **changes)


def _check_cloud(points: np.ndarray, what: str) -> np.ndarray:
    array = np.asarray(points, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{what} must be an (n, 3) array, got shape {array.shape}")
    if len(array) < 2:
        raise ValueError(f"{what} needs at least 2 points, got {len(array)}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{what} has non-finite coordinates")
    return array


def reference_centroid(reference_points: np.ndarray) -> np.ndarray:
    """Centroid of the reference cloud as the authors' code computes it (float32 mean)."""
    return (
        np.asarray(reference_points, dtype=np.float32)
        .mean(axis=0, dtype=np.float32)
        .astype(np.float64)
    )


def _angle_histogram(cosines: np.ndarray, valid: np.ndarray, preset: Preset) -> np.ndarray:
    """Histogram of cosines over the preset's angle bins, last axis = pairs."""
    edges_ascending = preset.cosine_edges[::-1]
    above = preset.angle_bins - 1 - np.searchsorted(edges_ascending, cosines, side="right")
    # searchsorted counts edges <= cos; the bin is the count of edges strictly above cos.
    bins = np.where(valid, above, preset.angle_bins)  # invalid pairs go to a discard bin
    lead = bins.shape[:-1]
    flat = bins.reshape(-1, bins.shape[-1])
    offsets = (np.arange(len(flat)) * (preset.angle_bins + 1))[:, None]
    counts = np.bincount((flat + offsets).ravel(), minlength=len(flat) * (preset.angle_bins + 1))
    counts = counts.reshape(len(flat), preset.angle_bins + 1)[:, : preset.angle_bins].astype(float)
    totals = counts.sum(axis=1, keepdims=True)
    return (counts / np.where(totals > 0, totals, 1.0)).reshape(*lead, preset.angle_bins)


def _distance_histogram(squared: np.ndarray, preset: Preset) -> np.ndarray:
    """h_d from squared pair distances (last axis = pairs) by counting, without sorting."""
    pairs = squared.shape[-1]
    k = preset.nearest_count(pairs)
    # Distances are float32 in the authors' code; compare float32 values against the edges.
    dist = np.sqrt(squared).astype(np.float32).astype(np.float64)
    below = [np.minimum(k, np.count_nonzero(dist <= e, axis=-1)) for e in preset.distance_edges]
    cumulative = np.stack([*below, np.full(dist.shape[:-1], k)], axis=-1)
    counts = np.diff(cumulative, axis=-1, prepend=0)
    return counts / float(k)


def _orientation_histograms(
    object_points: np.ndarray, rotations: np.ndarray, preset: Preset
) -> np.ndarray:
    """(P, B) h_o: the angle between g and R_i (p − c) for the object's points p, c their mean.

    Translations do not move these offsets, so h_o depends on the rotations alone, in fact
    on their z rows alone: each distinct row is binned once (a search grid repeats a few
    rotations over many translations).
    """
    offsets = object_points - object_points.mean(axis=0)
    norms = np.sqrt(np.einsum("ij,ij->i", offsets, offsets))
    valid = norms > np.finfo(float).tiny
    z = np.ascontiguousarray(rotations[:, 2, :])
    # distinct rows by their bytes (much faster than np.unique(axis=0))
    _, first, pose_row = np.unique(
        z.view(np.dtype((np.void, z.itemsize * 3))).ravel(), return_index=True, return_inverse=True
    )
    # g = (0, 0, −1): cos = −(R (p − c))_z / |p − c|
    cosines = -(z[first] @ offsets.T) / np.where(valid, norms, 1.0)
    histograms = _angle_histogram(cosines, np.broadcast_to(valid, cosines.shape), preset)
    return histograms[pose_row.reshape(-1)]


# Pose·point values the blocks after h_d hold in memory at once (`_fill_extra_blocks`).
_EXTRA_VALUES_PER_BATCH = 2_000_000


def _fill_extra_blocks(
    out: np.ndarray,
    reference_points: np.ndarray,
    object_points: np.ndarray,
    rotations: np.ndarray,
    translations: np.ndarray,
    preset: Preset,
) -> None:
    """Write the blocks after h_d (h_o with ``orientation``, h_c with ``footprint``) of every
    pose into ``out``'s columns after `Preset.core_size`; nothing for the authors' presets."""
    if preset.core_size == preset.size:
        return
    frame = footprint_frame(reference_points) if preset.footprint else None
    batch = max(1, _EXTRA_VALUES_PER_BATCH // len(object_points))
    for start in range(0, len(translations), batch):
        rot, trans = rotations[start : start + batch], translations[start : start + batch]
        parts = []
        if preset.orientation:
            parts.append(_orientation_histograms(object_points, rot, preset))
        if frame is not None:
            parts.append(footprint_histograms(frame, object_points, rot, trans))
        out[start : start + batch, preset.core_size :] = np.concatenate(parts, axis=1)


def _histograms(
    r_dot_d: np.ndarray,
    d_squared: np.ndarray,
    d_z: np.ndarray,
    r_squared: np.ndarray,
    r_z: np.ndarray,
    preset: Preset,
) -> np.ndarray:
    """Descriptor from per-pair inner products, arrays broadcast to (..., pairs)."""
    tiny = np.finfo(float).tiny
    rd_norm2 = r_squared * d_squared
    valid_theta = rd_norm2 > tiny
    cos_theta = r_dot_d / np.sqrt(np.where(valid_theta, rd_norm2, 1.0))
    # n1 = r × g, n2 = d × r.  Binet–Cauchy: n1·n2 = (r·d)(g·r) − (r·r)(g·d); with
    # g = (0, 0, −1): n1·n2 = |r|² d_z − r_z (r·d).  Lagrange: |n1|² = |r|² − r_z²,
    # |n2|² = |r|²|d|² − (r·d)².
    n1_sq = r_squared - r_z**2
    n2_sq = rd_norm2 - r_dot_d**2
    n1_n2 = r_squared * d_z - r_z * r_dot_d
    if not preset.n2_is_d_cross_r:
        n1_n2 = -n1_n2
    valid_phi = (n1_sq > _PARALLEL_EPS * r_squared) & (n2_sq > _PARALLEL_EPS * rd_norm2)
    cos_phi = n1_n2 / np.sqrt(np.where(valid_phi, n1_sq * n2_sq, 1.0))
    shape = np.broadcast_shapes(r_dot_d.shape, valid_theta.shape)
    h_theta = _angle_histogram(
        np.broadcast_to(cos_theta, shape), np.broadcast_to(valid_theta, shape), preset
    )
    h_phi = _angle_histogram(
        np.broadcast_to(cos_phi, shape), np.broadcast_to(valid_phi, shape), preset
    )
    h_d = _distance_histogram(np.broadcast_to(d_squared, shape), preset)
    return np.concatenate([h_theta, h_phi, h_d], axis=-1)


def describe(
    reference_points: np.ndarray, object_points: np.ndarray, preset: str | Preset = DEFAULT_PRESET
) -> np.ndarray:
    """Descriptor of one scene whose clouds are already in the scene (world) frame.

    Parameters
    ----------
    reference_points : (N, 3) array
        Points of the reference object k.
    object_points : (M, 3) array
        Points of the other object l.
    preset : str or Preset
        ``iros2017`` (default, the authors' code), ``paper-text``, ``iros2017-oriented`` or
        ``iros2017-extended``.

    Returns
    -------
    (K,) float64 array: [h_θ, h_φ, h_d] (then h_o with the preset's ``orientation``, h_c
    with its ``footprint``), each block summing to 1 (a block with no defined pair is all
    zeros).
    """
    preset = get_preset(preset)
    ref = _check_cloud(reference_points, "reference_points")
    obj = _check_cloud(object_points, "object_points")
    # One pose: the plain numpy path is fast enough and needs no compiled kernel.
    identity = np.eye(3)[None]
    return _describe_poses_numpy(ref, obj, identity, np.zeros((1, 3)), preset)[0]


def _as_rotation_matrices(rotations: np.ndarray, count: int) -> np.ndarray:
    rot = np.asarray(rotations, dtype=np.float64)
    if rot.ndim == 2 and rot.shape == (count, 4):  # quaternions [w, x, y, z]
        from scipy.spatial.transform import Rotation

        rot = Rotation.from_quat(rot, scalar_first=True).as_matrix()
    if rot.shape != (count, 3, 3):
        raise ValueError(
            f"rotations must be (P, 3, 3) matrices or (P, 4) quaternions for P = {count} poses, "
            f"got shape {np.shape(rotations)}"
        )
    if not np.all(np.isfinite(rot)):
        raise ValueError("rotations have non-finite values")
    return rot


def _check_poses(
    reference_points: np.ndarray,
    object_points: np.ndarray,
    rotations: np.ndarray,
    translations: np.ndarray,
    preset: str | Preset,
) -> tuple[Preset, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    preset = get_preset(preset)
    ref = _check_cloud(reference_points, "reference_points")
    obj = _check_cloud(object_points, "object_points")
    trans = np.asarray(translations, dtype=np.float64)
    if trans.ndim != 2 or trans.shape[1] != 3:
        raise ValueError(f"translations must be (P, 3), got shape {trans.shape}")
    if not np.all(np.isfinite(trans)):
        raise ValueError("translations have non-finite values")
    rot = _as_rotation_matrices(rotations, len(trans))
    return preset, ref, obj, rot, trans


def _describe_poses_numpy(
    reference_points: np.ndarray,
    object_points: np.ndarray,
    rotations: np.ndarray,
    translations: np.ndarray,
    preset: str | Preset = DEFAULT_PRESET,
    *,
    max_pairs_per_batch: int = 2_000_000,
) -> np.ndarray:
    """`describe_poses` in plain numpy: the reference implementation the kernel is tested on.

    Batched over poses (at most ``max_pairs_per_batch`` pose·pair values in memory); all
    cosines and distances come from inner products, binned against edge cosines.
    """
    preset, ref, obj, rot, trans = _check_poses(
        reference_points, object_points, rotations, translations, preset
    )

    centroid = reference_centroid(ref)
    r = ref - centroid  # (N, 3)
    r_squared = np.einsum("ij,ij->i", r, r)[:, None]  # (N, 1)
    r_z = r[:, 2:3]
    r_dot_pk = np.einsum("ij,ij->i", r, ref)[:, None]
    pk_squared = np.einsum("ij,ij->i", ref, ref)[:, None]
    pk_z = ref[:, 2:3]

    pairs = len(ref) * len(obj)
    batch = max(1, max_pairs_per_batch // pairs)
    out = np.empty((len(trans), preset.size))
    for start in range(0, len(trans), batch):
        stop = min(start + batch, len(trans))
        moved = np.einsum("pij,mj->pmi", rot[start:stop], obj) + trans[start:stop, None, :]
        # (B, N, M) products; d = q − p_k
        r_dot_q = np.einsum("ni,pmi->pnm", r, moved)
        pk_dot_q = np.einsum("ni,pmi->pnm", ref, moved)
        q_squared = np.einsum("pmi,pmi->pm", moved, moved)[:, None, :]
        r_dot_d = (r_dot_q - r_dot_pk).reshape(stop - start, -1)
        d_squared = np.maximum(q_squared - 2.0 * pk_dot_q + pk_squared, 0.0).reshape(
            stop - start, -1
        )
        d_z = (moved[:, None, :, 2] - pk_z).reshape(stop - start, -1)
        out[start:stop, : preset.core_size] = _histograms(
            r_dot_d,
            d_squared,
            d_z,
            np.repeat(r_squared, len(obj), axis=1).ravel(),
            np.repeat(r_z, len(obj), axis=1).ravel(),
            preset,
        )
    _fill_extra_blocks(out, ref, obj, rot, trans, preset)
    return out


# --------------------------------------------------------------------------- fast path

_KERNEL_LOCK = threading.Lock()
# Poses per kernel call: bounds the intermediate counts (~330 bytes a pose).
_KERNEL_BATCH_POSES = 1 << 16


def _squared_distance_threshold(edge: float) -> float:
    """The largest float64 x with float32(sqrt(x)) <= edge.

    The authors' code compares float32 distances with the edges; comparing squared float64
    distances with this threshold bins every pair exactly as that does, without a sqrt.
    """

    def inside(bits: int) -> bool:
        x = np.array([bits], dtype=np.int64).view(np.float64)
        return bool(np.sqrt(x).astype(np.float32).astype(np.float64)[0] <= edge)

    # Non-negative doubles are ordered as their bit patterns: bisect on the bits.
    lo = 0
    hi = int(np.array([4.0 * edge * edge + 1.0]).view(np.int64)[0])
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if inside(mid):
            lo = mid
        else:
            hi = mid
    return float(np.array([lo], dtype=np.int64).view(np.float64)[0])


@lru_cache(maxsize=32)
def _kernel_edges(preset: Preset) -> tuple[np.ndarray, np.ndarray]:
    cos_edges = preset.cosine_edges
    angle = cos_edges * np.abs(cos_edges)  # compared with cos·|cos|: same order, no sqrt
    dist = np.array([_squared_distance_threshold(e) for e in preset.distance_edges])
    return angle, dist


def _histograms_from_counts(
    theta: np.ndarray, phi: np.ndarray, below: np.ndarray, pairs: int, preset: Preset
) -> np.ndarray:
    """Descriptors from the kernel's cumulative counts (see `_descriptor_kernel`)."""

    def angle_histogram(cumulative: np.ndarray) -> np.ndarray:
        # cumulative[:, j] = #pairs with cos < edge j (edges decreasing), last = #defined.
        defined = cumulative[:, -1:]
        stacked = np.concatenate([defined, cumulative[:, :-1], np.zeros_like(defined)], axis=1)
        counts = stacked[:, :-1] - stacked[:, 1:]
        return counts / np.where(defined > 0, defined, 1)

    k = preset.nearest_count(pairs)
    capped = np.minimum(below, k)
    cumulative = np.concatenate([capped, np.full((len(below), 1), k)], axis=1)
    h_d = np.diff(cumulative, axis=1, prepend=0) / float(k)
    return np.concatenate([angle_histogram(theta), angle_histogram(phi), h_d], axis=1)


def describe_poses(
    reference_points: np.ndarray,
    object_points: np.ndarray,
    rotations: np.ndarray,
    translations: np.ndarray,
    preset: str | Preset = DEFAULT_PRESET,
    *,
    max_pairs_per_batch: int = 2_000_000,
) -> np.ndarray:
    """Descriptors of P poses of the object relative to a fixed reference.

    Pose i moves the object's points as ``R_i p + t_i``; the reference points stay as
    given.  Runs a compiled kernel parallel over poses (numba; compiled once per machine
    and cached); memory does not grow with the number of pairs.

    Parameters
    ----------
    reference_points : (N, 3) array
    object_points : (M, 3) array
        The object in its own frame.
    rotations : (P, 3, 3) rotation matrices or (P, 4) quaternions [w, x, y, z]
    translations : (P, 3) array
    preset : str or Preset
    max_pairs_per_batch : int
        Accepted for compatibility with the numpy path; the kernel holds no per-pair
        arrays and works through the poses in batches of 65,536.

    Returns
    -------
    (P, K) float64 array, equal to the plain numpy computation (`_describe_poses_numpy`)
    bin for bin.
    """
    del max_pairs_per_batch
    preset, ref, obj, rot, trans = _check_poses(
        reference_points, object_points, rotations, translations, preset
    )
    if len(trans) == 0:
        return np.empty((0, preset.size))
    import numba

    from teachbot import _descriptor_kernel as kernel

    r = ref - reference_centroid(ref)
    r_squared = np.einsum("ij,ij->i", r, r)
    n1_squared = r_squared - r[:, 2] ** 2
    n1_squared = np.where(n1_squared > _PARALLEL_EPS * r_squared, n1_squared, 0.0)
    angle_edges, distance_edges = _kernel_edges(preset)
    ref_rows, r_rows, obj = (np.ascontiguousarray(a) for a in (ref.T, r.T, obj))
    out = np.empty((len(trans), preset.size))
    for start in range(0, len(trans), _KERNEL_BATCH_POSES):
        stop = min(start + _KERNEL_BATCH_POSES, len(trans))
        # The workqueue threading layer must not be entered from two threads at once; the
        # kernel already uses every core, so callers in threads take turns per batch.
        with _KERNEL_LOCK:
            theta, phi, below = kernel.pose_counts(
                ref_rows,
                r_rows,
                r_squared,
                n1_squared,
                obj,
                np.ascontiguousarray(rot[start:stop]),
                np.ascontiguousarray(trans[start:stop]),
                angle_edges,
                distance_edges,
                1.0 if preset.n2_is_d_cross_r else -1.0,
                _PARALLEL_EPS,
                float(np.finfo(float).tiny),
                numba.get_num_threads(),
            )
        out[start:stop, : preset.core_size] = _histograms_from_counts(
            theta, phi, below, len(ref) * len(obj), preset
        )
    _fill_extra_blocks(out, ref, obj, rot, trans, preset)
    return out
