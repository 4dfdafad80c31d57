"""A uniform grid over a forest's trees, so that "which trees can come within
``r`` of ``p``" costs in proportion to the trees near ``p``, not to the forest.

Each tree is filed under the cell of its bounding disc's centre.  A tree whose
radius exceeds the cell size is kept on a short list that every query
returns as a candidate, so the grid never misses a tree however large; a
query for radius ``r`` scans the cells within ``r`` plus one cell of ``p``
and then filters the candidates exactly, by the bounding discs:
``|c - p| - radius <= r``.  Cells are stored row-major in CSR form (tree
indices sorted by cell, and each cell's start), so the cells of one row of a
query are one contiguous slice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Smallest cell (m), and cells per tree at most (so a sparse forest spread over a
#: large area does not allocate a huge empty grid).
MIN_CELL_M = 1.0
CELLS_PER_TREE = 4
#: The cell is this many times the median tree radius.
CELL_PER_RADIUS = 4.0


def _ranges(starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """The concatenation of ``arange(s, e)`` over the pairs, without a Python loop."""
    lengths = ends - starts
    total = int(lengths.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    shift = np.repeat(starts - np.cumsum(lengths) + lengths, lengths)
    return shift + np.arange(total)


@dataclass(frozen=True)
class TreeGrid:
    """The grid of a set of bounding discs ``centers (T, 2)``, ``radii (T,)`` (metres)."""

    centers: np.ndarray
    radii: np.ndarray
    cell: float
    origin: tuple[float, float]
    shape: tuple[int, int]  # (columns along x, rows along y)
    order: np.ndarray  # the filed trees' indices, sorted by cell
    starts: np.ndarray  # (cells + 1,): cell k holds order[starts[k]:starts[k + 1]]
    big: np.ndarray  # trees larger than a cell: candidates of every query

    @classmethod
    def build(cls, centers: np.ndarray, radii: np.ndarray) -> TreeGrid:
        centers = np.asarray(centers, dtype=float).reshape(-1, 2)
        radii = np.asarray(radii, dtype=float)
        count = len(radii)
        if count == 0:
            empty = np.zeros(0, dtype=np.int64)
            return cls(centers, radii, 1.0, (0.0, 0.0), (1, 1), empty, np.zeros(2, np.int64),
                       empty)
        cell = max(MIN_CELL_M, CELL_PER_RADIUS * float(np.median(radii)))
        lo, hi = centers.min(axis=0), centers.max(axis=0)
        span = np.maximum(hi - lo, cell)
        cell = max(cell, math.sqrt(float(span[0] * span[1]) / (CELLS_PER_TREE * count)))
        nx, ny = (int(v) for v in np.floor(span / cell) + 1)
        small = radii <= cell
        filed = np.flatnonzero(small)
        ix = np.clip(((centers[filed, 0] - lo[0]) // cell).astype(np.int64), 0, nx - 1)
        iy = np.clip(((centers[filed, 1] - lo[1]) // cell).astype(np.int64), 0, ny - 1)
        keys = iy * nx + ix
        sort = np.argsort(keys, kind="stable")
        starts = np.searchsorted(keys[sort], np.arange(nx * ny + 1))
        for array in (centers, radii):
            array.setflags(write=False)
        return cls(centers, radii, float(cell), (float(lo[0]), float(lo[1])), (nx, ny),
                   filed[sort], starts, np.flatnonzero(~small))

    def candidates(self, position, radius: float) -> np.ndarray:
        """Tree indices that include every tree whose disc comes within ``radius``."""
        if not len(self.radii):
            return np.zeros(0, dtype=np.int64)
        nx, ny = self.shape
        reach = radius + self.cell  # a filed tree's centre is within radius + its radius
        x, y = float(position[0]) - self.origin[0], float(position[1]) - self.origin[1]
        if not math.isfinite(reach) or 2.0 * reach > self.cell * (nx + ny):
            return np.arange(len(self.radii))
        ix0, ix1 = max(0, int((x - reach) // self.cell)), min(nx - 1, int((x + reach) // self.cell))
        iy0, iy1 = max(0, int((y - reach) // self.cell)), min(ny - 1, int((y + reach) // self.cell))
        if ix0 > ix1 or iy0 > iy1:
            return self.big
        rows = np.arange(iy0, iy1 + 1) * nx
        inside = self.order[_ranges(self.starts[rows + ix0], self.starts[rows + ix1 + 1])]
        return np.concatenate([inside, self.big]) if len(self.big) else inside

    def within(self, position, radius: float) -> np.ndarray:
        """Sorted indices of the trees whose bounding disc comes within ``radius`` of
        ``position``: ``|c - p| - r <= radius``."""
        index = self.candidates(position, radius)
        if not len(index):
            return index
        gap = np.hypot(self.centers[index, 0] - position[0],
                       self.centers[index, 1] - position[1]) - self.radii[index]
        return np.sort(index[gap <= radius])

    def nearest_bound(self, position) -> float:
        """An upper bound on the distance from ``position`` to the nearest tree (the
        farthest point of the nearest bounding disc found); ``inf`` for no trees.
        Searches rings of doubling radius, so it stays local in a large forest."""
        if not len(self.radii):
            return math.inf
        radius = self.cell
        while True:
            index = self.within(position, radius)
            if len(index):
                far = np.hypot(self.centers[index, 0] - position[0],
                               self.centers[index, 1] - position[1]) + self.radii[index]
                return float(far.min())
            if not math.isfinite(radius):
                return math.inf
            radius = 2.0 * radius if radius < 1e12 else math.inf
