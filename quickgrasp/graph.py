"""Minimum spanning forests with signs carried along the tree, in NumPy.

Normal orientation (Hoppe et al. 1992) walks a minimum spanning tree of the k-NN graph and
flips each normal to agree with its parent's. That walk is a product of edge signs along
the tree path to the root, which Borůvka's algorithm can carry while it merges
components: each round every component takes its cheapest outgoing edge, the chosen edges
link components into trees of pointers, and pointer jumping both finds each new root and
multiplies the signs on the way. ``log2(n)`` vectorised rounds, no per-node Python loop
and no SciPy (``scipy.sparse.csgraph`` costs 0.15 s to import). Built with the compiled
kernels, Kruskal's algorithm with a union-find that keeps signs does the same in C (the
same forest: the ranks are unique; roots may be other nodes of the same trees).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from quickgrasp.native import NATIVE

__all__ = ["spanning_signs"]


def spanning_signs(
    n: int, u: npt.ArrayLike, v: npt.ArrayLike, weight: npt.ArrayLike, sign: npt.ArrayLike
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum spanning forest of an undirected graph, and each node's sign relative to
    its tree's root.

    Edges are ranked by weight (equal weights in the order a deterministic sort leaves
    them), so the forest is unique for its ranks and the same edges always give the same
    answer.

    Args:
        n: number of nodes.
        u, v: (E,) endpoints of each edge (an edge may be listed twice, either way round).
        weight: (E,) edge weights.
        sign: (E,) +1 or -1 per edge.

    Returns:
        ``(root, parity, tree)``: (n,) the root node of each node's tree (nodes with equal
        root are connected); (n,) int8, the product of the edge signs on the tree path from
        the node to its root (+1 at roots); (n - trees,) the numbers of the forest's edges,
        ascending.
    """
    u = np.ascontiguousarray(u, dtype=np.int64)
    v = np.ascontiguousarray(v, dtype=np.int64)
    weight = np.asarray(weight, dtype=np.float64)
    sign = np.where(np.asarray(sign) < 0, -1, 1).astype(np.int8)
    if not (u.shape == v.shape == weight.shape == sign.shape) or u.ndim != 1:
        raise ValueError("u, v, weight and sign must be equal-length 1-D arrays")
    if len(u) and (min(u.min(), v.min()) < 0 or max(u.max(), v.max()) >= n):
        raise ValueError(f"edge endpoints must be node numbers in [0, {n})")
    # Edges by rank: unique ranks make the forest unique and break no ties by chance.
    by_rank = np.argsort(weight)
    if NATIVE is not None:  # Kruskal with a signed union-find, compiled: the same forest
        root = np.empty(n, dtype=np.int64)
        parity = np.empty(n, dtype=np.int8)
        tree = np.empty(len(u), dtype=np.int64)
        count = NATIVE.spanning_signs(n, u, v, sign, by_rank, root, parity, tree)
        return root, parity, np.sort(tree[:count])
    eu, ev, es = u[by_rank], v[by_rank], sign[by_rank]
    rank = np.arange(len(u))
    root = np.arange(n)
    parity = np.ones(n, dtype=np.int8)
    chosen: list[np.ndarray] = []
    none = len(u)
    while True:
        ru, rv = root[eu], root[ev]
        live = ru != rv
        if not live.any():
            break
        eu, ev, es, rank, ru, rv = eu[live], ev[live], es[live], rank[live], ru[live], rv[live]
        # Each component's cheapest edge to another component.
        best = np.full(n, none)
        np.minimum.at(best, ru, rank)
        np.minimum.at(best, rv, rank)
        comps = np.flatnonzero(best < none)
        at = np.searchsorted(rank, best[comps])  # rank is ascending: position of that edge
        a, b = eu[at], ev[at]
        other = np.where(root[a] == comps, root[b], root[a])
        ptr = np.arange(n)
        acc = np.ones(n, dtype=np.int8)
        ptr[comps] = other
        # The sign of this root relative to the other's: root -> a, the edge, b -> root.
        acc[comps] = parity[a] * parity[b] * es[at]
        # Two components that chose each other chose the same edge (ranks are unique): the
        # smaller becomes the root of the pair.
        mutual = (ptr[other] == comps) & (comps < other)
        ptr[comps[mutual]] = comps[mutual]
        acc[comps[mutual]] = 1
        chosen.append(by_rank[rank[at[~mutual]]])
        while True:
            nxt = ptr[ptr]
            if np.array_equal(nxt, ptr):
                break
            acc = acc * acc[ptr]
            ptr = nxt
        parity = parity * acc[root]
        root = ptr[root]
    tree = np.sort(np.concatenate(chosen)) if chosen else np.empty(0, dtype=np.int64)
    return root, parity, tree
