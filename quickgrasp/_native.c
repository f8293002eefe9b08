/* Compiled kernels of the planner: the grid search of quickgrasp.spatial.PointIndex, the
 * non-negative least squares of quickgrasp.nnls, the spanning forest of quickgrasp.graph,
 * the local PCA of quickgrasp.cloud (quickgrasp.sym3), the nearest input points of
 * quickgrasp.spatial.knn_in_runs, the region growing of quickgrasp.segment, the hole filling of
 * quickgrasp.voxel, the predicted loss's sums of quickgrasp.planner and the gripper's candidate
 * points and collision test of quickgrasp.pose. Each has a NumPy (or plain Python) twin, used when
 * this module is not built.
 *
 * Grid search.
 * The Python side builds the grid (points sorted by cell, a table of where each cell
 * starts) and owns every policy; these loops only visit cells and keep the nearest.
 * The arithmetic is the NumPy path's, step for step: squared distances summed axis by
 * axis from zero, ties ordered by point number, "within the bound" meaning d^2 < bound^2
 * for k-NN and d^2 <= r^2 for radius queries. Compiled with -ffp-contract=off, so both
 * paths give the same bits.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define MAX_DIM 3
/* Region growing, as quickgrasp.segment's constants of the same names. */
#define FIRST_FIT 4
#define REFIT_GROWTH 1.25
#define JACOBI_SWEEPS 32
#define JACOBI_TOL 1e-32

typedef struct {
    int dim;
    int64_t n;             /* points */
    const double *coords;  /* (dim, n + 1) sorted by cell; column n is the sentinel */
    const int64_t *order;  /* (n + 1) point number of each sorted position */
    const double *lo;      /* (dim) grid origin */
    double cell;
    const int64_t *shape;   /* (dim) cells per axis */
    const int64_t *strides; /* (dim) linear cell number per unit step */
    const int64_t *starts;  /* (cells + 1) or NULL */
    const int64_t *sorted_key; /* (n) */
} Grid;

typedef struct {
    Py_buffer view;
    int held;
} Buf;

static void release(Buf *b) {
    if (b->held) {
        PyBuffer_Release(&b->view);
        b->held = 0;
    }
}

/* A C-contiguous buffer of `count` items of `itemsize` bytes (count < 0: any). */
static int get(PyObject *obj, Buf *b, Py_ssize_t itemsize, Py_ssize_t count, int writable, const char *name) {
    int flags = PyBUF_C_CONTIGUOUS | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, &b->view, flags) < 0) return -1;
    b->held = 1;
    if (b->view.itemsize != itemsize || (count >= 0 && b->view.len != count * itemsize)) {
        PyErr_Format(PyExc_ValueError, "%s: wrong size or item type", name);
        release(b);
        return -1;
    }
    return 0;
}

/* 0 when every one of the n values lies in [lo, hi); else -1 with a ValueError saying `message`. */
static int all_within(const int64_t *v, Py_ssize_t n, int64_t lo, int64_t hi, const char *message) {
    for (Py_ssize_t i = 0; i < n; i++) {
        if (v[i] < lo || v[i] >= hi) {
            PyErr_SetString(PyExc_ValueError, message);
            return -1;
        }
    }
    return 0;
}

/* 0 when runs[0..n] start at 0 or later, never decrease and end by `limit`; else -1 with a
 * ValueError saying `message`. */
static int runs_rise(const int64_t *starts, Py_ssize_t n, int64_t limit, const char *message) {
    for (Py_ssize_t b = 0; b < n; b++) {
        if (starts[b] < 0 || starts[b] > starts[b + 1] || starts[b + 1] > limit) {
            PyErr_SetString(PyExc_ValueError, message);
            return -1;
        }
    }
    return 0;
}

static void cell_range(const Grid *g, int64_t key, int64_t *start, int64_t *count) {
    if (g->starts) {
        *start = g->starts[key];
        *count = g->starts[key + 1] - *start;
        return;
    }
    int64_t lo = 0, hi = g->n; /* first position with sorted_key >= key */
    while (lo < hi) {
        int64_t mid = lo + (hi - lo) / 2;
        if (g->sorted_key[mid] < key) lo = mid + 1; else hi = mid;
    }
    int64_t a = lo;
    hi = g->n;
    while (lo < hi) {
        int64_t mid = lo + (hi - lo) / 2;
        if (g->sorted_key[mid] <= key) lo = mid + 1; else hi = mid;
    }
    *start = a;
    *count = lo - a;
}

#if defined(__GNUC__)
#define HOT_INLINE static inline __attribute__((always_inline))
#else
#define HOT_INLINE static inline
#endif

/* Squared distance of sorted point `pos` from q, summed axis by axis from zero. In 3-D written
 * out ((d0 d0 + d1 d1) + d2 d2: the same bits, as 0 + d0 d0 is d0 d0), inlined: it runs for
 * every candidate of every query. */
HOT_INLINE double sq_dist(const Grid *g, int64_t pos, const double *q) {
    if (g->dim == 3) {
        const double *x = g->coords, *y = x + (g->n + 1), *z = y + (g->n + 1);
        double d0 = x[pos] - q[0], d1 = y[pos] - q[1], d2 = z[pos] - q[2];
        return (d0 * d0 + d1 * d1) + d2 * d2;
    }
    double d2 = 0.0;
    for (int a = 0; a < g->dim; a++) {
        double d = g->coords[a * (g->n + 1) + pos] - q[a];
        d2 += d * d;
    }
    return d2;
}

/* The k nearest so far, nearest first (equal distances: the lower point number first), in
 * bd, bi; *filled of the k slots hold points, the rest (inf, n). Called for every candidate of
 * every query: inlined, so most (farther than the k-th) cost a comparison. */
HOT_INLINE void offer(double *bd, int64_t *bi, int k, int *filled, double d2, int64_t id) {
    int j;
    if (*filled < k) {
        j = (*filled)++;
    } else {
        if (d2 > bd[k - 1] || (d2 == bd[k - 1] && id >= bi[k - 1])) return;
        j = k - 1;
    }
    while (j > 0 && (bd[j - 1] > d2 || (bd[j - 1] == d2 && bi[j - 1] > id))) {
        bd[j] = bd[j - 1];
        bi[j] = bi[j - 1];
        j--;
    }
    bd[j] = d2;
    bi[j] = id;
}

/* The k slots of a query before any point: distance inf, point n (none). */
static void clear_row(double *bd, int64_t *bi, int k, int64_t n) {
    for (int j = 0; j < k; j++) { bd[j] = INFINITY; bi[j] = n; }
}

/* A query's answer: the distances (inf where fewer than k are within the bound) and points. */
static void write_row(const double *bd, const int64_t *bi, int k, double bound2, int64_t n, double *dist,
                      int64_t *index) {
    for (int j = 0; j < k; j++) {
        int found = bd[j] < bound2;
        dist[j] = found ? sqrt(bd[j]) : INFINITY;
        index[j] = found ? bi[j] : n;
    }
}

/* The query's own cell per axis, or 0 when it has no finite cell. */
static int own_cell(const Grid *g, const double *q, int64_t *c) {
    for (int a = 0; a < g->dim; a++) {
        double r = (q[a] - g->lo[a]) / g->cell;
        if (!isfinite(r)) return 0;
        double f = floor(r);
        if (f < -1e15 || f > 1e15) return 0;
        c[a] = (int64_t)f;
    }
    return 1;
}

/* The sorted positions [start, end) of the cells with numbers key_lo..key_hi (consecutive
 * along the last axis, whose stride is 1: their points are consecutive in the sorted order). */
static void run_range(const Grid *g, int64_t key_lo, int64_t key_hi, int64_t *start, int64_t *end) {
    int64_t s, n;
    cell_range(g, key_lo, &s, &n);
    *start = s;
    if (key_hi == key_lo) {
        *end = s + n;
        return;
    }
    cell_range(g, key_hi, &s, &n);
    *end = s + n;
}

/* Visit every point in the cells within `rings` of cell c, a run of cells along the last
 * axis at a time (in the order of the cell numbers); call back on each. */
