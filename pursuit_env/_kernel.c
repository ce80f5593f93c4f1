/* Compiled geometry of the env (pursuit_env/geometry.py and pursuit_env/view.py call it
 * through cffi; pursuit_env/_kernel_build.py builds it as pursuit_env._ckernel).
 *
 * A line-for-line port of the numpy reference: the batched point-polygon distances
 * (EdgeSet.distances) and the observation rows (view.encode_rows). Same formulas, same
 * order of operations, no fused multiply-add: the results are the reference's bits
 * (tests/test_kernel.py). Units: metres throughout. The controllers' geometry (cells,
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
