"""Seeded generator of the visual-servoing data set (DESIGN.md, "The visual-servoing benchmark").

The paper (Sec. 3) states 29 teach poses, 1023 start poses each paired with a teach pose, a sensor
of 8/3 mm x 2 mm and three reference values measured on its data: not moving scores F = -0.85, one
undamped Image-Jacobian step F = -0.61, and the 10 inputs span a 4-dimensional subspace
(covariance eigenvalues about 1.70, 0.71, 0.13, 0.04). Everything else - focal length, marker
geometry, pose ranges, contact distance - is not published; ``Ranges`` holds the values we
calibrated so that our data reproduces those three anchors (numbers and reasons in
``eant2/tasks/data/CONVENTIONS.md``).

World: the object lies in the plane z = 0 of its frame, markers at the corners of a rectangle; the
camera looks straight down at it (``R = diag(1, -1, -1)`` for every pose, so the object plane is
parallel to the sensor and every pose differs only in camera position). Depth = camera height.

Sampling (one ``SeedSequence`` spawns the teach, training and test generators):

- teach pose: depth ``Z*`` uniform in ``teach_depth``; lateral position uniform over all positions
  at that depth where every marker is at least ``teach_margin`` mm inside the sensor;
- start pose i: paired with teach pose ``pairing[i]`` (every teach pose used 35 or 36 times, in a
  random order); depth ``Z = r Z*`` with ``r`` log-uniform in ``depth_ratio``; lateral position
  uniform over the positions where every marker is at least ``start_margin`` mm inside the sensor.

Why these choices: the undamped Image Jacobian of this geometry is exact in x/y but linearises
``1/Z``; its residual image error is exactly ``(r - 1) / (2 - r)`` times the start image error
(CONVENTIONS.md), so the depth-ratio range sets the Jacobian anchor, the lateral freedom sets the
no-move anchor and the two leading eigenvalues, and the teach-depth spread the two small ones.
"""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

SENSOR_MM: tuple[float, float] = (8.0 / 3.0, 2.0)
#: Camera orientation shared by all poses: looking down the object's -z axis.
ROTATION: FloatArray = np.diag([1.0, -1.0, -1.0])

#: Array names of the frozen file, in checksum order (DESIGN.md plus ``contact_distance``).
ARRAY_NAMES: tuple[str, ...] = (
    "markers",
    "focal_length",
    "sensor",
    "contact_distance",
    "teach_poses",
    "start_poses",
    "test_start_poses",
    "pairing",
    "test_pairing",
)


@dataclasses.dataclass(frozen=True)
class Ranges:
    """The calibrated world and sampling ranges (lengths in mm; see the module docstring)."""

    seed: int = 2007
    n_teach: int = 29
    n_tasks: int = 1023
    focal_length: float = 6.0
    marker_half_size: tuple[float, float] = (20.3, 19.6)
    teach_depth: tuple[float, float] = (196.0, 494.0)
    depth_ratio: tuple[float, float] = (0.8, 1.637)
    teach_margin: float = 0.1
    start_margin: float = 0.117
    contact_distance: float = 50.0

    def __post_init__(self) -> None:
        lo, hi = self.teach_depth
        if not 0.0 < self.contact_distance < lo * self.depth_ratio[0] or lo > hi:
            raise ValueError(
                f"Ranges: need 0 < contact_distance ({self.contact_distance}) < smallest start "
                f"depth ({lo * self.depth_ratio[0]}) and teach_depth lo <= hi ({self.teach_depth})"
            )
        if not 0.0 < self.depth_ratio[0] <= self.depth_ratio[1]:
            raise ValueError(f"Ranges: depth_ratio must be 0 < lo <= hi, got {self.depth_ratio}")


def marker_layout(ranges: Ranges) -> FloatArray:
    """Markers (4, 3) in the object frame, counter-clockwise so p1-p3 and p2-p4 are diagonals."""
    a, b = ranges.marker_half_size
    return np.array([[-a, -b, 0.0], [a, -b, 0.0], [a, b, 0.0], [-a, b, 0.0]])