#define FOR_BLOCK(g, c, rings, BODY)                                                      \
    do {                                                                                  \
        int last_ = (g)->dim - 1;                                                         \
        int64_t z0_ = (c)[last_] - (rings), z1_ = (c)[last_] + (rings);                   \
        if (z0_ < 0) z0_ = 0;                                                             \
        if (z1_ > (g)->shape[last_] - 1) z1_ = (g)->shape[last_] - 1;                     \
        if (z0_ > z1_) break;                                                             \
        int64_t off_[MAX_DIM];                                                            \
        for (int a_ = 0; a_ < last_; a_++) off_[a_] = -(rings);                           \
        for (;;) {                                                                        \
            int64_t key_ = 0;                                                             \
            int skip_ = 0;                                                                \
            for (int a_ = 0; a_ < last_; a_++) {                                          \
                int64_t cur_ = (c)[a_] + off_[a_];                                        \
                if (cur_ < 0 || cur_ >= (g)->shape[a_]) { skip_ = 1; break; }             \
                key_ += cur_ * (g)->strides[a_];                                          \
            }                                                                             \
            if (!skip_) {                                                                 \
                int64_t s_, e_;                                                           \
                run_range((g), key_ + z0_, key_ + z1_, &s_, &e_);                         \
                for (int64_t pos = s_; pos < e_; pos++) { BODY }                          \
            }                                                                             \
            int a_ = last_ - 1;                                                           \
            while (a_ >= 0 && off_[a_] == (rings)) { off_[a_] = -(rings); a_--; }         \
            if (a_ < 0) break;                                                            \
            off_[a_]++;                                                                   \
        }                                                                                 \
    } while (0)

/* A run's box lies at least this many cell edges nearer than computed (cell bounds from lo + i * cell
 * may round differently from the floor((x - lo) / cell) that placed the points): pruning stays exact. */
#define GAP_SLACK 1e-9

/* The k nearest of q with d^2 < bound2 among the cells within `rings` of cell c, kept in bd, bi
 * (offer's order; *filled as there). The runs along the last axis go own run first, then the others; a run whose
 * box is farther than the k-th found so far is skipped (the same answer, fewer points visited). */
static void scan_nearest(const Grid *g, const int64_t *c, int rings, const double *q, double bound2, int k,
                         double *bd, int64_t *bi, int *filled) {
    int last = g->dim - 1;
    int64_t z0 = c[last] - rings, z1 = c[last] + rings;
    if (z0 < 0) z0 = 0;
    if (z1 > g->shape[last] - 1) z1 = g->shape[last] - 1;
    if (z0 > z1) return;
    for (int pass = 0; pass < 2; pass++) {
        int64_t off[MAX_DIM];
        for (int a = 0; a < last; a++) off[a] = pass == 0 ? 0 : -rings;
        for (;;) {
            int center = 1;
            for (int a = 0; a < last; a++) center &= off[a] == 0;
            if (pass == 0 || !center) {
                int64_t key = 0;
                int skip = 0;
                double gap2 = 0.0;
                for (int a = 0; a < last && !skip; a++) {
                    int64_t cur = c[a] + off[a];
                    if (cur < 0 || cur >= g->shape[a]) {
                        skip = 1;
                        break;
                    }
                    key += cur * g->strides[a];
                    double gap = 0.0;
                    if (off[a] < 0) gap = q[a] - (g->lo[a] + (double)(cur + 1) * g->cell);
                    else if (off[a] > 0) gap = (g->lo[a] + (double)cur * g->cell) - q[a];
                    gap -= GAP_SLACK * g->cell;
                    if (gap > 0.0) gap2 += gap * gap;
                }
                if (!skip && gap2 < bound2 && !(gap2 > bd[k - 1])) {
                    int64_t start, end;
                    run_range(g, key + z0, key + z1, &start, &end);
                    for (int64_t pos = start; pos < end; pos++) {
                        double d2 = sq_dist(g, pos, q);
                        if (d2 < bound2) offer(bd, bi, k, filled, d2, g->order[pos]);
                    }
                }
            }
            if (pass == 0) break;
            int a = last - 1;
            while (a >= 0 && off[a] == rings) {
                off[a] = -rings;
                a--;
            }
            if (a < 0) break;
            off[a]++;
        }
    }
}

static int parse_grid(PyObject *const *args, Grid *g, Buf *bufs) {
    /* args: coords, order, lo, cell, shape, strides, starts|None, sorted_key, dim, n */
    g->dim = (int)PyLong_AsLong(args[8]);
    g->n = (int64_t)PyLong_AsLongLong(args[9]);
    if (PyErr_Occurred()) return -1;
    if (g->dim < 1 || g->dim > MAX_DIM || g->n < 0) {
        PyErr_SetString(PyExc_ValueError, "dimension must be 1 to 3");
        return -1;
    }
    g->cell = PyFloat_AsDouble(args[3]);
    if (PyErr_Occurred()) return -1;
    if (get(args[0], &bufs[0], 8, (Py_ssize_t)g->dim * (g->n + 1), 0, "coords") < 0) return -1;
    if (get(args[1], &bufs[1], 8, g->n + 1, 0, "order") < 0) return -1;
    if (get(args[2], &bufs[2], 8, g->dim, 0, "lo") < 0) return -1;
    if (get(args[4], &bufs[3], 8, g->dim, 0, "shape") < 0) return -1;
    if (get(args[5], &bufs[4], 8, g->dim, 0, "strides") < 0) return -1;
    if (get(args[7], &bufs[6], 8, g->n, 0, "sorted_key") < 0) return -1;
    g->coords = bufs[0].view.buf;
    g->order = bufs[1].view.buf;
    g->lo = bufs[2].view.buf;
    g->shape = bufs[3].view.buf;
    g->strides = bufs[4].view.buf;
    g->sorted_key = bufs[6].view.buf;
    g->starts = NULL;
    if (args[6] != Py_None) {
        int64_t cells = 1;
        for (int a = 0; a < g->dim; a++) cells *= g->shape[a];
        if (get(args[6], &bufs[5], 8, cells + 1, 0, "starts") < 0) return -1;
        g->starts = bufs[5].view.buf;
    }
    return 0;
}

/* knn(coords, order, lo, cell, shape, strides, starts, sorted_key, dim, n,
 *     queries (m, dim), k, bound, max_rings, dist_out (m, k), index_out (m, k))
 * Exact k nearest with d^2 < bound^2; rows with fewer keep inf / n. */
static PyObject *knn(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 16) {
        PyErr_SetString(PyExc_TypeError, "knn takes 16 arguments");
        return NULL;
    }
    Grid g;
    Buf bufs[10];
    memset(bufs, 0, sizeof(bufs));
    PyObject *result = NULL;
    double *best_d = NULL;
    int64_t *best_i = NULL;
    if (parse_grid(args, &g, bufs) < 0) goto done;
    int k = (int)PyLong_AsLong(args[11]);
    double bound = PyFloat_AsDouble(args[12]);
    int max_rings = (int)PyLong_AsLong(args[13]);
    if (PyErr_Occurred()) goto done;
    if (k < 1) {
        PyErr_SetString(PyExc_ValueError, "k must be at least 1");
        goto done;
    }
    if (get(args[10], &bufs[7], 8, -1, 0, "queries") < 0) goto done;
    Py_ssize_t m = bufs[7].view.len / (8 * g.dim);
    if (get(args[14], &bufs[8], 8, m * k, 1, "dist_out") < 0) goto done;
    if (get(args[15], &bufs[9], 8, m * k, 1, "index_out") < 0) goto done;
    const double *qs = bufs[7].view.buf;
    double *dist = bufs[8].view.buf;
    int64_t *index = bufs[9].view.buf;
    best_d = malloc(sizeof(double) * k);
    best_i = malloc(sizeof(int64_t) * k);
    if (!best_d || !best_i) {
        PyErr_NoMemory();
        goto done;
    }
    double bound2 = bound * bound;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t row = 0; row < m; row++) {
        const double *q = qs + row * g.dim;
        int64_t c[MAX_DIM];
        int settled = 0, filled = 0;
        clear_row(best_d, best_i, k, g.n);
        if (own_cell(&g, q, c)) {
            for (int rings = 1; rings <= max_rings && !settled; rings++) {
                clear_row(best_d, best_i, k, g.n);
                filled = 0;
                scan_nearest(&g, c, rings, q, bound2, k, best_d, best_i, &filled);
                /* Nothing outside the block is nearer than rings cell edges. */
                double reach = rings * g.cell;
                double kth = best_d[k - 1] < bound2 ? sqrt(best_d[k - 1]) : bound;
                settled = kth <= reach;
            }
        }
        if (!settled) {
            clear_row(best_d, best_i, k, g.n);
            filled = 0;
            for (int64_t pos = 0; pos < g.n; pos++) {
                double d2 = sq_dist(&g, pos, q);
                if (d2 < bound2) offer(best_d, best_i, k, &filled, d2, g.order[pos]);
            }
        }
        write_row(best_d, best_i, k, bound2, g.n, dist + row * k, index + row * k);
    }
    Py_END_ALLOW_THREADS
    result = Py_None;
    Py_INCREF(result);
done:
    free(best_d);
    free(best_i);
    for (int i = 0; i < 10; i++) release(&bufs[i]);
    return result;
}

