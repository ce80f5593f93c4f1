/* Compiled geometry of the env (pursuit_env/geometry.py and pursuit_env/view.py call it
 * through cffi; pursuit_env/_kernel_build.py builds it as pursuit_env._ckernel).
 *
 * A line-for-line port of the numpy reference: the batched point-polygon distances
 * (EdgeSet.distances) and the observation rows (view.encode_rows). Same formulas, same
 * order of operations, no fused multiply-add: the results are the reference's bits
 * (tests/pursuit_env/test_kernel.py). Units: metres throughout. The controllers' geometry (cells,
 * separators, centroids, the navigation grid) is agents/_kernel.c.
 */
#include <math.h>
#include <stdint.h>

/* geometry.EdgeSet.distances: for each of a points and each of p polygons (k padded
 * edges each: starts ax, ay, vectors ex, ey, inv_ll = 1 / |e|^2 or 0), the distance
 * (0 inside) and the nearest point, with the numpy version's operations in its order
 * (so the results are the same bits). pts: 2a; dist: a p; near: 2 a p. */
void pe_edge_distances(const double *pts, int a, int p, int k, const double *ax,
                       const double *ay, const double *ex, const double *ey,
                       const double *inv_ll, double *dist, double *near)
{
    for (int s = 0; s < a; s++) {
        double px = pts[2 * s], py = pts[2 * s + 1];
        for (int q = 0; q < p; q++) {
            int base = q * k;
            double best = 0.0, bdx = 0.0, bdy = 0.0;
            int inside = 1, first = 1;
            for (int e = 0; e < k; e++) {
                int c = base + e;
                double rx = px - ax[c], ry = py - ay[c];
                double t = rx * ex[c];
                t += ry * ey[c];
                t *= inv_ll[c];
                t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
                double dx = rx - t * ex[c], dy = ry - t * ey[c];
                double cross = ex[c] * ry - ey[c] * rx;
                if (!(cross >= 0.0))
                    inside = 0;
                double d2 = dx * dx + dy * dy;
                if (first || d2 < best) { /* argmin: the first smallest */
                    best = d2;
                    bdx = dx;
                    bdy = dy;
                    first = 0;
                }
            }
            long o = (long)s * p + q;
            if (inside) {
                dist[o] = 0.0;
                near[2 * o] = px;
                near[2 * o + 1] = py;
            } else {
                dist[o] = sqrt(best);
                near[2 * o] = px - bdx;
                near[2 * o + 1] = py - bdy;
            }
        }
    }
}

/* view.encode_rows: the observation rows (float32, a x width). The first part is
 * flat[g] - flat[h] over the index rows gh (g's a rows, then h's); then, for each row,
 * the `take` nearest parts (stable: ties by index) each as (near - own position) * seen
 * and seen, seen = distance <= sensing, at column `col`. The same double operations as
 * the numpy version, then one rounding to float32. */
void pe_encode(const double *flat, const intptr_t *gh, int a, int width, const intptr_t *rows,
               const double *pos, const double *odist, const double *onear, int n_parts,
               int take, double sensing, int col, float *out)
{
    for (int r = 0; r < a; r++) {
        const intptr_t *g = gh + (long)r * width, *h = gh + (long)(a + r) * width;
        float *o = out + (long)r * width;
        for (int c = 0; c < width; c++)
            o[c] = (float)(flat[g[c]] - flat[h[c]]);
        if (take <= 0)
            continue;
        const double *d = odist + (long)r * n_parts;
        const double *q = onear + 2L * r * n_parts;
        double ox = pos[2 * rows[r]], oy = pos[2 * rows[r] + 1];
        unsigned long long used[8] = {0}; /* chosen parts (n_parts <= 512) */
        for (int s = 0; s < take; s++) {
            int best = -1;
            for (int m = 0; m < n_parts; m++) {
                if (used[m >> 6] >> (m & 63) & 1ULL)
                    continue;
                if (best < 0 || d[m] < d[best])
                    best = m;
            }
            used[best >> 6] |= 1ULL << (best & 63);
            double seen = d[best] <= sensing ? 1.0 : 0.0;
            o[col + 3 * s] = (float)((q[2 * best] - ox) * seen);
            o[col + 3 * s + 1] = (float)((q[2 * best + 1] - oy) * seen);
            o[col + 3 * s + 2] = (float)seen;
        }
    }
}

