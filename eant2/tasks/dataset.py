"""The frozen visual-servoing data file: where it lives, its checksum, reading and validation.

Arrays and conventions: ``eant2/tasks/data/CONVENTIONS.md`` (DESIGN.md, "The visual-servoing
benchmark"). The checksum (``generate.checksum``) is over the arrays, not the zip container.
"""

from __future__ import annotations

import importlib.resources
import zipfile
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from eant2.tasks.generate import ARRAY_NAMES, checksum

Arrays = dict[str, NDArray[np.generic]]

#: Checksum of the frozen data set shipped with the package (``python -m eant2.tasks.generate``).
EXPECTED_SHA256 = "eeb1083a32fa75a5ca61dda1f016f6033309f46895fa15b48ed61d270202d21c"
DATA_FILE = "visual_servoing.npz"


def default_path() -> Path:
    """The frozen data set inside the installed package."""
    return Path(str(importlib.resources.files("eant2.tasks") / "data" / DATA_FILE))


def read_arrays(path: Path, expected_sha256: str | None = EXPECTED_SHA256) -> Arrays:
    """The named arrays of a data file, checksum verified unless ``expected_sha256`` is None.

    Missing, unreadable, incomplete, tampered or geometrically invalid -> ValueError (one line).
    """
    if not path.is_file():
        raise ValueError(f"visual-servoing data file {path} does not exist")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except (OSError, ValueError, zipfile.BadZipFile) as error:
        raise ValueError(
            f"visual-servoing data file {path} is not a readable npz: {error}"
        ) from None
    missing = [name for name in ARRAY_NAMES if name not in arrays]
    if missing:
        raise ValueError(
            f"visual-servoing data file {path} lacks array(s) {', '.join(missing)}; "
            f"expected {', '.join(ARRAY_NAMES)}"
        )
    if expected_sha256 is not None:
        actual = checksum(arrays)
        if actual != expected_sha256:
            raise ValueError(
                f"visual-servoing data file {path} has checksum {actual}, "
                f"expected {expected_sha256}"
            )
    problem = geometry_problem(arrays)
    if problem:
        raise ValueError(f"visual-servoing data file {path}: {problem}")
    return arrays


def geometry_problem(arrays: Arrays) -> str | None:
    """What breaks the benchmark's assumptions in arrays, or None.

    Shapes as in CONVENTIONS.md; finite values; one shared rotation for every pose (3 DOF);
    markers in one plane parallel to the sensor; every pose sees the object in front of the
    camera beyond the contact distance; pairings index the teach poses.
    """
    shapes = {
        "markers": (4, 3),
        "focal_length": (),
        "sensor": (2,),
        "contact_distance": (),
        "teach_poses": (None, 4, 4),
        "start_poses": (None, 4, 4),
        "test_start_poses": (None, 4, 4),
        "pairing": (None,),
        "test_pairing": (None,),
    }
    for name, shape in shapes.items():
        value = arrays[name]
        fits = value.ndim == len(shape) and all(
            s in (None, v) for s, v in zip(shape, value.shape, strict=True)
        )
        if not fits:
            return f"array {name} has shape {value.shape}, expected {shape} (None: any)"
        if not np.all(np.isfinite(value)):
            return f"array {name} has non-finite values"
    n_teach = len(arrays["teach_poses"])
    for start, pairing in (("start_poses", "pairing"), ("test_start_poses", "test_pairing")):
        if len(arrays[start]) != len(arrays[pairing]):
            return f"{start} and {pairing} differ in length"
        index = arrays[pairing]
        if index.dtype.kind not in "iu" or index.min() < 0 or index.max() >= n_teach:
            return f"{pairing} must be integers in [0, {n_teach})"
    poses = np.concatenate([arrays[k] for k in ("teach_poses", "start_poses", "test_start_poses")])
    rotation = poses[0, :3, :3]
    if not np.allclose(poses[:, :3, :3], rotation, atol=1e-12, rtol=0.0) or not np.allclose(
        rotation.T @ rotation, np.eye(3), atol=1e-12
    ):
        return "all poses must share one orthonormal rotation (3-DOF translation only)"
    markers = np.asarray(arrays["markers"], dtype=np.float64)
    along_axis = markers @ rotation[:, 2]
    if np.ptp(along_axis) > 1e-9:
        return "the markers must lie in a plane parallel to the sensor"
    depths = along_axis[0] - poses[:, :3, 3] @ rotation[:, 2]
    if depths.min() <= float(arrays["contact_distance"]) or float(arrays["contact_distance"]) <= 0:
        return "every pose must see the object at a depth beyond contact_distance > 0"
    return None