/* knn_brute(points (n, dim), dim, n, queries (m, dim), k, bound, dist_out (m, k), index_out (m, k))
 * The same answers as knn, without a grid: for few points or few queries. */
static PyObject *knn_brute(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError, "knn_brute takes 8 arguments");
        return NULL;
    }
    Buf bufs[4];
    memset(bufs, 0, sizeof(bufs));
    PyObject *result = NULL;
    double *best_d = NULL;
    int64_t *best_i = NULL;
    int dim = (int)PyLong_AsLong(args[1]);
    int64_t n = (int64_t)PyLong_AsLongLong(args[2]);
    int k = (int)PyLong_AsLong(args[4]);
    double bound = PyFloat_AsDouble(args[5]);
    if (PyErr_Occurred()) goto done;
    if (dim < 1 || dim > MAX_DIM || n < 0 || k < 1) {
        PyErr_SetString(PyExc_ValueError, "knn_brute: dimension 1 to 3, n >= 0, k >= 1");
        goto done;
    }
    if (get(args[0], &bufs[0], 8, n * dim, 0, "points") < 0) goto done;
    if (get(args[3], &bufs[1], 8, -1, 0, "queries") < 0) goto done;
    Py_ssize_t m = bufs[1].view.len / (8 * dim);
    if (get(args[6], &bufs[2], 8, m * k, 1, "dist_out") < 0) goto done;
    if (get(args[7], &bufs[3], 8, m * k, 1, "index_out") < 0) goto done;
    best_d = malloc(sizeof(double) * k);
    best_i = malloc(sizeof(int64_t) * k);
    if (!best_d || !best_i) {
        PyErr_NoMemory();
        goto done;
    }
    const double *pts = bufs[0].view.buf, *qs = bufs[1].view.buf;
    double *dist = bufs[2].view.buf;
    int64_t *index = bufs[3].view.buf;
    double bound2 = bound * bound;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t row = 0; row < m; row++) {
        const double *q = qs + row * dim;
        int filled = 0;
        clear_row(best_d, best_i, k, n);
        for (int64_t i = 0; i < n; i++) {
            double d2 = 0.0;
            for (int a = 0; a < dim; a++) {
                double d = pts[i * dim + a] - q[a];
                d2 += d * d;
            }
            if (d2 < bound2) offer(best_d, best_i, k, &filled, d2, i);
        }
        write_row(best_d, best_i, k, bound2, n, dist + row * k, index + row * k);
    }
    Py_END_ALLOW_THREADS
    result = Py_None;
    Py_INCREF(result);
done:
    free(best_d);
    free(best_i);
    for (int i = 0; i < 4; i++) release(&bufs[i]);
    return result;
}

static int cmp_i64(const void *a, const void *b) {
    int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return (x > y) - (x < y);
}

/* ball(coords, order, lo, cell, shape, strides, starts, sorted_key, dim, n,
 *      queries (m, dim), r, counts_out (m,), flat_out (sum counts,) or None)
 * Points with d^2 <= r^2, the grid's cell being at least r. Without flat_out only the
 * counts are written; with it, each query's points in ascending order. */
static PyObject *ball(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 14) {
        PyErr_SetString(PyExc_TypeError, "ball takes 14 arguments");
        return NULL;
    }
    Grid g;
    Buf bufs[10];
    memset(bufs, 0, sizeof(bufs));
    PyObject *result = NULL;
    if (parse_grid(args, &g, bufs) < 0) goto done;
    double r = PyFloat_AsDouble(args[11]);
    if (PyErr_Occurred()) goto done;
    if (!(g.cell >= r)) {
        PyErr_SetString(PyExc_ValueError, "ball: the grid's cell must be at least the radius");
        goto done;
    }
    if (get(args[10], &bufs[7], 8, -1, 0, "queries") < 0) goto done;
    Py_ssize_t m = bufs[7].view.len / (8 * g.dim);
    if (get(args[12], &bufs[8], 8, m, 1, "counts_out") < 0) goto done;
    int64_t *counts = bufs[8].view.buf;
    int64_t *flat = NULL;
    if (args[13] != Py_None) {
        int64_t total = 0;
        for (Py_ssize_t i = 0; i < m; i++) total += counts[i];
        if (get(args[13], &bufs[9], 8, total, 1, "flat_out") < 0) goto done;
        flat = bufs[9].view.buf;
    }
    const double *qs = bufs[7].view.buf;
    double r2 = r * r;
    Py_BEGIN_ALLOW_THREADS
    int64_t at = 0;
    for (Py_ssize_t row = 0; row < m; row++) {
        const double *q = qs + row * g.dim;
        int64_t c[MAX_DIM];
        int64_t found = 0;
        int64_t first = at;
        if (own_cell(&g, q, c)) {
            FOR_BLOCK(&g, c, 1, {
                if (sq_dist(&g, pos, q) <= r2) {
                    if (flat) flat[at++] = g.order[pos];
                    found++;
                }
            });
        }
        if (flat) qsort(flat + first, (size_t)found, sizeof(int64_t), cmp_i64);
        else counts[row] = found;
    }
    Py_END_ALLOW_THREADS
    result = Py_None;
    Py_INCREF(result);
done:
    for (int i = 0; i < 10; i++) release(&bufs[i]);
    return result;
}


/* ---- Non-negative least squares (Lawson and Hanson 1974, ch. 23) ---------------------
 * Least squares on the passive columns by Householder QR, recomputed per step (m is 6,
 * the passive set a handful). A column that would be dependent on the passive ones, or
 * whose coefficient would not be positive, is passed over for that step, as in the book. */


/* z[0..p) = argmin ||A[:, idx] z - b||; returns 0 if a column is numerically dependent. */
static int passive_lsq(const double *a, int m, int n, const double *b, const int *idx, int p, double *z,
                       double *work) {
    double *q = work;             /* m x p, column-major copy */
    double *y = work + m * p;     /* m */
    for (int c = 0; c < p; c++)
        for (int r = 0; r < m; r++) q[c * m + r] = a[r * n + idx[c]];
    for (int r = 0; r < m; r++) y[r] = b[r];
    for (int c = 0; c < p; c++) {
        double *col = q + c * m;
        double norm = 0.0, scale = 0.0;
        for (int r = 0; r < m; r++) scale = fmax(scale, fabs(col[r]));
        for (int r = c; r < m; r++) norm += col[r] * col[r];
        norm = sqrt(norm);
        if (c >= m || norm <= 1e-12 * (scale > 0 ? scale : 1.0)) return 0;
        double alpha = col[c] > 0 ? -norm : norm;
        double v0 = col[c] - alpha;
        /* v = (v0, col[c+1..m)); H = I - 2 v v^T / (v^T v) */
        double vv = v0 * v0;
        for (int r = c + 1; r < m; r++) vv += col[r] * col[r];
        if (vv > 0) {
            for (int j = c + 1; j < p; j++) {
                double *cj = q + j * m;
                double dot = v0 * cj[c];
                for (int r = c + 1; r < m; r++) dot += col[r] * cj[r];
                double f = 2.0 * dot / vv;
                cj[c] -= f * v0;
                for (int r = c + 1; r < m; r++) cj[r] -= f * col[r];
            }
            double dot = v0 * y[c];
            for (int r = c + 1; r < m; r++) dot += col[r] * y[r];
            double f = 2.0 * dot / vv;
            y[c] -= f * v0;
            for (int r = c + 1; r < m; r++) y[r] -= f * col[r];
        }
        col[c] = alpha;
    }
    for (int c = p - 1; c >= 0; c--) {
        double s = y[c];
        for (int j = c + 1; j < p; j++) s -= q[j * m + c] * z[j];
        z[c] = s / q[c * m + c];
    }
    return 1;
}

