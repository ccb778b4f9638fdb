"""Floor plans: image -> wall map, the only OpenCV (cv2) importer.

A floor plan is a greyscale image, walls dark on light, placed in the world like a ROS map:
``resolution`` [m/px] and ``origin`` = world position [m] of the image's bottom-left corner.
Two wall materials are told apart by grey level (COST-231 multi-wall model classes):
near-black pixels are *heavy* walls (concrete, load-bearing), mid-grey pixels are *light*
walls (plasterboard partitions). Everything light is free floor.

The walls are used twice: as the obstacles the multi-wall WiFi model counts (``count_crossings``)
and, later, as the static boxes of the physics world (``wall_boxes``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from robot_ipp.errors import UserError, no_file

# OpenCV's own warnings (an image format it cannot read, say) would be a second line before ours
cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)

FREE, LIGHT, HEAVY = 0, 1, 2
#: grey level written for each label by ``save_floorplan``
GREY = {FREE: 255, LIGHT: 128, HEAVY: 0}
MAX_PIXELS = 10**8
"""the most pixels a floor plan may have (10000 x 10000): its clearance map alone takes 4 bytes a pixel"""
MAX_COORD_M = 1e7
"""how far [m] from (0, 0) a floor plan may reach: as far as projected coordinates on Earth go
(UTM northings reach 10 000 km); the simulation shifts pybullet's origin to the plan
(``sim.physics``), so a plan there drives as it does at home"""
#: grey < HEAVY_BELOW is a heavy wall, grey < LIGHT_BELOW a light wall, else free
HEAVY_BELOW = 64
LIGHT_BELOW = 192


@dataclass(frozen=True)
class FloorPlan:
    """Wall map of a floor.

    labels: (H, W) uint8, FREE / LIGHT / HEAVY per pixel; row 0 is the top of the image (max y).
    resolution: [m/px]. origin: world (x, y) [m] of the bottom-left image corner.
    """

    labels: np.ndarray
    resolution: float
    origin: tuple[float, float]

    @property
    def shape(self) -> tuple[int, int]:
        rows, cols = self.labels.shape
        return rows, cols

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) [m] of the image, for plotting."""
        h, w = self.labels.shape
        x0, y0 = self.origin
        return (x0, x0 + w * self.resolution, y0, y0 + h * self.resolution)

    def to_pixel(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World points (N, 2) [m] -> integer (row, col) arrays; may fall outside the image."""
        xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        h = self.labels.shape[0]
        col = np.floor((xy[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        row = h - 1 - np.floor((xy[:, 1] - self.origin[1]) / self.resolution).astype(np.int64)
        return row, col

    def clearance(self) -> np.ndarray:
        """(H, W) distance [m] from each pixel centre to the nearest wall pixel (0 on walls)."""
        return _clearance(self)

    def cell_grid(self, cell: float) -> tuple[np.ndarray, tuple[int, int]]:
        """Centres (rows * cols, 2) [m] of square cells of side ``cell`` covering the plan from its
        lower-left corner, row-major with rows along y, and (rows, cols)."""
        xmin, xmax, ymin, ymax = self.extent
        cols, rows = max(1, int(np.ceil((xmax - xmin) / cell))), max(1, int(np.ceil((ymax - ymin) / cell)))
        gx, gy = np.meshgrid(xmin + (np.arange(cols) + 0.5) * cell, ymin + (np.arange(rows) + 0.5) * cell)
        return np.stack([gx.ravel(), gy.ravel()], axis=1), (rows, cols)

    def clearance_at(self, xy: np.ndarray) -> np.ndarray:
        """Distance [m] to the nearest wall for world points (N, 2); 0 outside the image."""
        row, col = self.to_pixel(xy)
        h, w = self.labels.shape
        inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
        out = np.zeros(len(row))
        dist = self.clearance()
        out[inside] = dist[row[inside], col[inside]]
        return out

    def segment_clear(self, a, b, clearance: float = 0.0) -> bool:
        """True when every point of segment a-b [m] is more than ``clearance`` [m] from a wall."""
        a = np.asarray(a, dtype=np.float64)
        b = np.asarray(b, dtype=np.float64)
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / (0.5 * self.resolution))) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        return bool(np.all(self.clearance_at(a + t * (b - a)) > clearance))

    def wall_boxes(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned boxes covering the wall pixels exactly.

        Returns (boxes (M, 4) as [xmin, ymin, xmax, ymax] [m], material (M,) LIGHT/HEAVY).
        Runs of wall pixels in each row are merged with identical runs in the rows below,
        so an axis-aligned wall becomes one box.
        """
        return _wall_boxes(self)

    def count_crossings(self, source, points: np.ndarray) -> np.ndarray:
        """Walls crossed by the segments source -> points[i].

        source: (2,) [m]; points: (N, 2) [m]. Returns (N, 2) int counts [light, heavy]:
        the number of wall boxes of each material that each segment intersects.
        """
        boxes, material = self.wall_boxes()
        pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
        out = np.zeros((len(pts), 2), dtype=np.int64)
        if len(boxes) == 0:
            return out
        src = np.asarray(source, dtype=np.float64)
        chunk = max(1, 2_000_000 // len(boxes))
        for s in range(0, len(pts), chunk):
            hit = segments_hit_boxes(src, pts[s : s + chunk], boxes)
            out[s : s + chunk, 0] = hit[:, material == LIGHT].sum(axis=1)
            out[s : s + chunk, 1] = hit[:, material == HEAVY].sum(axis=1)
        return out


def segments_hit_boxes(src: np.ndarray, pts: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """(N, M) bool: does segment src -> pts[i] intersect box j? (Liang-Barsky slab test)."""
    d = pts - src  # (N, 2)
    tmin = np.zeros((len(pts), len(boxes)))
    tmax = np.ones((len(pts), len(boxes)))
    with np.errstate(divide="ignore", invalid="ignore"):
        for axis in (0, 1):
            lo = boxes[None, :, axis]
            hi = boxes[None, :, axis + 2]
            da = d[:, axis : axis + 1]
            t1 = (lo - src[axis]) / da
            t2 = (hi - src[axis]) / da
            parallel = np.abs(da) < 1e-12
            inside = (src[axis] >= lo) & (src[axis] <= hi)
            t_lo = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
            t_hi = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
            tmin = np.maximum(tmin, t_lo)
            tmax = np.minimum(tmax, t_hi)
    return tmin <= tmax


def _clearance(plan: FloorPlan) -> np.ndarray:
    cache = plan.__dict__.get("_clearance")
    if cache is None:
        free = (plan.labels == FREE).astype(np.uint8)
        # pad with wall so the image border counts as a wall
        padded = cv2.copyMakeBorder(free, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0)
        dist = cv2.distanceTransform(padded, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
        cache = dist.astype(np.float64) * plan.resolution
        object.__setattr__(plan, "_clearance", cache)
    return cache


def _wall_boxes(plan: FloorPlan) -> tuple[np.ndarray, np.ndarray]:
    cache = plan.__dict__.get("_boxes")
    if cache is not None:
        return cache
    h, _ = plan.labels.shape
    res = plan.resolution
    x0, y0 = plan.origin
    boxes: list[list[float]] = []
    material: list[int] = []
    for mat in (LIGHT, HEAVY):
        mask = plan.labels == mat
        open_runs: dict[tuple[int, int], int] = {}  # (c0, c1) -> first row
        for r in range(h + 1):
            runs = set(_row_runs(mask[r])) if r < h else set()
            for run, r0 in list(open_runs.items()):
                if run not in runs:
                    c0, c1 = run
                    boxes.append([x0 + c0 * res, y0 + (h - r) * res, x0 + (c1 + 1) * res, y0 + (h - r0) * res])
                    material.append(mat)
                    del open_runs[run]
            for run in runs:
                open_runs.setdefault(run, r)
    cache = (np.array(boxes, dtype=np.float64).reshape(-1, 4), np.array(material, dtype=np.int64))
    object.__setattr__(plan, "_boxes", cache)
    return cache


def _row_runs(row: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive (start, end) column pairs of the True runs in a boolean row."""
    padded = np.concatenate([[False], row, [False]])
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    return [(int(s), int(e) - 1) for s, e in zip(edges[::2], edges[1::2])]


def load_floorplan(path: str | Path, resolution: float, origin=(0.0, 0.0)) -> FloorPlan:
    """Read a floor-plan image and classify its pixels into free / light wall / heavy wall."""
    path = Path(path)
    if not (resolution > 0):
        raise UserError(f"floor-plan scale must be > 0 m/px, got {resolution}; pass the metres per pixel of the image")
    if not path.is_file():
        raise UserError(f"{no_file(path, 'floor plan')}; pass the path of a PNG/JPEG image")
    grey = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if grey is None:
        raise UserError(f"floor plan {path} is not a readable image; save it as PNG (walls dark on light)")
    if grey.size > MAX_PIXELS:
        raise UserError(f"floor plan {path} has {grey.shape[1]} x {grey.shape[0]} pixels, more than {MAX_PIXELS:.0e}; "
                        "scale it down (and --scale up with it)")
    labels = np.full(grey.shape, FREE, dtype=np.uint8)
    labels[grey < LIGHT_BELOW] = LIGHT
    labels[grey < HEAVY_BELOW] = HEAVY
    plan = FloorPlan(labels=labels, resolution=float(resolution), origin=(float(origin[0]), float(origin[1])))
    if not max(abs(v) for v in plan.extent) <= MAX_COORD_M:
        raise UserError(f"floor plan {path}: its origin [{plan.origin[0]:g}, {plan.origin[1]:g}] m and scale {resolution:g} m/px put it beyond "
                        f"+-{MAX_COORD_M:g} m of (0, 0), farther than projected coordinates on Earth reach; check "
                        "that the origin is in metres and the scale in metres per pixel")
    return plan


def save_floorplan(path: str | Path, labels: np.ndarray) -> None:
    """Write a label map as a greyscale PNG that ``load_floorplan`` reads back exactly."""
    grey = np.empty(labels.shape, dtype=np.uint8)
    for lab, g in GREY.items():
        grey[labels == lab] = g
    if not cv2.imwrite(str(path), grey):
        raise UserError(f"could not write floor plan {path}; check the folder exists and is writable")
