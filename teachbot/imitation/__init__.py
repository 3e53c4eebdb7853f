"""Sample-based pose search (paper §6.2): where to put a new object so a relation holds.

One module per job: `grid` the translations, `rotations` the rotations and the demos'
tilts, `loss` descriptors of poses and eq. 2, `physics` collision, settling, support and
stability, `refine` the local refinement, `search` the search and its passes, `result`
its candidates and results, `options` the one options object (`SearchOptions`) with its
presets and bounds, `state` what a running search shares between its passes.
"""

from teachbot.imitation.grid import DEFAULT_GRID, MAX_GRID_GROWTH, Grid, grid_for
from teachbot.imitation.loss import (
    check_inputs,
    describe_poses_of,
    loss_of_descriptors,
    loss_of_poses,
)
from teachbot.imitation.options import (
    DEFAULT_CHUNK,
    DEFAULT_MAX_CHECKS,
    LIMITS,
    MAX_POSES,
    MAX_SEARCH_BYTES,
    SearchEstimate,
    SearchOptionError,
    SearchOptions,
    options_items,
    options_summary,
)
from teachbot.imitation.physics import (
    CONTACT_TOLERANCE,
    LEAN_TOLERANCE,
    SETTLE_CLEARANCE,
    TABLE_TOLERANCE,
    foot_rests,
    is_feasible,
    is_stable,
    settle_pose,
    support_points,
)
from teachbot.imitation.result import Candidate, SearchResult
from teachbot.imitation.rotations import (
    TILT_TOLERANCE,
    check_tilts,
    search_rotations,
    tilt_matches,
    tilt_representatives,
    upright_rotations,
)
from teachbot.imitation.search import search_pose
from teachbot.imitation.state import Progress, SearchStage, Stage

__all__ = [
    "CONTACT_TOLERANCE",
    "DEFAULT_CHUNK",
    "DEFAULT_GRID",
    "DEFAULT_MAX_CHECKS",
    "LEAN_TOLERANCE",
    "LIMITS",
    "MAX_GRID_GROWTH",
    "MAX_POSES",
    "MAX_SEARCH_BYTES",
    "SETTLE_CLEARANCE",
    "TABLE_TOLERANCE",
    "TILT_TOLERANCE",
    "Candidate",
    "Grid",
    "Progress",
    "SearchEstimate",
    "SearchOptionError",
    "SearchOptions",
    "SearchResult",
    "SearchStage",
    "Stage",
    "check_inputs",
    "check_tilts",
    "describe_poses_of",
    "foot_rests",
    "grid_for",
    "is_feasible",
    "is_stable",
    "loss_of_descriptors",
    "loss_of_poses",
    "options_items",
    "options_summary",
    "search_pose",
    "search_rotations",
    "settle_pose",
    "support_points",
    "tilt_matches",
    "tilt_representatives",
    "upright_rotations",
]