/* work: m (m + 1) + m doubles for the QR; ints: 3 n; reals: 2 n. */
static void nnls_one(const double *a, int m, int n, const double *b, double *x, double *work, int *ints,
                     double *reals) {
    int *passive = ints, *banned = ints + n, *idx = ints + 2 * n;
    double *w = reals, *z = reals + n, res[64];
    double amax = 0.0, bmax = 0.0;
    for (int i = 0; i < m * n; i++) amax = fmax(amax, fabs(a[i]));
    for (int r = 0; r < m; r++) bmax = fmax(bmax, fabs(b[r]));
    double tol = 10.0 * 2.220446049250313e-16 * fmax(1.0, amax * fmax(1.0, bmax)) * (m > n ? m : n);
    for (int j = 0; j < n; j++) { x[j] = 0.0; passive[j] = 0; banned[j] = 0; }
    for (int iter = 0; iter < 3 * n; iter++) {
        for (int r = 0; r < m; r++) {
            double s = b[r];
            for (int j = 0; j < n; j++) s -= a[r * n + j] * x[j];
            res[r] = s;
        }
        for (int j = 0; j < n; j++) {
            double s = 0.0;
            for (int r = 0; r < m; r++) s += a[r * n + j] * res[r];
            w[j] = s;
        }
        int added = 0;
        for (;;) { /* the best column that can join */
            int t = -1;
            for (int j = 0; j < n; j++)
                if (!passive[j] && !banned[j] && w[j] > tol && (t < 0 || w[j] > w[t])) t = j;
            if (t < 0) break;
            passive[t] = 1;
            int p = 0;
            for (int j = 0; j < n; j++) if (passive[j]) idx[p++] = j;
            if (p <= m && passive_lsq(a, m, n, b, idx, p, z, work)) {
                int k;
                for (k = 0; k < p && idx[k] != t; k++) {}
                if (z[k] > 0) { added = 1; break; }
            }
            passive[t] = 0;
            banned[t] = 1;
        }
        if (!added) return;
        for (int j = 0; j < n; j++) banned[j] = 0;
        for (;;) { /* z from the last solve; step back while it leaves the orthant */
            int p = 0;
            for (int j = 0; j < n; j++) if (passive[j]) idx[p++] = j;
            int feasible = 1;
            for (int c = 0; c < p; c++) if (z[c] <= 0) { feasible = 0; break; }
            if (feasible) {
                for (int j = 0; j < n; j++) x[j] = 0.0;
                for (int c = 0; c < p; c++) x[idx[c]] = z[c];
                break;
            }
            double alpha = INFINITY;
            for (int c = 0; c < p; c++)
                if (z[c] <= 0) alpha = fmin(alpha, x[idx[c]] / (x[idx[c]] - z[c]));
            for (int c = 0; c < p; c++) {
                int j = idx[c];
                x[j] += alpha * (z[c] - x[j]);
                if (x[j] <= tol || (z[c] <= 0 && alpha >= 1.0)) { x[j] = 0.0; passive[j] = 0; }
            }
            p = 0;
            for (int j = 0; j < n; j++) if (passive[j]) idx[p++] = j;
            if (p == 0) break;
            if (!passive_lsq(a, m, n, b, idx, p, z, work)) break;
        }
    }
}

/* nnls(a (B, m, n), b (B, m), x_out (B, n)) */
static PyObject *nnls(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError, "nnls takes 6 arguments: a, b, x_out, count, m, n");
        return NULL;
    }
    Buf bufs[3];
    memset(bufs, 0, sizeof(bufs));
    PyObject *result = NULL;
    double *work = NULL, *reals = NULL;
    int *ints = NULL;
    Py_ssize_t count = PyLong_AsSsize_t(args[3]);
    int m = (int)PyLong_AsLong(args[4]), n = (int)PyLong_AsLong(args[5]);
    if (PyErr_Occurred()) goto done;
    if (m < 1 || m > 64 || n < 1 || n > 1000000 || count < 0) {
        PyErr_SetString(PyExc_ValueError, "nnls: need 1 <= m <= 64 rows and 1 <= n <= 10^6 columns");
        goto done;
    }
    if (get(args[0], &bufs[0], 8, count * m * n, 0, "a") < 0) goto done;
    if (get(args[1], &bufs[1], 8, count * m, 0, "b") < 0) goto done;
    if (get(args[2], &bufs[2], 8, count * n, 1, "x_out") < 0) goto done;
    work = malloc(sizeof(double) * (size_t)(m * (m + 1) + m));
    ints = malloc(sizeof(int) * 3 * (size_t)n);
    reals = malloc(sizeof(double) * 2 * (size_t)n);
    if (!work || !ints || !reals) { PyErr_NoMemory(); goto done; }
    const double *a = bufs[0].view.buf, *b = bufs[1].view.buf;
    double *x = bufs[2].view.buf;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t i = 0; i < count; i++) nnls_one(a + i * m * n, m, n, b + i * m, x + i * n, work, ints, reals);
    Py_END_ALLOW_THREADS
    result = Py_None;
    Py_INCREF(result);
done:
    free(work);
    free(ints);
    free(reals);
    for (int i = 0; i < 3; i++) release(&bufs[i]);
    return result;
}

/* ---- Spanning forest with signs (quickgrasp.graph.spanning_signs) ---------------------
 * Kruskal over edges in rank order, with a union-find that also keeps each node's sign
 * relative to its parent: the product of edge signs along a tree path, as Boruvka's pointer
 * jumping gives it in the NumPy twin. Unique ranks make the forest unique, so both agree. */

static int64_t uf_find(int64_t *parent, int8_t *par, int64_t x, int8_t *sign_out) {
    int8_t s = 1;
    int64_t r = x;
    while (parent[r] != r) { s *= par[r]; r = parent[r]; }
    /* Path compression, keeping each node's sign relative to the root. */
    int8_t acc = s;
    while (parent[x] != r && parent[x] != x) {
        int64_t next = parent[x];
        int8_t px = par[x];
        parent[x] = r;
        par[x] = acc;
        acc *= px; /* the sign of next relative to the root */
        x = next;
    }
    *sign_out = s;
    return r;
}

/* spanning_signs(n, u (E,), v (E,), sign (E,) int8, order (E,) int64, root_out (n,), parity_out (n,) int8,
 *                tree_out (E,)) -> number of tree edges (written first in tree_out, in rank order) */
static PyObject *spanning_signs(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError, "spanning_signs takes 8 arguments");
        return NULL;
    }
    Buf bufs[7];
    memset(bufs, 0, sizeof(bufs));
    PyObject *result = NULL;
    int64_t *parent = NULL, *size = NULL;
    int8_t *par = NULL;
    int64_t n = (int64_t)PyLong_AsLongLong(args[0]);
    if (PyErr_Occurred()) goto done;
    if (get(args[1], &bufs[0], 8, -1, 0, "u") < 0) goto done;
    Py_ssize_t e = bufs[0].view.len / 8;
    if (get(args[2], &bufs[1], 8, e, 0, "v") < 0) goto done;
    if (get(args[3], &bufs[2], 1, e, 0, "sign") < 0) goto done;
    if (get(args[4], &bufs[3], 8, e, 0, "order") < 0) goto done;
    if (get(args[5], &bufs[4], 8, n, 1, "root_out") < 0) goto done;
    if (get(args[6], &bufs[5], 1, n, 1, "parity_out") < 0) goto done;
    if (get(args[7], &bufs[6], 8, e, 1, "tree_out") < 0) goto done;
    const int64_t *u = bufs[0].view.buf, *v = bufs[1].view.buf, *order = bufs[3].view.buf;
    const int8_t *sg = bufs[2].view.buf;
    int64_t *root = bufs[4].view.buf, *tree = bufs[6].view.buf;
    int8_t *parity = bufs[5].view.buf;
    for (Py_ssize_t i = 0; i < e; i++) {
        if (u[i] < 0 || u[i] >= n || v[i] < 0 || v[i] >= n || order[i] < 0 || order[i] >= e) {
            PyErr_SetString(PyExc_ValueError, "spanning_signs: node or edge number out of range");
            goto done;
        }
    }
    parent = malloc(sizeof(int64_t) * (size_t)(n > 0 ? n : 1));
    size = malloc(sizeof(int64_t) * (size_t)(n > 0 ? n : 1));
    par = malloc((size_t)(n > 0 ? n : 1));
    if (!parent || !size || !par) { PyErr_NoMemory(); goto done; }
    Py_ssize_t count = 0;
    Py_BEGIN_ALLOW_THREADS
    for (int64_t i = 0; i < n; i++) { parent[i] = i; size[i] = 1; par[i] = 1; }
    for (Py_ssize_t t = 0; t < e; t++) {
        int64_t ed = order[t];
        int8_t pa, pb;
        int64_t ra = uf_find(parent, par, u[ed], &pa), rb = uf_find(parent, par, v[ed], &pb);
        if (ra == rb) continue;
        int8_t link = (int8_t)(pa * pb * (sg[ed] < 0 ? -1 : 1));
        if (size[ra] < size[rb]) { int64_t tmp = ra; ra = rb; rb = tmp; }
        parent[rb] = ra; /* the smaller tree under the larger */
        par[rb] = link;
        size[ra] += size[rb];
        tree[count++] = ed;
    }
    for (int64_t i = 0; i < n; i++) {
        int8_t s;
        root[i] = uf_find(parent, par, i, &s);
        parity[i] = s;
    }
    Py_END_ALLOW_THREADS
    result = PyLong_FromSsize_t(count);
done:
    free(parent);
    free(size);
    free(par);
    for (int i = 0; i < 7; i++) release(&bufs[i]);
    return result;
}


