"""2D grid maps and the ROS map_server file format (map.yaml + image).

Layout follows the ROS OccupancyGrid: ``cells[i, j]`` is the cell whose
lower-left corner is at ``origin + (j, i) * resolution``; row index grows
along +y, column index along +x. The image file is stored top row first
(max y at the top), so rows are flipped on load and save.

Cell values follow ROS too: -1 unknown, 0 free ... 100 occupied.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray

from robot.core.errors import MapError

UNKNOWN = -1
FREE = 0
OCCUPIED = 100

# map_saver's grey levels for a trinary map.
_PIX_FREE = 254
_PIX_OCCUPIED = 0
_PIX_UNKNOWN = 205


@dataclass(frozen=True)
class GridMap:
    """A 2D grid of occupancy values in a fixed frame."""

    cells: NDArray[np.int8]
    """(H, W) values: -1 unknown, 0 free ... 100 occupied; row i along +y."""
    resolution: float
    """Cell size, m."""
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Pose (x m, y m, yaw rad) of the lower-left corner of cell (0, 0)."""
    occupied_thresh: float = 0.65
    """Probability above which a cell counts as occupied (kept for saving)."""
    free_thresh: float = 0.196
    """Probability below which a cell counts as free (kept for saving)."""

    def __post_init__(self) -> None:
        c = np.asarray(self.cells)
        if c.ndim != 2 or c.size == 0:
            raise ValueError(f"GridMap.cells must be a non-empty 2D array, got shape {c.shape}")
        if not (self.resolution > 0 and math.isfinite(self.resolution)):
            raise ValueError(f"GridMap.resolution must be positive, got {self.resolution}")

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.cells.shape[0]), int(self.cells.shape[1]))

    @property
    def occupied(self) -> NDArray[np.bool_]:
        """(H, W) cells above the occupied threshold."""
        return self.cells >= int(round(self.occupied_thresh * 100))

    @property
    def free(self) -> NDArray[np.bool_]:
        """(H, W) cells known free."""
        return (self.cells >= 0) & (self.cells <= int(round(self.free_thresh * 100)))

    @property
    def unknown(self) -> NDArray[np.bool_]:
        return self.cells < 0

    def world_to_cell(self, xy: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Row and column indices (may lie outside the grid) of points (N, 2)."""
        p = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        ox, oy, yaw = self.origin
        dx, dy = p[:, 0] - ox, p[:, 1] - oy
        c, s = math.cos(yaw), math.sin(yaw)
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        return (
            np.floor(ly / self.resolution).astype(np.int64),
            np.floor(lx / self.resolution).astype(np.int64),
        )

    def cell_centers(self, rows: ArrayLike, cols: ArrayLike) -> NDArray[np.float64]:
        """World positions (N, 2) of the centres of the given cells."""
        r = np.asarray(rows, dtype=np.float64).reshape(-1)
        q = np.asarray(cols, dtype=np.float64).reshape(-1)
        lx, ly = (q + 0.5) * self.resolution, (r + 0.5) * self.resolution
        ox, oy, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        return np.stack([ox + c * lx - s * ly, oy + s * lx + c * ly], axis=-1)

    def inside(self, rows: ArrayLike, cols: ArrayLike) -> NDArray[np.bool_]:
        r, q = np.asarray(rows), np.asarray(cols)
        h, w = self.shape
        return (r >= 0) & (r < h) & (q >= 0) & (q < w)

    def extent_corners(self) -> NDArray[np.float64]:
        """World positions (4, 2) of the grid's outer corners."""
        h, w = self.shape
        r = np.array([-0.5, -0.5, h - 0.5, h - 0.5])
        q = np.array([-0.5, w - 0.5, w - 0.5, -0.5])
        return self.cell_centers(r, q)


def load_ros_map(yaml_path: str | Path) -> GridMap:
    """Load a ROS map_server map (map.yaml + .pgm/.png image).

    Follows map_server: ``occ = (255 - p) / 255`` (or ``p / 255`` with
    ``negate: 1``); above ``occupied_thresh`` is occupied, below
    ``free_thresh`` free, between unknown (mode ``trinary``, the default);
    mode ``scale`` keeps the graded value, ``raw`` takes pixels as values.
    """
    path = Path(yaml_path)
    try:
        meta = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise MapError(path, "", f"cannot read: {exc.strerror or exc}") from None
    except yaml.YAMLError as exc:
        raise MapError(path, "", f"not valid YAML: {exc}") from None
    if not isinstance(meta, dict):
        raise MapError(path, "", "expected a mapping with image, resolution, origin")
    for key in ("image", "resolution", "origin"):
        if key not in meta:
            raise MapError(path, key, "missing required key")
    known = {"image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode"}
    for key in meta:
        if key not in known:
            raise MapError(path, str(key), f"unknown key (known: {', '.join(sorted(known))})")
    res = _number(meta["resolution"], path, "resolution")
    if res <= 0:
        raise MapError(path, "resolution", f"must be > 0, got {res}")
    origin = meta["origin"]
    if not (isinstance(origin, list) and len(origin) == 3):
        raise MapError(path, "origin", f"expected [x, y, yaw], got {origin!r}")
    ox, oy, oyaw = (_number(v, path, f"origin[{i}]") for i, v in enumerate(origin))
    negate = meta.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise MapError(path, "negate", f"must be 0 or 1, got {negate!r}")
    occ_t = _number(meta.get("occupied_thresh", 0.65), path, "occupied_thresh")
    free_t = _number(meta.get("free_thresh", 0.196), path, "free_thresh")
    if not (0.0 <= free_t < occ_t <= 1.0):
        raise MapError(
            path,
            "free_thresh",
            f"need 0 <= free_thresh < occupied_thresh <= 1, got {free_t} and {occ_t}",
        )
    mode = meta.get("mode", "trinary")
    if mode not in ("trinary", "scale", "raw"):
        raise MapError(path, "mode", f"must be trinary, scale or raw, got {mode!r}")
    image_name = meta["image"]
    if not isinstance(image_name, str) or not image_name:
        raise MapError(path, "image", f"expected a file name, got {image_name!r}")
    image_path = Path(image_name) if Path(image_name).is_absolute() else path.parent / image_name
    if not image_path.is_file():
        raise MapError(path, "image", f"image file not found: {image_path}")
    img = cv2.imread(str(image_path), cv2.IMREAD_UNCHANGED)
    if img is None or img.size == 0:
        raise MapError(image_path, "", "cannot decode the map image (expected PGM or PNG)")
    if img.ndim == 3:
        img = img[..., :3].mean(axis=2)
    if img.dtype == np.uint16:
        img = img / 257.0
    pix = np.asarray(img, dtype=np.float64)
    pix = np.flipud(pix)  # file rows are top (max y) first
    if mode == "raw":
        cells = np.clip(pix, -1, 100).astype(np.int8)
        cells[pix > 100] = UNKNOWN
    else:
        occ = pix / 255.0 if negate else (255.0 - pix) / 255.0
        cells = np.full(pix.shape, UNKNOWN, dtype=np.int8)
        cells[occ > occ_t] = OCCUPIED
        cells[occ < free_t] = FREE
        if mode == "scale":
            between = (occ >= free_t) & (occ <= occ_t)
            cells[between] = np.round(99 * (occ[between] - free_t) / (occ_t - free_t)).astype(
                np.int8
            )
    return GridMap(np.ascontiguousarray(cells), res, (ox, oy, oyaw), occ_t, free_t)


def save_ros_map(grid: GridMap, directory: str | Path, name: str = "map") -> Path:
    """Write ``name.yaml`` + ``name.pgm`` (trinary, like map_saver); return the yaml path."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    pix = np.full(grid.shape, _PIX_UNKNOWN, dtype=np.uint8)
    pix[grid.free] = _PIX_FREE
    pix[grid.occupied] = _PIX_OCCUPIED
    image_path = out / f"{name}.pgm"
    if not cv2.imwrite(str(image_path), np.flipud(pix)):
        raise MapError(image_path, "", "cannot write the map image")
    meta = {
        "image": image_path.name,
        "resolution": float(grid.resolution),
        "origin": [float(v) for v in grid.origin],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
        "mode": "trinary",
    }
    yaml_path = out / f"{name}.yaml"
    yaml_path.write_text(yaml.safe_dump(meta, sort_keys=False), encoding="utf-8")
    return yaml_path


def _number(value: object, path: Path, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MapError(path, key, f"expected a number, got {value!r}")
    if not math.isfinite(value):
        raise MapError(path, key, f"expected a finite number, got {value}")
    return float(value)