/* One point of a monotone chain (geometry.hull_list's loops): the chain's points from
 * index lo of hull (h in all) lose their last while it does not turn left by more than
 * eps, then (x, y) joins. Returns the new count. */
static int chain_add(double *hull, int h, int lo, double x, double y, double eps)
{
    while (h - lo >= 2) {
        double ox = hull[2 * h - 4], oy = hull[2 * h - 3];
        double ax = hull[2 * h - 2], ay = hull[2 * h - 1];
        if ((ax - ox) * (y - oy) - (ay - oy) * (x - ox) > eps) break;
        h--;
    }
    hull[2 * h] = x;
    hull[2 * h + 1] = y;
    return h + 1;
}

/* The signed distance of each of the m rows ev of pts to the convex hull of its first n
 * rows, in de (geometry.hull_list: the distinct points in lexicographic order, the first
 * of equal rows kept, Andrew's monotone chain, a turn kept when its cross product exceeds
 * eps; then geometry.signed_distance_to_hull_of). Same operations in the same order: the
 * same bits. order: n; hull: 4 n. Returns the hull's vertex count; below 3 (fewer than 3
 * distinct points, or collinear ones) de is not written: the caller measures against a
 * point or a segment; -1 for a coordinate that is inf or NaN (the caller's Python path
 * decides). */
int pe_hull_distances(const double *pts, int n, const intptr_t *ev, int m, double eps,
                      intptr_t *order, double *hull, double *de)
{
    int i, j, u = 0, h = 0, lo;
    for (i = 0; i < n + m; i++) { /* inf and NaN: Python's sort and tests decide */
        intptr_t r = i < n ? i : ev[i - n];
        if (!(isfinite(pts[2 * r]) && isfinite(pts[2 * r + 1]))) return -1;
    }
    /* sorted(set(points)): insertion sort by (x, y); an equal point after the first
     * dropped (a set keeps the first one added) */
    for (i = 0; i < n; i++) {
        double x = pts[2 * i], y = pts[2 * i + 1];
        int dup = 0;
        for (j = 0; j < u; j++)
            if (pts[2 * order[j]] == x && pts[2 * order[j] + 1] == y) {
                dup = 1;
                break;
            }
        if (dup) continue;
        j = u++;
        while (j > 0) {
            double px = pts[2 * order[j - 1]], py = pts[2 * order[j - 1] + 1];
            if (px < x || (px == x && py < y)) break;
            order[j] = order[j - 1];
            j--;
        }
        order[j] = i;
    }
    if (u <= 2) return u;
    /* the lower chain, then the upper one, each without its last point */
    for (i = 0; i < u; i++)
        h = chain_add(hull, h, 0, pts[2 * order[i]], pts[2 * order[i] + 1], eps);
    h--;
    lo = h; /* the upper chain starts after the lower one's kept points */
    for (i = u - 1; i >= 0; i--)
        h = chain_add(hull, h, lo, pts[2 * order[i]], pts[2 * order[i] + 1], eps);
    h--;
    if (h < 3) return h;
    for (j = 0; j < m; j++) {
        double px = pts[2 * ev[j]], py = pts[2 * ev[j] + 1];
        double b2 = INFINITY, ax = hull[2 * h - 2], ay = hull[2 * h - 1];
        int inside = 1;
        for (i = 0; i < h; i++) {
            double bx = hull[2 * i], by = hull[2 * i + 1];
            double ex = bx - ax, ey = by - ay, rx = px - ax, ry = py - ay;
            double ll, t, dx, dy, d2;
            if (ex * ry - ey * rx < 0.0) inside = 0;
            ll = ex * ex + ey * ey;
            t = (rx * ex + ry * ey) / ll;
            t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
            dx = rx - t * ex;
            dy = ry - t * ey;
            d2 = dx * dx + dy * dy;
            if (d2 < b2) b2 = d2;
            ax = bx;
            ay = by;
        }
        de[j] = inside ? -sqrt(b2) : sqrt(b2);
    }
    return h;
}