/* ---- Region growing (quickgrasp.segment) ------------------------------------------------
 * The loop of segment._grow_python, step for step and operation for operation (its twin in
 * plain Python floats, which are IEEE doubles without fused multiply-adds, like this file):
 * the same regions, bit for bit. */

/* One Jacobi rotation of the symmetric a (and of the eigenvector columns v) that zeroes a[p][q]. */
static void jacobi_rotate(double a[3][3], double v[3][3], int p, int q) {
    double apq = a[p][q];
    if (apq == 0.0) return;
    double theta = (a[q][q] - a[p][p]) / (2.0 * apq);
    double t = 1.0 / (fabs(theta) + sqrt(theta * theta + 1.0));
    if (theta < 0.0) t = -t;
    double c = 1.0 / sqrt(t * t + 1.0);
    double s = t * c;
    for (int r = 0; r < 3; r++) {
        if (r == p || r == q) continue;
        double arp = a[r][p], arq = a[r][q];
        a[r][p] = a[p][r] = c * arp - s * arq;
        a[r][q] = a[q][r] = s * arp + c * arq;
    }
    a[p][p] = a[p][p] - t * apq;
    a[q][q] = a[q][q] + t * apq;
    a[p][q] = a[q][p] = 0.0;
    for (int r = 0; r < 3; r++) {
        double vrp = v[r][p], vrq = v[r][q];
        v[r][p] = c * vrp - s * vrq;
        v[r][q] = s * vrp + c * vrq;
    }
}

/* Eigenvalues (the diagonal of a, in no order) and eigenvectors (the columns of v) of a
 * symmetric 3x3 matrix: cyclic Jacobi until the off-diagonal part is below 1e-16 of the
 * diagonal's norm. */
static void jacobi3(double a[3][3], double v[3][3]) {
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++) v[r][c] = r == c ? 1.0 : 0.0;
    for (int sweep = 0; sweep < JACOBI_SWEEPS; sweep++) {
        double off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        double diag = a[0][0] * a[0][0] + a[1][1] * a[1][1] + a[2][2] * a[2][2];
        if (off <= JACOBI_TOL * diag) break;
        jacobi_rotate(a, v, 0, 1);
        jacobi_rotate(a, v, 0, 2);
        jacobi_rotate(a, v, 1, 2);
    }
}

/* The column of the least eigenvalue (equal ones: the lower column). */
static int least_of(double a[3][3]) {
    int j = 0;
    if (a[1][1] < a[j][j]) j = 1;
    if (a[2][2] < a[j][j]) j = 2;
    return j;
}

/* The unit eigenvector of the least eigenvalue of a symmetric 3x3 matrix. */
static void least_axis(double xx, double xy, double xz, double yy, double yz, double zz, double out[3]) {
    double a[3][3] = {{xx, xy, xz}, {xy, yy, yz}, {xz, yz, zz}};
    double v[3][3];
    jacobi3(a, v);
    int j = least_of(a);
    for (int r = 0; r < 3; r++) out[r] = v[r][j];
}

/* local_pca(points (N, 3), neighbors (n, width), k, normals_out (n, 3), curvature_out (n,))
 * Per row of neighbour numbers (into points; n = N for every point's own), over its first k: the covariance (mean and products summed in neighbour
 * order), its least axis (the unoriented normal) and the surface variation lambda_0 / (lambda_0 +
 * lambda_1 + lambda_2), eigenvalues clipped at 0 and added least first (0 when all are 0). */
static PyObject *local_pca(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "local_pca takes 5 arguments");
        return NULL;
    }
    Buf bufs[4];
    memset(bufs, 0, sizeof(bufs));
    PyObject *result = NULL;
    int k = (int)PyLong_AsLong(args[2]);
    if (PyErr_Occurred()) goto done;
    if (get(args[0], &bufs[0], 8, -1, 0, "points") < 0) goto done;
    Py_ssize_t npts = bufs[0].view.len / 24;
    /* One row per output normal (the neighbour table's rows), any number of points. */
    if (get(args[3], &bufs[2], 8, -1, 1, "normals_out") < 0) goto done;
    Py_ssize_t n = bufs[2].view.len / 24;
    if (bufs[2].view.len != 24 * n) {
        PyErr_SetString(PyExc_ValueError, "local_pca: normals_out must be (n, 3)");
        goto done;
    }
    if (get(args[1], &bufs[1], 8, -1, 0, "neighbors") < 0) goto done;
    Py_ssize_t width = n > 0 ? bufs[1].view.len / (8 * n) : 0;
    if (k < 1 || (n > 0 && (k > width || bufs[1].view.len != 8 * n * width))) {
        PyErr_SetString(PyExc_ValueError, "local_pca: neighbors must be (n, width) with 1 <= k <= width");
        goto done;
    }
    if (get(args[4], &bufs[3], 8, n, 1, "curvature_out") < 0) goto done;
    const double *pts = bufs[0].view.buf;
    const int64_t *nb = bufs[1].view.buf;
    double *normals = bufs[2].view.buf, *curv = bufs[3].view.buf;
    if (all_within(nb, n * width, 0, npts, "local_pca: neighbour number out of range") < 0) goto done;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t i = 0; i < n; i++) {
        const int64_t *row = nb + i * width;
        double mx = 0.0, my = 0.0, mz = 0.0;
        for (int j = 0; j < k; j++) {
            mx += pts[3 * row[j]];
            my += pts[3 * row[j] + 1];
            mz += pts[3 * row[j] + 2];
        }
        mx /= k;
        my /= k;
        mz /= k;
        double xx = 0.0, xy = 0.0, xz = 0.0, yy = 0.0, yz = 0.0, zz = 0.0;
        for (int j = 0; j < k; j++) {
            double dx = pts[3 * row[j]] - mx, dy = pts[3 * row[j] + 1] - my, dz = pts[3 * row[j] + 2] - mz;
            xx += dx * dx;
            xy += dx * dy;
            xz += dx * dz;
            yy += dy * dy;
            yz += dy * dz;
            zz += dz * dz;
        }
        double a[3][3] = {{xx / k, xy / k, xz / k}, {xy / k, yy / k, yz / k}, {xz / k, yz / k, zz / k}};
        double v[3][3];
        jacobi3(a, v);
        int j0 = least_of(a);
        for (int r = 0; r < 3; r++) normals[3 * i + r] = v[r][j0];
        double e0 = a[j0][j0] > 0.0 ? a[j0][j0] : 0.0;
        double total = e0;
        for (int r = 0; r < 3; r++) {
            if (r == j0) continue;
            total += a[r][r] > 0.0 ? a[r][r] : 0.0;
        }
        curv[i] = total > 0.0 ? e0 / total : 0.0;
    }
    Py_END_ALLOW_THREADS
    result = Py_None;
    Py_INCREF(result);
done:
    for (int i = 0; i < 4; i++) release(&bufs[i]);
    return result;
}

/* grow_regions(points (n, 3), normals (n, 3), indptr (n + 1,), indices (E,), grows (n,) uint8,
 *              order (n,), tol, region_out (n,)) -> number of regions */
