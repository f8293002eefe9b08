"""Exact nearest-neighbour queries on hashed uniform grids.

The planner's clouds are small (about 2 000 points after downsampling) and its queries are
local (a few voxels), so a hashed grid answers them quickly, and it costs nothing to
import: ``scipy.spatial`` takes about 0.2 s to import, four times the ``plan()`` it would
serve. :class:`PointIndex` answers the two questions the planner asks (the k nearest
points, optionally within a radius; all points within a radius) with the conventions of
``scipy.spatial.cKDTree``: a missing neighbour has distance ``inf`` and index ``n``.

Every answer is exact. A query looks at the points in the 3^D grid cells around its own;
no point outside them is nearer than one cell edge, so a query whose k-th candidate is
nearer than that is settled, and the others look again in larger neighbourhoods, then by
brute force over all points. A bounded query uses cells as large as its bound (it is then
always settled); an unbounded k-NN query cells about as large as the k-th neighbour's
distance, estimated on a few points. Grids are built in NumPy on first use and kept.

The search itself runs in C (``quickgrasp/_native.c``, as fast as SciPy's k-d tree on
these clouds) when the package was built with a compiler, else in NumPy (vectorised over
the queries, several times slower per call). Both compute every squared distance the same
way and order equal distances by point number, so they give the same bits; a k-d tree
can order exact ties differently.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from quickgrasp.columns import bounds, run_positions
from quickgrasp.native import NATIVE

__all__ = ["PointIndex", "knn_in_runs"]

#: Queries times points up to which brute force beats any grid.
SMALL = 1 << 17
#: Largest distance matrix the brute-force path computes at once (elements).
CHUNK = 1 << 19
#: Points sampled to estimate the k-th neighbour's distance of an unbounded query.
PROBES = 32
#: The cell of an unbounded k-NN query: this quantile of the probes' k-th neighbour
#: distances. Smaller cells mean fewer candidates, and more queries that look again.
KNN_QUANTILE = 0.9
#: Rows of a k-NN answer :meth:`PointIndex.note_neighbour_distances` takes its quantiles from (about).
QUANTILE_ROWS = 500
#: Times an unsettled query looks again, in cells twice as large each time, before brute force.
RETRIES = 2
#: Grids of up to this many cells look their cells up in a table, larger ones by bisection.
DENSE_CELLS = 1 << 20
#: Queries times points up to which the compiled k-NN skips the grid (building it costs more).
NATIVE_SMALL = 1 << 15
#: Cells around its own that a compiled k-NN query looks at before brute force.
NATIVE_RINGS = 3
#: Most grids kept per index (one per distinct query radius; the planner asks a handful).
MAX_GRIDS = 16


@dataclass(frozen=True)
class _Grid:
    cell: float
    shape: np.ndarray  # (D,) cells per axis
    strides: np.ndarray  # (D,) linear cell number per unit step
    order: np.ndarray  # (N + 1,) point numbers sorted by cell, then n (the sentinel)
    coords: np.ndarray  # (D, N + 1) the points' coordinates in that order, then inf
    sorted_key: np.ndarray  # (N,) their cell numbers
    starts: np.ndarray | None  # (cells + 1,) first sorted position of each cell, if few cells
    steps: np.ndarray  # (3^D, D) the neighbourhood of a cell

    def ranges(self, key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First sorted position and point count of each cell number."""
        if self.starts is not None:
            start = self.starts[key]
            return start, self.starts[key + 1] - start
        start = np.searchsorted(self.sorted_key, key, side="left")
        return start, np.searchsorted(self.sorted_key, key, side="right") - start