def poses_at(positions: FloatArray) -> FloatArray:
    """Camera poses (N, 4, 4) with the fixed orientation ``ROTATION`` at positions (N, 3)."""
    poses = np.zeros((len(positions), 4, 4))
    poses[:, :3, :3] = ROTATION
    poses[:, :3, 3] = positions
    poses[:, 3, 3] = 1.0
    return poses


def _lateral(
    rng: np.random.Generator,
    markers: FloatArray,
    depth: FloatArray,
    focal_length: float,
    margin: float,
) -> FloatArray:
    """Camera (x, y) uniform over the positions where all markers are ``margin`` inside the sensor.

    With ``R = diag(1, -1, -1)`` a marker is seen at ``f (mx - x) / Z`` and ``f (y - my) / Z``.
    depth: (N,) -> (N, 2).
    """
    half = (np.asarray(SENSOR_MM) / 2.0 - margin)[None, :] * depth[:, None] / focal_length
    lo = markers[:, :2].max(axis=0) - half
    hi = markers[:, :2].min(axis=0) + half
    if np.any(hi <= lo):
        raise ValueError("Ranges: the markers do not fit on the sensor at the sampled depths")
    return lo + (hi - lo) * rng.random(lo.shape)


def _log_uniform(rng: np.random.Generator, bounds: tuple[float, float], n: int) -> FloatArray:
    lo, hi = np.log(bounds[0]), np.log(bounds[1])
    return np.exp(lo + (hi - lo) * rng.random(n))


def generate(ranges: Ranges | None = None) -> dict[str, NDArray[np.generic]]:
    """The data set as the arrays of ``ARRAY_NAMES`` (poses: camera in the object frame)."""
    ranges = ranges or Ranges()
    markers = marker_layout(ranges)
    f = ranges.focal_length
    teach_seq, train_seq, test_seq = np.random.SeedSequence(ranges.seed).spawn(3)

    rng = np.random.default_rng(teach_seq)
    teach_depth = ranges.teach_depth[0] + np.diff(ranges.teach_depth) * rng.random(ranges.n_teach)
    teach_xy = _lateral(rng, markers, teach_depth, f, ranges.teach_margin)
    teach_poses = poses_at(np.column_stack([teach_xy, teach_depth]))

    def start_set(seq: np.random.SeedSequence) -> tuple[FloatArray, NDArray[np.int64]]:
        rng = np.random.default_rng(seq)
        pairing = rng.permutation(np.arange(ranges.n_tasks) % ranges.n_teach)
        depth = teach_depth[pairing] * _log_uniform(rng, ranges.depth_ratio, ranges.n_tasks)
        xy = _lateral(rng, markers, depth, f, ranges.start_margin)
        return poses_at(np.column_stack([xy, depth])), pairing.astype(np.int64)

    start_poses, pairing = start_set(train_seq)
    test_start_poses, test_pairing = start_set(test_seq)
    return {
        "markers": markers,
        "focal_length": np.asarray(f, dtype=np.float64),
        "sensor": np.asarray(SENSOR_MM),
        "contact_distance": np.asarray(ranges.contact_distance, dtype=np.float64),
        "teach_poses": teach_poses,
        "start_poses": start_poses,
        "test_start_poses": test_start_poses,
        "pairing": pairing,
        "test_pairing": test_pairing,
    }


def checksum(arrays: dict[str, NDArray[np.generic]]) -> str:
    """sha256 over name, dtype, shape and bytes of each array in ``ARRAY_NAMES`` order.

    Independent of the npz container (whose zip entries carry timestamps).
    """
    digest = hashlib.sha256()
    for name in ARRAY_NAMES:
        value = np.ascontiguousarray(arrays[name])
        digest.update(f"{name}|{value.dtype.str}|{value.shape}|".encode())
        digest.update(value.tobytes())
    return digest.hexdigest()


def freeze(path: str, ranges: Ranges | None = None) -> str:
    """Write the generated data set to ``path`` (npz) and return its checksum."""
    arrays = generate(ranges)
    np.savez_compressed(path, **arrays)  # type: ignore[arg-type]
    return checksum(arrays)


if __name__ == "__main__":
    import sys

    target = sys.argv[1] if len(sys.argv) > 1 else "eant2/tasks/data/visual_servoing.npz"
    print(freeze(target))