static PyObject *grow_regions(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError, "grow_regions takes 8 arguments");
        return NULL;
    }
    Buf bufs[7];
    memset(bufs, 0, sizeof(bufs));
    PyObject *result = NULL;
    int64_t *queue = NULL;
    uint8_t *available = NULL;
    double tol = PyFloat_AsDouble(args[6]);
    if (PyErr_Occurred()) goto done;
    if (get(args[0], &bufs[0], 8, -1, 0, "points") < 0) goto done;
    Py_ssize_t n = bufs[0].view.len / 24;
    if (get(args[1], &bufs[1], 8, 3 * n, 0, "normals") < 0) goto done;
    if (get(args[2], &bufs[2], 8, n + 1, 0, "indptr") < 0) goto done;
    if (get(args[3], &bufs[3], 8, -1, 0, "indices") < 0) goto done;
    if (get(args[4], &bufs[4], 1, n, 0, "grows") < 0) goto done;
    if (get(args[5], &bufs[5], 8, n, 0, "order") < 0) goto done;
    if (get(args[7], &bufs[6], 8, n, 1, "region_out") < 0) goto done;
    const double *pts = bufs[0].view.buf, *nrm = bufs[1].view.buf;
    const int64_t *indptr = bufs[2].view.buf, *indices = bufs[3].view.buf, *order = bufs[5].view.buf;
    const uint8_t *grows = bufs[4].view.buf;
    int64_t *region = bufs[6].view.buf;
    Py_ssize_t e = bufs[3].view.len / 8;
    if (n > 0 && (indptr[0] != 0 || indptr[n] != e)) {
        PyErr_SetString(PyExc_ValueError, "grow_regions: indptr must run from 0 to len(indices)");
        goto done;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        if (indptr[i] > indptr[i + 1] || order[i] < 0 || order[i] >= n) {
            PyErr_SetString(PyExc_ValueError, "grow_regions: indptr must not decrease, order must hold point numbers");
            goto done;
        }
    }
    if (all_within(indices, e, 0, n, "grow_regions: neighbour number out of range") < 0) goto done;
    queue = malloc(sizeof(int64_t) * (size_t)(n > 0 ? n : 1));
    available = malloc((size_t)(n > 0 ? n : 1));
    if (!queue || !available) {
        PyErr_NoMemory();
        goto done;
    }
    int64_t regions = 0;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t i = 0; i < n; i++) available[i] = 1;
    for (Py_ssize_t o = 0; o < n; o++) {
        int64_t seed = order[o];
        if (!available[seed]) continue;
        available[seed] = 0;
        region[seed] = regions;
        int64_t size = 1;
        /* The running plane: sums of the members' offsets from the seed (the seed adds 0). */
        double ox = pts[3 * seed], oy = pts[3 * seed + 1], oz = pts[3 * seed + 2];
        double sx = 0.0, sy = 0.0, sz = 0.0, sxx = 0.0, sxy = 0.0, sxz = 0.0, syy = 0.0, syz = 0.0, szz = 0.0;
        double cx = ox, cy = oy, cz = oz;
        double nx = nrm[3 * seed], ny = nrm[3 * seed + 1], nz = nrm[3 * seed + 2];
        int64_t next_fit = FIRST_FIT;
        int64_t head = 0, tail = 0;
        queue[tail++] = seed;
        while (head < tail) {
            int64_t cur = queue[head++];
            for (int64_t j = indptr[cur]; j < indptr[cur + 1]; j++) {
                int64_t nb = indices[j];
                if (!available[nb]) continue;
                double px = pts[3 * nb], py = pts[3 * nb + 1], pz = pts[3 * nb + 2];
                if (fabs((px - cx) * nx + (py - cy) * ny + (pz - cz) * nz) > tol) continue;
                available[nb] = 0;
                region[nb] = regions;
                size++;
                double dx = px - ox, dy = py - oy, dz = pz - oz;
                sx += dx;
                sy += dy;
                sz += dz;
                sxx += dx * dx;
                sxy += dx * dy;
                sxz += dx * dz;
                syy += dy * dy;
                syz += dy * dz;
                szz += dz * dz;
                if (grows[nb]) queue[tail++] = nb;
            }
            if (size >= next_fit) {
                double m = (double)size;
                double mx = sx / m, my = sy / m, mz = sz / m;
                double axis[3];
                least_axis(sxx / m - mx * mx, sxy / m - mx * my, sxz / m - mx * mz, syy / m - my * my,
                           syz / m - my * mz, szz / m - mz * mz, axis);
                cx = ox + mx;
                cy = oy + my;
                cz = oz + mz;
                nx = axis[0];
                ny = axis[1];
                nz = axis[2];
                next_fit = (int64_t)((double)size * REFIT_GROWTH) + 1;
            }
        }
        regions++;
    }
    Py_END_ALLOW_THREADS
    result = PyLong_FromLongLong(regions);
done:
    free(queue);
    free(available);
    for (int i = 0; i < 7; i++) release(&bufs[i]);
    return result;
}

/* first_free(points (M, 3), starts (B + 1,), lo (B, 3), hi (B, 3), frames (S, 3, 3), shifts (S,),
 *            feasible (F,)) -> the first s of `feasible` whose approach has no point inside a box, or -1.
 * Box b's candidate points are points[starts[b]:starts[b + 1]] (TCP origin at 0); approach s turns
 * them by frames[s] (columns x, y, z) and backs off by shifts[s] along z. Strictly inside means
 * lo < (y, z + shift) < hi (x was settled when the slabs were cut). As quickgrasp.pose._first_free:
 * y = (p0 R01 + p1 R11) + p2 R21, the same bits. */
static PyObject *first_free(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError, "first_free takes 7 arguments");
        return NULL;
    }
    Buf bufs[7];
    memset(bufs, 0, sizeof(bufs));
    PyObject *result = NULL;
    if (get(args[0], &bufs[0], 8, -1, 0, "points") < 0) goto done;
    Py_ssize_t m = bufs[0].view.len / 24;
    if (get(args[1], &bufs[1], 8, -1, 0, "starts") < 0) goto done;
    Py_ssize_t nb = bufs[1].view.len / 8 - 1;
    if (nb < 0) {
        PyErr_SetString(PyExc_ValueError, "first_free: starts needs B + 1 entries");
        goto done;
    }
    if (get(args[2], &bufs[2], 8, 3 * nb, 0, "lo") < 0) goto done;
    if (get(args[3], &bufs[3], 8, 3 * nb, 0, "hi") < 0) goto done;
    if (get(args[4], &bufs[4], 8, -1, 0, "frames") < 0) goto done;
    Py_ssize_t ns = bufs[4].view.len / 72;
    if (get(args[5], &bufs[5], 8, ns, 0, "shifts") < 0) goto done;
    if (get(args[6], &bufs[6], 8, -1, 0, "feasible") < 0) goto done;
    Py_ssize_t nf = bufs[6].view.len / 8;
    const double *pts = bufs[0].view.buf, *lo = bufs[2].view.buf, *hi = bufs[3].view.buf;
    const double *frames = bufs[4].view.buf, *shifts = bufs[5].view.buf;
    const int64_t *starts = bufs[1].view.buf, *feasible = bufs[6].view.buf;
    if (runs_rise(starts, nb, m, "first_free: starts must rise within the points") < 0) goto done;
    if (all_within(feasible, nf, 0, ns, "first_free: approach number out of range") < 0) goto done;
    int64_t found = -1;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t f = 0; f < nf && found < 0; f++) {
        const double *r = frames + 9 * feasible[f];
        double shift = shifts[feasible[f]];
        int hit = 0;
        for (Py_ssize_t b = 0; b < nb && !hit; b++) {
            double ylo = lo[3 * b + 1], yhi = hi[3 * b + 1], zlo = lo[3 * b + 2], zhi = hi[3 * b + 2];
            for (int64_t i = starts[b]; i < starts[b + 1]; i++) {
                const double *p = pts + 3 * i;
                double y = (p[0] * r[1] + p[1] * r[4]) + p[2] * r[7];
                if (!(y > ylo && y < yhi)) continue;
                double z = ((p[0] * r[2] + p[1] * r[5]) + p[2] * r[8]) + shift;
                if (z > zlo && z < zhi) {
                    hit = 1;
                    break;
                }
            }
        }
        if (!hit) found = feasible[f];
    }
    Py_END_ALLOW_THREADS
    result = PyLong_FromLongLong((long long)found);
done:
    for (int i = 0; i < 7; i++) release(&bufs[i]);
    return result;
}

/* knn_in_runs(points (R, 3), members (M,), starts (N + 1,), groups (Q, W), queries (Q, 3), k,
 *             index_out (Q, k), count_out (Q,))
 * Per query, its k nearest among the points of its groups: group g holds the point numbers
 * members[starts[g]:starts[g + 1]]; a query's groups are its row of `groups` (-1: none).
 * Squared distances summed axis by axis from zero, ties ordered by point number, as the grid
 * search. Writes the point numbers nearest first (R where fewer than k) and how many. */