class PointIndex:
    """Points of any dimension, for exact k-nearest and radius queries.

    Args:
        points: (N, D) finite coordinates (copied as float64).
    """

    def __init__(self, points: npt.ArrayLike) -> None:
        data = np.array(points, dtype=np.float64, ndmin=2)
        if data.ndim != 2 or data.shape[1] < 1:
            raise ValueError(f"points must be (N, D), got shape {data.shape}")
        if not np.all(np.isfinite(data)):
            raise ValueError("points must be finite")
        self.data = data
        self.n, self.dim = data.shape
        lo, hi = bounds(data) if self.n else (np.zeros(self.dim), np.zeros(self.dim))
        self._lo: np.ndarray = lo
        self._extent: np.ndarray = hi - lo
        self._grids: dict[float, _Grid] = {}
        self._knn_cell: dict[int, float] = {}

    def __len__(self) -> int:
        return self.n

    # -- grids -------------------------------------------------------------------------
    def _grid(self, cell: float) -> _Grid:
        # At most 2^16 cells per axis: cell numbers fit an int64, and a bound far below the
        # spacing does not make a grid of empty cells any finer.
        cell = max(float(cell), float(self._extent.max(initial=0.0)) / 2**16, 1e-12)
        grid = self._grids.get(cell)
        if grid is None:
            if len(self._grids) >= MAX_GRIDS:
                self._grids.clear()
            shape = np.floor(self._extent / cell).astype(np.int64) + 1
            strides = np.cumprod(np.r_[shape[1:], 1][::-1])[::-1].astype(np.int64)
            key = np.floor((self.data - self._lo) / cell).astype(np.int64) @ strides
            order = np.argsort(key, kind="stable")
            cells = int(np.prod(shape))
            starts = None
            if cells <= DENSE_CELLS:
                starts = np.zeros(cells + 1, dtype=np.int64)
                np.cumsum(np.bincount(key, minlength=cells), out=starts[1:])
            coords = np.full((self.dim, self.n + 1), np.inf)
            coords[:, : self.n] = self.data[order].T
            steps = np.array(list(itertools.product((-1, 0, 1), repeat=self.dim)), dtype=np.int64)
            grid = _Grid(cell, shape, strides, np.r_[order, self.n], coords, key[order], starts, steps)
            self._grids[cell] = grid
        return grid

    def _candidates(self, grid: _Grid, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For each query, the points in the cells around its own, padded with the sentinel.

        Returns:
            (M, L) point numbers (``n`` = padding) and their squared distances (``inf``).
        """
        with np.errstate(invalid="ignore"):
            rel = np.nan_to_num((q - self._lo) / grid.cell, nan=-1e9, posinf=1e9, neginf=-1e9)
        # Far queries land two cells off the grid: none of their neighbours is on it.
        cells = np.clip(np.floor(rel), -2, grid.shape + 1).astype(np.int64)
        # Queries in the same cell share their candidates: gather them once per cell.
        own = (cells + 2) @ np.cumprod(np.r_[grid.shape[1:] + 4, 1][::-1])[::-1]
        _, first, inverse = np.unique(own, return_index=True, return_inverse=True)
        around = cells[first][:, None, :] + grid.steps[None, :, :]  # (U, S, D)
        inside = np.all((around >= 0) & (around < grid.shape), axis=2).ravel()
        start, count = grid.ranges(around.reshape(-1, self.dim)[inside] @ grid.strides)
        nz = count > 0
        start, count = start[nz], count[nz]
        owner = np.repeat(np.arange(len(first)), len(grid.steps))[inside][nz]
        per_cell = np.bincount(owner, weights=count, minlength=len(first)).astype(np.int64)
        total = int(per_cell.sum())
        width = max(1, int(per_cell.max(initial=0)))
        pos = run_positions(start, count)
        col = np.arange(total) - np.repeat(np.cumsum(per_cell) - per_cell, per_cell)
        table = np.full((len(first), width), self.n, dtype=np.int64)
        table[np.repeat(np.arange(len(first)), per_cell), col] = pos
        slots = table[inverse.ravel()]  # (M, L) sorted positions
        d2 = np.zeros(slots.shape)
        for axis in range(self.dim):
            d2 += (grid.coords[axis][slots] - q[:, axis, None]) ** 2
        return grid.order[slots], d2

    def _native_grid(self, g: _Grid) -> tuple[Any, ...]:
        return (g.coords, g.order, self._lo, g.cell, g.shape, g.strides, g.starts, g.sorted_key, self.dim, self.n)

    def _brute_d2(self, q: np.ndarray) -> np.ndarray:
        """(M, N) squared distances, coordinate by coordinate (exact to rounding)."""
        d2 = np.zeros((len(q), self.n))
        for axis in range(self.dim):
            d2 += (q[:, axis, None] - self.data[None, :, axis]) ** 2
        return d2

    def _brute(self, q: np.ndarray, k: int, bound: float) -> tuple[np.ndarray, np.ndarray]:
        """k nearest by brute force over all points."""
        d2 = self._brute_d2(q)
        return self._top_k(d2, np.broadcast_to(np.arange(self.n), d2.shape), k, bound)

    def _cell_for_knn(self, k: int) -> float:
        """About the k-th neighbour's distance, from a few spread points."""
        cell = self._knn_cell.get(k)
        if cell is None:
            probes = self.data[np.linspace(0, self.n - 1, min(PROBES, self.n)).astype(np.int64)]
            kk = min(k, self.n - 1)  # the k-th other point: the probes are points themselves
            if NATIVE is not None:  # the same distances, without the (probes, n) matrix
                dist = np.empty((len(probes), kk + 1))
                index = np.empty((len(probes), kk + 1), dtype=np.int64)
                NATIVE.knn_brute(self.data, self.dim, self.n, np.ascontiguousarray(probes), kk + 1, np.inf, dist, index)
                d2 = dist[:, kk] ** 2
            else:
                d2 = np.partition(self._brute_d2(probes), kk, axis=1)[:, kk]
            self._knn_cell[k] = cell = max(float(np.sqrt(np.quantile(d2, KNN_QUANTILE))), 1e-12)
        return cell

    def expect_knn_distance(self, k: int, distance: float) -> None:
        """The caller's estimate of how far the k-th neighbour typically lies (e.g. from the
        spacing of a voxel grid): unbounded k-NN queries size their grid cells by it instead of
        probing a few points. It changes how fast a query is, never its answer."""
        if k >= 1 and np.isfinite(distance) and distance > 0:
            self._knn_cell.setdefault(int(k), float(distance))

    def note_neighbour_distances(self, dist: np.ndarray) -> None:
        """Record how far the k-th neighbour typically lies, for every k the table holds, from
        every point's own distances (an (N, K) k-NN answer over these points, each point first):
        unbounded k-NN queries size their grid cells by it instead of probing a few points. It
        changes how fast a query is, never its answer."""
        dist = np.asarray(dist, dtype=np.float64)
        if dist.ndim != 2 or len(dist) != self.n or dist.shape[1] < 2 or not np.all(np.isfinite(dist)):
            return
        # A quantile of every few points (about QUANTILE_ROWS of them) sizes a cell as well as all.
        rows = dist[:: max(1, len(dist) // QUANTILE_ROWS), 1:]
        for k, d in enumerate(np.quantile(rows, KNN_QUANTILE, axis=0).tolist(), start=1):
            self._knn_cell.setdefault(k, max(float(d), 1e-12))

    def _query_cell(self, k: int, bound: float) -> float:
        """The grid cell of a k-NN query: its bound, or about the distance of the k-th
        neighbour. Unbounded queries need not be points of the cloud: cells of at least the
        8th neighbour's distance settle a query a little off the surface at once."""
        return bound if bound < np.inf else self._cell_for_knn(max(k, 8))

    # -- queries -----------------------------------------------------------------------
    def query(
        self, x: npt.ArrayLike, k: int = 1, distance_upper_bound: float = np.inf
    ) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` nearest points of each query, nearest first, nearer than the bound.

        Args:
            x: (D,) or (M, D) query points.
            k: neighbours per query.
            distance_upper_bound: only points nearer than this count.

        Returns:
            ``(dist, index)``, each (M,) for ``k == 1`` and (M, k) otherwise (no M axis for
            a single query). Missing neighbours have distance ``inf`` and index ``n``.
        """
        q = np.asarray(x, dtype=np.float64)
        single = q.ndim == 1
        q = q.reshape(-1, self.dim)
        k = int(k)
        if k < 1:
            raise ValueError(f"k must be at least 1, got {k}")
        bound = float(distance_upper_bound)
        m = len(q)
        dist = np.full((m, k), np.inf)
        index = np.full((m, k), self.n, dtype=np.int64)
        if m and self.n and NATIVE is not None and m * self.n <= NATIVE_SMALL:
            NATIVE.knn_brute(self.data, self.dim, self.n, np.ascontiguousarray(q), k, bound, dist, index)
        elif m and self.n and NATIVE is not None:
            g = self._grid(self._query_cell(k, bound))
            NATIVE.knn(*self._native_grid(g), np.ascontiguousarray(q), k, bound, NATIVE_RINGS, dist, index)
        elif m and self.n:
            todo = np.arange(m)
            if m * self.n > SMALL:
                cell = self._query_cell(k, bound)
                for _ in range(RETRIES + 1):
                    grid = self._grid(cell)
                    names, d2 = self._candidates(grid, q[todo])
                    dist[todo], index[todo] = self._top_k(d2, names, k, bound)
                    # Unsettled: fewer than k found nearer than a cell edge (and the bound),
                    # so a point outside the cells looked at may be nearer.
                    todo = todo[np.minimum(dist[todo, -1], bound) > grid.cell]
                    if len(todo) == 0 or bound <= grid.cell:
                        break
                    cell = 2.0 * grid.cell
            for chunk in np.array_split(todo, max(1, -(-len(todo) * self.n // CHUNK))) if len(todo) else ():
                dist[chunk], index[chunk] = self._brute(q[chunk], k, bound)
        if k == 1:
            dist, index = dist[:, 0], index[:, 0]
        if single:
            return dist[0], index[0]
        return dist, index

    def _top_k(self, d2: np.ndarray, names: np.ndarray, k: int, bound: float) -> tuple[np.ndarray, np.ndarray]:
        """The k smallest squared distances of each row and their point numbers.

        Returns:
            (M, k) distances (nearest first; equal distances by point number) and point
            numbers, ``inf`` and ``n`` where a row has fewer than k nearer than the bound.
        """
        m, width = d2.shape
        if width > k:
            part = np.argpartition(d2, k - 1, axis=1)
            kth = np.take_along_axis(d2, part[:, k - 1 : k], axis=1)
            # The partition leaves equal values at the k-th place in any order: rows with
            # more than one are sorted whole, so that point numbers break the tie.
            tied = np.flatnonzero(np.count_nonzero(d2 <= kth, axis=1) > k)
            part = part[:, :k]
            if len(tied):
                full = np.lexsort((names[tied], d2[tied]), axis=1)[:, :k]
                part[tied] = full
            d2 = np.take_along_axis(d2, part, axis=1)
            names = np.take_along_axis(names, part, axis=1)
        order = np.lexsort((names, d2), axis=1)
        d2 = np.take_along_axis(d2, order, axis=1)
        names = np.take_along_axis(names, order, axis=1)
        found = d2 < bound * bound
        dist = np.full((m, k), np.inf)
        index = np.full((m, k), self.n, dtype=np.int64)
        w = d2.shape[1]
        dist[:, :w] = np.where(found, np.sqrt(d2), np.inf)
        index[:, :w] = np.where(found, names, self.n)
        return dist, index

    def query_ball_point(self, x: npt.ArrayLike, r: float) -> list[int]:
        """Numbers of all points within distance ``r`` (inclusive) of the (D,) point ``x``, ascending."""
        return self.query_ball_points(np.asarray(x, dtype=np.float64).reshape(1, self.dim), r)[0]

    def query_ball_flat(self, x: npt.ArrayLike, r: float) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`query_ball_points` as arrays: (M,) int64 counts and the (sum of counts,) int64
        point numbers, query after query, each query's ascending."""
        q = np.asarray(x, dtype=np.float64).reshape(-1, self.dim)
        r = float(r)
        if len(q) and self.n and r >= 0 and NATIVE is not None:
            args = self._native_grid(self._grid(r))
            qc = np.ascontiguousarray(q)
            counts = np.zeros(len(q), dtype=np.int64)
            NATIVE.ball(*args, qc, r, counts, None)
            flat = np.empty(int(counts.sum()), dtype=np.int64)
            NATIVE.ball(*args, qc, r, counts, flat)
            return counts, flat
        groups = self.query_ball_points(q, r)
        counts = np.fromiter((len(g) for g in groups), dtype=np.int64, count=len(groups))
        return counts, np.fromiter((i for g in groups for i in g), dtype=np.int64, count=int(counts.sum()))

    def query_ball_points(self, x: npt.ArrayLike, r: float) -> list[list[int]]:
        """Numbers of all points within distance ``r`` (inclusive) of each (M, D) query, ascending."""
        q = np.asarray(x, dtype=np.float64).reshape(-1, self.dim)
        r = float(r)
        m = len(q)
        out: list[list[int]] = [[] for _ in range(m)]
        if m and self.n and r >= 0 and NATIVE is not None:
            counts, flat = self.query_ball_flat(q, r)
            members = flat.tolist()
            cuts = np.r_[0, np.cumsum(counts)].tolist()
            out = [members[cuts[i] : cuts[i + 1]] for i in range(m)]
        elif m and self.n and r >= 0:
            if m * self.n <= SMALL:
                out = [np.flatnonzero(row).tolist() for row in self._brute_d2(q) <= r * r]
            else:
                names, d2 = self._candidates(self._grid(r), q)
                names = np.sort(np.where(d2 <= r * r, names, self.n), axis=1)
                count = (names < self.n).sum(axis=1).tolist()
                out = [row[: count[i]] for i, row in enumerate(names.tolist())]
        return out


def knn_in_runs(
    points: np.ndarray, members: np.ndarray, starts: np.ndarray, groups: np.ndarray, queries: np.ndarray, k: int
) -> tuple[np.ndarray, np.ndarray]:
    """The k nearest of each query among the points of its own groups (e.g. the input points
    averaged into a cloud point's nearest cloud points): group ``g`` holds the point numbers
    ``members[starts[g]:starts[g + 1]]``. Exact within the groups, with the grid search's
    arithmetic (squared distances summed axis by axis from zero, ties by point number), in C
    when the package was built with a compiler, else in NumPy: the same bits.

    Args:
        points: (R, 3) float64; members: (M,) int64 point numbers grouped in runs; starts:
            (N + 1,) int64 where each group's run starts; groups: (Q, W) int64 distinct group
            numbers per query (-1: none); queries: (Q, 3) float64; k: neighbours per query.

    Returns:
        (Q, k) int64 point numbers, nearest first (``R`` where fewer than k), and (Q,) int64
        how many were found.
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    members = np.ascontiguousarray(members, dtype=np.int64)
    starts = np.ascontiguousarray(starts, dtype=np.int64)
    groups = np.ascontiguousarray(groups, dtype=np.int64).reshape(len(queries), -1)
    queries = np.ascontiguousarray(queries, dtype=np.float64).reshape(-1, 3)
    q, r = len(queries), len(points)
    index = np.full((q, k), r, dtype=np.int64)
    count = np.zeros(q, dtype=np.int64)
    if NATIVE is not None:
        NATIVE.knn_in_runs(points, members, starts, groups, queries, int(k), index, count)
        return index, count
    valid = groups >= 0
    g = np.where(valid, groups, 0)
    length = np.where(valid, starts[g + 1] - starts[g], 0).ravel()
    cand = members[run_positions(starts[g], length)]
    total = len(cand)
    row = np.repeat(np.repeat(np.arange(q), groups.shape[1]), length)
    d2 = np.zeros(total)
    for axis in range(3):
        d2 += (points[cand, axis] - queries[row, axis]) ** 2
    order = np.lexsort((cand, d2, row))
    row, cand = row[order], cand[order]
    rank = np.arange(total) - np.searchsorted(row, row, side="left")
    take = rank < k
    index[row[take], rank[take]] = cand[take]
    count[:] = np.bincount(row[take], minlength=q)
    return index, count
