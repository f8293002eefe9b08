"""Types of the compiled kernels (quickgrasp/_native.c); callers: quickgrasp.spatial, quickgrasp.nnls,
quickgrasp.graph, quickgrasp.cloud, quickgrasp.segment, quickgrasp.voxel, quickgrasp.planner, quickgrasp.pose."""

import numpy as np

def knn(
    coords: np.ndarray,
    order: np.ndarray,
    lo: np.ndarray,
    cell: float,
    shape: np.ndarray,
    strides: np.ndarray,
    starts: np.ndarray | None,
    sorted_key: np.ndarray,
    dim: int,
    n: int,
    queries: np.ndarray,
    k: int,
    bound: float,
    max_rings: int,
    dist_out: np.ndarray,
    index_out: np.ndarray,
) -> None: ...
def knn_brute(
    points: np.ndarray,
    dim: int,
    n: int,
    queries: np.ndarray,
    k: int,
    bound: float,
    dist_out: np.ndarray,
    index_out: np.ndarray,
) -> None: ...
def ball(
    coords: np.ndarray,
    order: np.ndarray,
    lo: np.ndarray,
    cell: float,
    shape: np.ndarray,
    strides: np.ndarray,
    starts: np.ndarray | None,
    sorted_key: np.ndarray,
    dim: int,
    n: int,
    queries: np.ndarray,
    r: float,
    counts_out: np.ndarray,
    flat_out: np.ndarray | None,
) -> None: ...
def nnls(a: np.ndarray, b: np.ndarray, x_out: np.ndarray, count: int, m: int, n: int) -> None: ...
def spanning_signs(
    n: int,
    u: np.ndarray,
    v: np.ndarray,
    sign: np.ndarray,
    order: np.ndarray,
    root_out: np.ndarray,
    parity_out: np.ndarray,
    tree_out: np.ndarray,
) -> int: ...
def local_pca(
    points: np.ndarray, neighbors: np.ndarray, k: int, normals_out: np.ndarray, curvature_out: np.ndarray
) -> None: ...
def knn_in_runs(
    points: np.ndarray,
    members: np.ndarray,
    starts: np.ndarray,
    groups: np.ndarray,
    queries: np.ndarray,
    k: int,
    index_out: np.ndarray,
    count_out: np.ndarray,
) -> None: ...
def grow_regions(
    points: np.ndarray,
    normals: np.ndarray,
    indptr: np.ndarray,
    indices: np.ndarray,
    grows: np.ndarray,
    order: np.ndarray,
    tol: float,
    region_out: np.ndarray,
) -> int: ...
def first_free(
    points: np.ndarray,
    starts: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    frames: np.ndarray,
    shifts: np.ndarray,
    feasible: np.ndarray,
) -> int: ...
def outside_of(empty: np.ndarray, outside_out: np.ndarray, nx: int, ny: int, nz: int) -> int: ...
def slab_members(
    points: np.ndarray,
    index: np.ndarray,
    use_index: bool,
    origin: np.ndarray,
    x: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    back: float,
    slack: float,
    members_out: np.ndarray,
    starts_out: np.ndarray,
) -> int: ...
def face_weights(
    points: np.ndarray,
    normals: np.ndarray,
    queries: np.ndarray,
    counts: np.ndarray,
    members: np.ndarray,
    directions: np.ndarray,
    cos_cone: float,
    limits: np.ndarray,
    sigma2: np.ndarray,
    bad_out: np.ndarray,
    total_out: np.ndarray,
) -> None: ...