static PyObject *knn_in_runs(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError, "knn_in_runs takes 8 arguments");
        return NULL;
    }
    Buf bufs[7];
    memset(bufs, 0, sizeof(bufs));
    PyObject *result = NULL;
    double *best_d = NULL;
    int64_t *best_i = NULL;
    int k = (int)PyLong_AsLong(args[5]);
    if (PyErr_Occurred()) goto done;
    if (k < 1) {
        PyErr_SetString(PyExc_ValueError, "knn_in_runs: k >= 1");
        goto done;
    }
    if (get(args[0], &bufs[0], 8, -1, 0, "points") < 0) goto done;
    int64_t r = bufs[0].view.len / 24;
    if (get(args[1], &bufs[1], 8, -1, 0, "members") < 0) goto done;
    int64_t nmem = bufs[1].view.len / 8;
    if (get(args[2], &bufs[2], 8, -1, 0, "starts") < 0) goto done;
    int64_t ngroups = bufs[2].view.len / 8 - 1;
    if (get(args[4], &bufs[4], 8, -1, 0, "queries") < 0) goto done;
    Py_ssize_t m = bufs[4].view.len / 24;
    if (get(args[3], &bufs[3], 8, -1, 0, "groups") < 0) goto done;
    Py_ssize_t width = m > 0 ? bufs[3].view.len / (8 * m) : 0;
    if (ngroups < 0 || (m > 0 && bufs[3].view.len != 8 * m * width)) {
        PyErr_SetString(PyExc_ValueError, "knn_in_runs: starts (N + 1,) and groups (Q, W)");
        goto done;
    }
    if (get(args[6], &bufs[5], 8, m * k, 1, "index_out") < 0) goto done;
    if (get(args[7], &bufs[6], 8, m, 1, "count_out") < 0) goto done;
    const double *pts = bufs[0].view.buf, *qs = bufs[4].view.buf;
    const int64_t *members = bufs[1].view.buf, *starts = bufs[2].view.buf, *groups = bufs[3].view.buf;
    int64_t *index = bufs[5].view.buf, *count = bufs[6].view.buf;
    if (all_within(groups, m * width, -1, ngroups, "knn_in_runs: group number out of range") < 0) goto done;
    if (runs_rise(starts, ngroups, nmem, "knn_in_runs: starts must rise within the members") < 0) goto done;
    if (all_within(members, nmem, 0, r, "knn_in_runs: member number out of range") < 0) goto done;
    best_d = malloc(sizeof(double) * k);
    best_i = malloc(sizeof(int64_t) * k);
    if (!best_d || !best_i) {
        PyErr_NoMemory();
        goto done;
    }
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t row = 0; row < m; row++) {
        const double *q = qs + 3 * row;
        int filled = 0;
        clear_row(best_d, best_i, k, r);
        for (Py_ssize_t w = 0; w < width; w++) {
            int64_t g = groups[row * width + w];
            if (g < 0) continue;
            for (int64_t s = starts[g]; s < starts[g + 1]; s++) {
                int64_t i = members[s];
                double d2 = 0.0;
                for (int a = 0; a < 3; a++) {
                    double d = pts[3 * i + a] - q[a];
                    d2 += d * d;
                }
                offer(best_d, best_i, k, &filled, d2, i);
            }
        }
        for (int j = 0; j < k; j++) index[row * k + j] = best_i[j];
        count[row] = filled;
    }
    Py_END_ALLOW_THREADS
    result = Py_None;
    Py_INCREF(result);
done:
    free(best_d);
    free(best_i);
    for (int i = 0; i < 7; i++) release(&bufs[i]);
    return result;
}

/* outside_of(empty (X, Y, Z) uint8, outside_out (X, Y, Z) uint8) -> cells marked
 * Every empty cell face-connected (6-neighbour) to an empty cell on the array's border, by a
 * breadth-first flood fill: the complement of quickgrasp.voxel.fill_holes (its NumPy twin sweeps
 * runs axis by axis to the same fixed point, as scipy.ndimage.binary_fill_holes). */
static PyObject *outside_of(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "outside_of takes 5 arguments");
        return NULL;
    }
    Buf bufs[2];
    memset(bufs, 0, sizeof(bufs));
    PyObject *result = NULL;
    int64_t *queue = NULL;
    int64_t nx = PyLong_AsLongLong(args[2]), ny = PyLong_AsLongLong(args[3]), nz = PyLong_AsLongLong(args[4]);
    if (PyErr_Occurred()) goto done;
    if (nx < 1 || ny < 1 || nz < 1) {
        PyErr_SetString(PyExc_ValueError, "outside_of: every axis needs a cell");
        goto done;
    }
    if (ny > PY_SSIZE_T_MAX / nz || nx > PY_SSIZE_T_MAX / (ny * nz)) {
        PyErr_SetString(PyExc_ValueError, "outside_of: too many cells");
        goto done;
    }
    int64_t n = nx * ny * nz;
    if (get(args[0], &bufs[0], 1, n, 0, "empty") < 0) goto done;
    if (get(args[1], &bufs[1], 1, n, 1, "outside_out") < 0) goto done;
    const uint8_t *empty = bufs[0].view.buf;
    uint8_t *out = bufs[1].view.buf;
    queue = malloc((size_t)n * sizeof(int64_t));
    if (!queue) {
        PyErr_NoMemory();
        goto done;
    }
    int64_t head = 0, tail = 0;
    Py_BEGIN_ALLOW_THREADS
    memset(out, 0, (size_t)n);
    int64_t sx = ny * nz, sy = nz;
    for (int64_t i = 0; i < nx; i++) {
        for (int64_t j = 0; j < ny; j++) {
            /* a line along z inside the (x, y) border touches the border only at its two ends */
            int64_t step = (i == 0 || i == nx - 1 || j == 0 || j == ny - 1 || nz < 2) ? 1 : nz - 1;
            for (int64_t k = 0; k < nz; k += step) {
                int64_t c = i * sx + j * sy + k;
                if (empty[c]) {
                    out[c] = 1;
                    queue[tail++] = c;
                }
            }
        }
    }
    while (head < tail) {
        int64_t c = queue[head++];
        int64_t i = c / sx, j = (c / sy) % ny, k = c % nz;
        int64_t next[6];
        int m = 0;
        if (i > 0) next[m++] = c - sx;
        if (i < nx - 1) next[m++] = c + sx;
        if (j > 0) next[m++] = c - sy;
        if (j < ny - 1) next[m++] = c + sy;
        if (k > 0) next[m++] = c - 1;
        if (k < nz - 1) next[m++] = c + 1;
        for (int q = 0; q < m; q++) {
            if (empty[next[q]] && !out[next[q]]) {
                out[next[q]] = 1;
                queue[tail++] = next[q];
            }
        }
    }
    Py_END_ALLOW_THREADS
    result = PyLong_FromLongLong((long long)tail);
done:
    free(queue);
    for (int i = 0; i < 2; i++) release(&bufs[i]);
    return result;
}

/* slab_members(points (N, 3), index (K,), use_index, origin (3,), x (3,), lo (B, 3), hi (B, 3),
 *              back, slack, members_out (B * M, 3), starts_out (B + 1,)) -> members written
 * The candidate points of each of quickgrasp.pose.find_pose's boxes, box after box, as
 * quickgrasp.pose._slab_members: the points (points[index] when use_index, else all M = N of them)
 * less origin whose coordinate q = p . x along the closing axis lies strictly within the box's x
 * slab and whose distance from that axis lies within [r_min - slack, r_max + slack], the nearest and
 * farthest distances of the box's (y, z) rectangle reaching `back` further toward -z. The same
 * arithmetic step for step: q = (p0 x0 + p1 x1) + p2 x2, r = sqrt((o0 o0 + o1 o1) + o2 o2) with
 * o = p - q x. */
static PyObject *slab_members(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 11) {
        PyErr_SetString(PyExc_TypeError, "slab_members takes 11 arguments");
        return NULL;
    }
    Buf bufs[11];
    memset(bufs, 0, sizeof(bufs));
    PyObject *result = NULL;
    double r_lo[8], r_hi[8];
    int use_index = PyObject_IsTrue(args[2]);
    double back = PyFloat_AsDouble(args[7]), slack = PyFloat_AsDouble(args[8]);
    if (use_index < 0 || PyErr_Occurred()) goto done;
    if (get(args[0], &bufs[0], 8, -1, 0, "points") < 0) goto done;
    Py_ssize_t n = bufs[0].view.len / 24;
    if (get(args[1], &bufs[1], 8, -1, 0, "index") < 0) goto done;
    Py_ssize_t m = use_index ? bufs[1].view.len / 8 : n;
    if (get(args[3], &bufs[3], 8, 3, 0, "origin") < 0) goto done;
    if (get(args[4], &bufs[4], 8, 3, 0, "x") < 0) goto done;
    if (get(args[5], &bufs[5], 8, -1, 0, "lo") < 0) goto done;
    Py_ssize_t nb = bufs[5].view.len / 24;
    if (nb > 8) {
        PyErr_SetString(PyExc_ValueError, "slab_members: at most 8 boxes");
        goto done;
    }
    if (get(args[6], &bufs[6], 8, 3 * nb, 0, "hi") < 0) goto done;
    if (get(args[9], &bufs[9], 8, 3 * nb * m, 1, "members_out") < 0) goto done;
    if (get(args[10], &bufs[10], 8, nb + 1, 1, "starts_out") < 0) goto done;
    const double *pts = bufs[0].view.buf, *o = bufs[3].view.buf, *x = bufs[4].view.buf;
    const double *lo = bufs[5].view.buf, *hi = bufs[6].view.buf;
    const int64_t *index = bufs[1].view.buf;
    double *out = bufs[9].view.buf;
    int64_t *starts = bufs[10].view.buf;
    if (use_index && all_within(index, m, 0, n, "slab_members: point number out of range") < 0) goto done;
    if (!isfinite(back) || !isfinite(slack)) {
        PyErr_SetString(PyExc_ValueError, "slab_members: back and slack must be finite");
        goto done;
    }
    for (Py_ssize_t i = 0; i < 3 * nb; i++) {
        if (!isfinite(lo[i]) || !isfinite(hi[i])) {
            PyErr_SetString(PyExc_ValueError, "slab_members: the boxes must be finite");
            goto done;
        }
    }
    for (Py_ssize_t b = 0; b < nb; b++) {
        /* |y| and |z| nearest the axis (0 where the rectangle spans it) and farthest from it */
        double ylo = lo[3 * b + 1], zlo = lo[3 * b + 2] - back, yhi = hi[3 * b + 1], zhi = hi[3 * b + 2];
        double gy = fmax(0.0, fmax(ylo, -yhi)), gz = fmax(0.0, fmax(zlo, -zhi));
        double fy = fmax(fabs(ylo), fabs(yhi)), fz = fmax(fabs(zlo), fabs(zhi));
        r_lo[b] = sqrt(gy * gy + gz * gz) - slack;
        r_hi[b] = sqrt(fy * fy + fz * fz) + slack;
    }
    int64_t count = 0;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t b = 0; b < nb; b++) {
        starts[b] = count;
        double xlo = lo[3 * b], xhi = hi[3 * b];
        for (Py_ssize_t i = 0; i < m; i++) {
            const double *p = pts + 3 * (use_index ? index[i] : i);
            double l0 = p[0] - o[0], l1 = p[1] - o[1], l2 = p[2] - o[2];
            double q = (l0 * x[0] + l1 * x[1]) + l2 * x[2];
            if (!(q > xlo && q < xhi)) continue;
            double a0 = l0 - q * x[0], a1 = l1 - q * x[1], a2 = l2 - q * x[2];
            double r = sqrt((a0 * a0 + a1 * a1) + a2 * a2);
            if (!(r >= r_lo[b] && r <= r_hi[b])) continue;
            out[3 * count] = l0;
            out[3 * count + 1] = l1;
            out[3 * count + 2] = l2;
            count++;
        }
    }
    starts[nb] = count;
    Py_END_ALLOW_THREADS
    result = PyLong_FromLongLong((long long)count);
done:
    for (int i = 0; i < 11; i++) release(&bufs[i]);
    return result;
}

/* face_weights(points (N, 3), normals (N, 3), queries (Q, 3), counts (Q,), members (M,),
 *              directions (Q, 3), cos_cone, limits (S,), sigma2 (S,), bad_out (S, Q), total_out (S, Q))
 * The sums of quickgrasp.planner.predicted_loss's face term, per error scale s and query q: over
 * the query's neighbours (members, query after query, counts[q] of them) at squared distance
 * d2 <= limits[s], total += exp(-0.5 d2 / sigma2[s]) and bad += the same where the neighbour's
 * inward normal leaves the cone about directions[q] ((-n) . d < cos_cone). The same arithmetic
 * as the NumPy path, step for step (d2 = (r0 r0 + r1 r1) + r2 r2, sums in member order), so the
 * same bits where libm's exp is NumPy's. */
static PyObject *face_weights(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 11) {
        PyErr_SetString(PyExc_TypeError, "face_weights takes 11 arguments");
        return NULL;
    }
    Buf bufs[11];
    memset(bufs, 0, sizeof(bufs));
    PyObject *result = NULL;
    double cos_cone = PyFloat_AsDouble(args[6]);
    if (PyErr_Occurred()) goto done;
    if (get(args[0], &bufs[0], 8, -1, 0, "points") < 0) goto done;
    Py_ssize_t n = bufs[0].view.len / 24;
    if (get(args[1], &bufs[1], 8, 3 * n, 0, "normals") < 0) goto done;
    if (get(args[2], &bufs[2], 8, -1, 0, "queries") < 0) goto done;
    Py_ssize_t nq = bufs[2].view.len / 24;
    if (get(args[3], &bufs[3], 8, nq, 0, "counts") < 0) goto done;
    if (get(args[4], &bufs[4], 8, -1, 0, "members") < 0) goto done;
    Py_ssize_t nm = bufs[4].view.len / 8;
    if (get(args[5], &bufs[5], 8, 3 * nq, 0, "directions") < 0) goto done;
    if (get(args[7], &bufs[7], 8, -1, 0, "limits") < 0) goto done;
    Py_ssize_t ns = bufs[7].view.len / 8;
    if (get(args[8], &bufs[8], 8, ns, 0, "sigma2") < 0) goto done;
    if (get(args[9], &bufs[9], 8, ns * nq, 1, "bad_out") < 0) goto done;
    if (get(args[10], &bufs[10], 8, ns * nq, 1, "total_out") < 0) goto done;
    const double *pts = bufs[0].view.buf, *nrm = bufs[1].view.buf, *qs = bufs[2].view.buf;
    const double *dirs = bufs[5].view.buf, *limits = bufs[7].view.buf, *sigma2 = bufs[8].view.buf;
    const int64_t *counts = bufs[3].view.buf, *members = bufs[4].view.buf;
    double *bad = bufs[9].view.buf, *total = bufs[10].view.buf;
    int64_t sum = 0;
    for (Py_ssize_t q = 0; q < nq; q++) {
        if (counts[q] < 0 || counts[q] > nm - sum) {
            PyErr_SetString(PyExc_ValueError, "face_weights: the counts must add up to the members");
            goto done;
        }
        sum += counts[q];
    }
    if (sum != nm) {
        PyErr_SetString(PyExc_ValueError, "face_weights: the counts must add up to the members");
        goto done;
    }
    if (all_within(members, nm, 0, n, "face_weights: point number out of range") < 0) goto done;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t i = 0; i < ns * nq; i++) bad[i] = total[i] = 0.0;
    int64_t at = 0;
    for (Py_ssize_t q = 0; q < nq; q++) {
        const double *c = qs + 3 * q, *d = dirs + 3 * q;
        for (int64_t j = 0; j < counts[q]; j++, at++) {
            const double *p = pts + 3 * members[at], *nv = nrm + 3 * members[at];
            double r0 = p[0] - c[0], r1 = p[1] - c[1], r2 = p[2] - c[2];
            double d2 = (r0 * r0 + r1 * r1) + r2 * r2;
            int outside = ((-nv[0]) * d[0] + (-nv[1]) * d[1]) + (-nv[2]) * d[2] < cos_cone;
            for (Py_ssize_t s = 0; s < ns; s++) {
                if (!(d2 <= limits[s])) continue;
                double w = exp((-0.5 * d2) / sigma2[s]);
                total[s * nq + q] += w;
                if (outside) bad[s * nq + q] += w;
            }
        }
    }
    Py_END_ALLOW_THREADS
    result = Py_None;
    Py_INCREF(result);
done:
    for (int i = 0; i < 11; i++) release(&bufs[i]);
    return result;
}

static PyMethodDef methods[] = {
    {"knn", (PyCFunction)(void (*)(void))knn, METH_FASTCALL, "Exact k nearest neighbours on a grid."},
    {"knn_brute", (PyCFunction)(void (*)(void))knn_brute, METH_FASTCALL, "Exact k nearest neighbours, brute force."},
    {"ball", (PyCFunction)(void (*)(void))ball, METH_FASTCALL, "Points within a radius on a grid."},
    {"spanning_signs", (PyCFunction)(void (*)(void))spanning_signs, METH_FASTCALL, "Spanning forest with signs."},
    {"nnls", (PyCFunction)(void (*)(void))nnls, METH_FASTCALL, "Non-negative least squares, a stack of problems."},
    {"local_pca", (PyCFunction)(void (*)(void))local_pca, METH_FASTCALL, "Normals and curvature by local PCA."},
    {"knn_in_runs", (PyCFunction)(void (*)(void))knn_in_runs, METH_FASTCALL, "k nearest among given groups of points."},
    {"grow_regions", (PyCFunction)(void (*)(void))grow_regions, METH_FASTCALL, "Region growing on a k-NN graph."},
    {"first_free", (PyCFunction)(void (*)(void))first_free, METH_FASTCALL, "First collision-free approach."},
    {"outside_of", (PyCFunction)(void (*)(void))outside_of, METH_FASTCALL, "Empty cells connected to the border."},
    {"face_weights", (PyCFunction)(void (*)(void))face_weights, METH_FASTCALL, "Sums of the predicted loss's face term."},
    {"slab_members", (PyCFunction)(void (*)(void))slab_members, METH_FASTCALL, "Candidate points of the gripper's boxes."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_native", "Compiled kernels of the planner.", -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__native(void) { return PyModule_Create(&module); }
