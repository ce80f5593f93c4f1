/* Compiled controller geometry (agents/kernel.py calls it through cffi;
 * agents/_kernel_build.py builds it as agents._ckernel).
 *
 * A line-for-line port of the plain-Python reference: a robot's safe convex cell
 * (agents/cells.py clip_robots, obstacle_halfplanes; agents/geometry.py
 * separating_halfplane, point_polygon_distance), the blocked-line test, both centroids
 * and the grid's blocked mask and Dijkstra (agents/navigation.py). Same formulas, same
 * order of operations, no fused multiply-add: the results agree with the reference to
 * round-off (tests/pursuit_env/test_kernel.py). Units: metres throughout.
 *
 * Polygons are CCW vertex arrays (x0, y0, x1, y1, ...). Convex parts are packed as
 * one vertex array `verts`, with part k's vertices at offs[k] .. offs[k+1]-1 and its
 * bounding circle (cx, cy, r) at circ[3k .. 3k+2].
 */
#include <math.h>
#include <stdint.h>

/* The state of a resumable grid Dijkstra (pe_dijk_*, pe_grid_centroid_search): the
 * grid (nx x ny nodes, spacing h [m]; its blocked mask, allowed steps from
 * pe_grid_moves, component labels from pe_grid_components or NULL), the source node,
 * the distances g [m] (final where settled), the settled flags, the bucket queue (PE_NB
 * circular lists through next / prev, the lowest bucket cur, count nodes waiting;
 * inv = 2 / h [1/m]), and missed: a target was asked for that the search ended without
 * reaching. The caller owns every array (nx * ny entries each). */
#define PE_NB 8
typedef struct {
    const unsigned char *blocked;
    const unsigned char *moves;
    const int *comp;
    int nx, ny;
    double h;
    int source;
    double *g;
    unsigned char *done;
    int *next, *prev;
    int head[8];
    long cur, count;
    double inv;
    int missed;
} pe_dijk;

#define PE_EMPTY 0
#define PE_OVERFLOW (-1)

/* One Sutherland-Hodgman pass: in (k vertices) cut by nx x + ny y <= c, into out
 * (room for cap vertices). Returns the vertex count, or PE_OVERFLOW. */
static int clip_one(const double *in, int k, double nx, double ny, double c, double *out, int cap)
{
    int m = 0;
    if (k == 0)
        return 0;
    double px = in[2 * (k - 1)], py = in[2 * (k - 1) + 1];
    double pv = nx * px + ny * py - c;
    for (int q = 0; q < k; q++) {
        double qx = in[2 * q], qy = in[2 * q + 1];
        double qv = nx * qx + ny * qy - c;
        if (qv <= 0.0) {
            if (pv > 0.0) {
                double t = pv / (pv - qv);
                if (m >= cap)
                    return PE_OVERFLOW;
                out[2 * m] = px + t * (qx - px);
                out[2 * m + 1] = py + t * (qy - py);
                m++;
            }
            if (m >= cap)
                return PE_OVERFLOW;
            out[2 * m] = qx;
            out[2 * m + 1] = qy;
            m++;
        } else if (pv <= 0.0) {
            double t = pv / (pv - qv);
            if (m >= cap)
                return PE_OVERFLOW;
            out[2 * m] = px + t * (qx - px);
            out[2 * m + 1] = py + t * (qy - py);
            m++;
        }
        px = qx;
        py = qy;
        pv = qv;
    }
    return m;
}

/* clip_one from *cur into *nxt, then swap the two buffers: the cut polygon is *cur. */
static int cut(double **cur, double **nxt, int k, double nx, double ny, double c, int cap)
{
    k = clip_one(*cur, k, nx, ny, c, *nxt, cap);
    double *t = *cur;
    *cur = *nxt;
    *nxt = t;
    return k;
}

/* Whether ||(dx, dy)|| > lim + 1e-6 for sure (lim >= 0), without the cost of hypot: a
 * cull that skips only what the exact test (hypot) it precedes would skip too. */
static int surely_beyond(double dx, double dy, double lim)
{
    double s = lim + 1e-6;
    return dx * dx + dy * dy > s * s * (1.0 + 1e-9);
}

static double reach_of(const double *poly, int k, double px, double py)
{
    double r = 0.0;
    for (int q = 0; q < k; q++) {
        double d = hypot(poly[2 * q] - px, poly[2 * q + 1] - py);
        if (d > r)
            r = d;
    }
    return r;
}

/* Distance from p to the convex polygon pts (k vertices; 0 inside) and its nearest
 * point (qx, qy). As geometry.point_polygon_distance, including k = 1 and k = 2. */
double pe_point_polygon(double px, double py, const double *pts, int k, double *qx, double *qy)
{
    if (k == 1) {
        *qx = pts[0];
        *qy = pts[1];
        return hypot(px - pts[0], py - pts[1]);
    }
    int inside = k >= 3;
    double best2 = INFINITY, bx_ = px, by_ = py;
    double ax, ay;
    int start;
    if (k >= 3) {
        ax = pts[2 * (k - 1)];
        ay = pts[2 * (k - 1) + 1];
        start = 0;
    } else {
        ax = pts[0];
        ay = pts[1];
        start = 1;
    }
    for (int q = start; q < k; q++) {
        double bx = pts[2 * q], by = pts[2 * q + 1];
        double ex = bx - ax, ey = by - ay;
        double rx = px - ax, ry = py - ay;
        if (ex * ry - ey * rx < 0.0)
            inside = 0;
        double ll = ex * ex + ey * ey;
        double t = ll <= 0.0 ? 0.0 : (rx * ex + ry * ey) / ll;
        t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
        double nqx = ax + t * ex, nqy = ay + t * ey;
        double d2 = (px - nqx) * (px - nqx) + (py - nqy) * (py - nqy);
        if (d2 < best2) {
            best2 = d2;
            bx_ = nqx;
            by_ = nqy;
        }
        ax = bx;
        ay = by;
    }
    if (inside) {
        *qx = px;
        *qy = py;
        return 0.0;
    }
    *qx = bx_;
    *qy = by_;
    return sqrt(best2);
}

/* geometry.separating_halfplane with the nearest point known: n . x <= c. */
static void separator(double px, double py, const double *pts, int k, double d, double qx,
                      double qy, double buffer, double *nx_, double *ny_, double *c_)
{
    double nx = 0.0, ny = 0.0;
    if (d > 1e-9) {
        nx = (qx - px) / d;
        ny = (qy - py) / d;
    } else {
        double best = -INFINITY;
        double ax = pts[2 * (k - 1)], ay = pts[2 * (k - 1) + 1];
        for (int q = 0; q < k; q++) {
            double bx = pts[2 * q], by = pts[2 * q + 1];
            double ex = bx - ax, ey = by - ay;
            double le = hypot(ex, ey);
            if (le > 0.0) {
                double ox = ey / le, oy = -ex / le;
                double s = ox * (px - ax) + oy * (py - ay);
                if (s > best) {
                    best = s;
                    nx = -ox;
                    ny = -oy;
                }
            }
            ax = bx;
            ay = by;
        }
    }
    double c = INFINITY;
    for (int q = 0; q < k; q++) {
        double v = nx * pts[2 * q] + ny * pts[2 * q + 1];
        if (v < c)
            c = v;
    }
    *nx_ = nx;
    *ny_ = ny;
    *c_ = c - buffer;
}

typedef struct {
    double d2;
    int j;
} order_t;

/* (d2, j) lexicographic: ties in index order, as Python's stable sort by distance */
static int before(const order_t *x, const order_t *y)
{
    return x->d2 < y->d2 || (x->d2 == y->d2 && x->j < y->j);
}

static void sift_down(order_t *h, int size, int pos)
{
    order_t item = h[pos];
    for (;;) {
        int c = 2 * pos + 1;
        if (c >= size)
            break;
        if (c + 1 < size && before(&h[c + 1], &h[c]))
            c++;
        if (!before(&h[c], &item))
            break;
        h[pos] = h[c];
        pos = c;
    }
    h[pos] = item;
}

/* Farthest distance of the polygon's vertices from p, from above: a bound for culling
 * (one sqrt; relative error far below the 1e-12 added). */
static double reach_bound(const double *poly, int k, double px, double py)
{
    double r2 = 0.0;
    for (int q = 0; q < k; q++) {
        double dx = poly[2 * q] - px, dy = poly[2 * q + 1] - py;
        double d2 = dx * dx + dy * dy;
        if (d2 > r2)
            r2 = d2;
    }
    return sqrt(r2) * (1.0 + 1e-12) + 1e-12;
}

/* The cell *cur cut, in part order, by the buffered separating half-planes (eq. 16, 17)
 * of p to the parts that can reach a cell of radius `reach` about p (as
 * cells.obstacle_halfplanes culls them: bounding circle, then nearest point; circ may
 * be NULL, no circle: moving obstacles' swept regions). Each cuts as soon as it is
 * built; a part whose separator lies beyond the cell cut so far (*shrunk, its reach, +
 * 1e-9 m) would leave every vertex in place (the clip copies a polygon no plane of it
 * crosses), so it is skipped, and the cell comes out the same as cutting by all of
 * them. The planes used are appended to planes (room for cap_planes).
 * Returns the vertex count (< 3: PE_EMPTY or PE_OVERFLOW). */
static int clip_separators(double **cur, double **nxt, int k, double px, double py, double reach,
                           double *shrunk, double buf, const double *verts, const int *offs,
                           const double *circ, int n_parts, double *planes, int *n_planes,
                           int cap_planes, int cap)
{
    for (int j = 0; j < n_parts; j++) {
        if (circ != NULL) {
            double dx = circ[3 * j] - px, dy = circ[3 * j + 1] - py, rr = circ[3 * j + 2];
            if (surely_beyond(dx, dy, reach + buf + rr) || !(hypot(dx, dy) - rr <= reach + buf))
                continue; /* the reference's cull */
            if (surely_beyond(dx, dy, *shrunk + 1e-9 + buf + rr))
                continue;
        }
        const double *pts = verts + 2 * offs[j];
        int nv = offs[j + 1] - offs[j];
        double qx, qy;
        double d = pe_point_polygon(px, py, pts, nv, &qx, &qy);
        if (d - buf > reach || d - buf > *shrunk + 1e-9)
            continue;
        if (*n_planes >= cap_planes)
            return PE_OVERFLOW;
        double *pl = planes + 3 * (*n_planes)++;
        separator(px, py, pts, nv, d, qx, qy, buf, pl, pl + 1, pl + 2);
        k = cut(cur, nxt, k, pl[0], pl[1], pl[2], cap);
        if (k < 3)
            return k < 0 ? PE_OVERFLOW : PE_EMPTY;
        *shrunk = reach_bound(*cur, k, px, py);
    }
    return k;
}

/* Robot i's safe convex cell: `box` (k_box vertices) cut by its Voronoi half-planes
 * against every other robot (buffered by r_i + margin unless `buffered` is 0 or the
 * robot is `unbuffered`; nearest first, stopping once a bisector lies beyond the
 * cell), then by the buffered separators (buffer `buf`) to the static parts (culled
 * by bounding circle) and the `extra` parts (moving obstacles' swept regions).
 *
 * pos: m robots' positions (2m), radii: m. `order` is scratch for m entries, `work`
 * for cap vertices and `planes` for cap_planes planes. The cell goes to `out` (cap
 * vertices). Returns its vertex count (>= 3), PE_EMPTY, or PE_OVERFLOW.
 * *n_sep receives the number of obstacle separators built. */
int pe_cell(const double *box, int k_box, const double *pos, const double *radii, int m, int i,
            int buffered, int unbuffered, double margin, const double *verts, const int *offs,
            const double *circ, int n_parts, const double *xverts, const int *xoffs,
            int n_xparts, double buf, void *order_, double *work, double *planes,
            int cap_planes, double *out, int cap, int *n_sep)
{
    order_t *order = order_;
    double px = pos[2 * i], py = pos[2 * i + 1];
    double ri = radii[i];
    int n_other = 0;
    *n_sep = 0;
    for (int j = 0; j < m; j++) {
        if (j == i)
            continue;
        double dx = pos[2 * j] - px, dy = pos[2 * j + 1] - py;
        order[n_other].d2 = dx * dx + dy * dy;
        order[n_other].j = j;
        n_other++;
    }
    /* nearest first through a binary heap: the scan stops after a few robots, so a
     * full sort of all m would be wasted at large m */
    for (int o = n_other / 2 - 1; o >= 0; o--)
        sift_down(order, n_other, o);
    int heap = n_other;
    if (k_box > cap)
        return PE_OVERFLOW;
    double *cur = out, *nxt = work;
    for (int q = 0; q < 2 * k_box; q++)
        cur[q] = box[q];
    int k = k_box;
    double reach = reach_of(cur, k, px, py);
    while (heap > 0) {
        int j = order[0].j;
        order[0] = order[--heap];
        sift_down(order, heap, 0);
        double qx = pos[2 * j], qy = pos[2 * j + 1];
        double d = hypot(qx - px, qy - py);
        double b = (!buffered || j == unbuffered) ? 0.0 : ri + margin;
        if (d / 2.0 - b > reach)
            break;
        double nx, ny;
        if (d < 1e-12) {
            nx = i < j ? 1.0 : -1.0;
            ny = 0.0;
        } else {
            nx = (qx - px) / d;
            ny = (qy - py) / d;
        }
        double c = nx * (px + qx) / 2.0 + ny * (py + qy) / 2.0 - b;
        k = cut(&cur, &nxt, k, nx, ny, c, cap);
        if (k < 3)
            return k < 0 ? PE_OVERFLOW : PE_EMPTY;
        reach = reach_of(cur, k, px, py);
    }
    int n_planes = 0;
    double shrunk = reach; /* the cell's reach as the separators cut it */
    if (n_parts > 0)
        k = clip_separators(&cur, &nxt, k, px, py, reach, &shrunk, buf, verts, offs, circ,
                            n_parts, planes, &n_planes, cap_planes, cap);
    if (k >= 3 && n_xparts > 0)
        k = clip_separators(&cur, &nxt, k, px, py, reach, &shrunk, buf, xverts, xoffs, NULL,
                            n_xparts, planes, &n_planes, cap_planes, cap);
    *n_sep = n_planes;
    if (k < 3)
        return k;
    if (cur != out)
        for (int q = 0; q < 2 * k; q++)
            out[q] = cur[q];
    return k;
}

static double point_segment(double px, double py, double ax, double ay, double bx, double by)
{
    double dx = bx - ax, dy = by - ay;
    double ll = dx * dx + dy * dy;
    double t = ll <= 0.0 ? 0.0 : ((px - ax) * dx + (py - ay) * dy) / ll;
    t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
    return hypot(px - (ax + t * dx), py - (ay + t * dy));
}

static double segment_polygon(double ax, double ay, double bx, double by, const double *pts,
                              int k)
{
    double dx = bx - ax, dy = by - ay, qx, qy;
    double da = pe_point_polygon(ax, ay, pts, k, &qx, &qy);
    double db = pe_point_polygon(bx, by, pts, k, &qx, &qy);
    double best = da < db ? da : db;
    if (best == 0.0)
        return 0.0;
    double cx = pts[2 * (k - 1)], cy = pts[2 * (k - 1) + 1];
    for (int q = 0; q < k; q++) {
        double x = pts[2 * q], y = pts[2 * q + 1];
        double ex = x - cx, ey = y - cy;
        double den = dx * ey - dy * ex;
        if (den != 0.0) {
            double t = ((cx - ax) * ey - (cy - ay) * ex) / den;
            double u = ((cx - ax) * dy - (cy - ay) * dx) / den;
            if (0.0 <= t && t <= 1.0 && 0.0 <= u && u <= 1.0)
                return 0.0;
        }
        double e = point_segment(cx, cy, ax, ay, bx, by);
        if (e < best)
            best = e;
        cx = x;
        cy = y;
    }
    return best;
}

/* Whether segment a-b passes within `clearance` of any part (cells.segment_blocked). */
int pe_segment_blocked(double ax, double ay, double bx, double by, const double *verts,
                       const int *offs, const double *circ, int n_parts, double clearance)
{
    double mx = 0.5 * (ax + bx), my = 0.5 * (ay + by);
    double half = 0.5 * hypot(bx - ax, by - ay);
    for (int k = 0; k < n_parts; k++) {
        double cx = circ[3 * k], cy = circ[3 * k + 1], rr = circ[3 * k + 2];
        if (surely_beyond(cx - mx, cy - my, half + clearance + rr) ||
            !(hypot(cx - mx, cy - my) - rr <= half + clearance))
            continue;
        if (point_segment(cx, cy, ax, ay, bx, by) > rr + clearance)
            continue;
        if (segment_polygon(ax, ay, bx, by, verts + 2 * offs[k], offs[k + 1] - offs[k]) <
            clearance)
            return 1;
    }
    return 0;
}

/* 5-point Gauss-Legendre on [0, 1], ascending nodes (numpy's leggauss(5) mapped, the
 * same doubles as navigation._GL). */
static const double GL_X[5] = {0.04691007703066802, 0.23076534494715845, 0.5,
                               0.7692346550528415, 0.9530899229693319};
static const double GL_W[5] = {0.11846344252809464, 0.23931433524968315, 0.28444444444444433,
                               0.23931433524968315, 0.11846344252809464};

/* Centroid of a convex CCW cell under exp(-||p - t|| / lam) (navigation.euclidean_centroid).
 * `edges` is scratch for 5k doubles. Returns 1 and the centroid in c[0..1], or 0 (None). */
int pe_euclidean_centroid(const double *cell, int k, double tx, double ty, double lam,
                          double *edges, double *c)
{
    if (k < 3)
        return 0;
    int ne = 0;
    double total = 0.0, hmin = INFINITY;
    for (int i = 0; i < k; i++) {
        int i1 = (i + 1) % k;
        double ax = cell[2 * i] - tx, ay = cell[2 * i + 1] - ty;
        double bx = cell[2 * i1] - tx, by = cell[2 * i1 + 1] - ty;
        double cross = ax * by - ay * bx;
        double sweep = atan2(cross, ax * bx + ay * by);
        double ex = bx - ax, ey = by - ay;
        double ll = ex * ex + ey * ey;
        if (ll <= 0.0 || sweep == 0.0)
            continue;
        double h = fabs(cross) / sqrt(ll);
        double t = -(ax * ex + ay * ey) / ll;
        double fx = ax + t * ex, fy = ay + t * ey;
        double tc = t > 1.0 ? 1.0 : (t < 0.0 ? 0.0 : t);
        double dseg = hypot(ax + tc * ex, ay + tc * ey);
        if (dseg < hmin)
            hmin = dseg;
        double *e = edges + 5 * ne++;
        e[0] = atan2(ay, ax);
        e[1] = sweep;
        e[2] = h;
        e[3] = atan2(fy, fx);
        e[4] = dseg;
        total += sweep;
    }
    double winding = 2.0 * M_PI * nearbyint(total / (2.0 * M_PI));
    if (ne == 0)
        return 0;
    double u_min = winding != 0.0 ? 0.0 : hmin / lam;
    double mm = 0.0, mx = 0.0, my = 0.0;
    for (int s = 0; s < ne; s++) {
        const double *e = edges + 5 * s;
        double th0 = e[0], sweep = e[1], h = e[2], thn = e[3], dseg = e[4];
        if (dseg / lam - u_min > 25.0)
            continue;
        double uh = h / lam;
        double pieces_f = ceil(fabs(sweep) * sqrt(1.0 + uh) / 1.6);
        int pieces = pieces_f < 1.0 ? 1 : (int)pieces_f;
        double dth = sweep / pieces;
        double cn = cos(thn), sn = sin(thn);
        for (int q = 0; q < pieces; q++) {
            double base = th0 + q * dth;
            for (int g = 0; g < 5; g++) {
                double th = base + GL_X[g] * dth;
                double ct = cos(th), st = sin(th); /* one sincos */
                double cc = ct * cn + st * sn;     /* cos(th - thn) */
                if (cc <= 1e-12)
                    continue;
                double u = uh / cc;
                double w = exp(u_min - u) * GL_W[g] * dth;
                mm += w * (1.0 + u);
                double r2 = w * (u * u + 2.0 * u + 2.0);
                mx += r2 * ct;
                my += r2 * st;
            }
        }
    }
    double mass = winding != 0.0 ? winding * exp(u_min) - mm : -mm;
    if (!(mass > 0.0))
        return 0;
    c[0] = tx - lam * mx / mass;
    c[1] = ty - lam * my / mass;
    return 1;
}

/* navigation.weighted_centroid: the centroid of a convex CCW cell under
 * exp(-g / scale), g the grid field (ny x nx, node (0, 0) at (x0, y0), spacing h;
 * nearest node, inf outside or blocked), by the 9-point rule on a fan of triangles.
 * `bary` (27 doubles) is the rule's table. Returns 1 and c[0..1], or 0 (None). */
int pe_grid_centroid(const double *cell, int k, const double *g, int nx, int ny, double x0,
                     double y0, double h, double scale, const double *bary, double *c)
{
    if (k < 3)
        return 0;
    double gm = INFINITY;
    double cx0 = cell[0], cy0 = cell[1];
    /* two passes: the smallest finite g first (as the reference), then the sums */
    for (int pass = 0; pass < 2; pass++) {
        double sw = 0.0, sx = 0.0, sy = 0.0;
        for (int t = 1; t < k - 1; t++) {
            double x1 = cell[2 * t], y1 = cell[2 * t + 1];
            double x2 = cell[2 * t + 2], y2 = cell[2 * t + 3];
            double a = 0.5 * fabs((x1 - cx0) * (y2 - cy0) - (y1 - cy0) * (x2 - cx0)) / 9.0;
            for (int b = 0; b < 9; b++) {
                const double *w = bary + 3 * b;
                double x = w[0] * cx0 + w[1] * x1 + w[2] * x2;
                double y = w[0] * cy0 + w[1] * y1 + w[2] * y2;
                double fx = nearbyint((x - x0) / h), fy = nearbyint((y - y0) / h);
                double gg = INFINITY;
                if (fx >= 0.0 && fx < nx && fy >= 0.0 && fy < ny)
                    gg = g[(long)fy * nx + (long)fx];
                if (!(gg < INFINITY))
                    continue;
                if (pass == 0) {
                    if (gg < gm)
                        gm = gg;
                } else {
                    double f = a * exp((gm - gg) / scale);
                    sw += f;
                    sx += f * x;
                    sy += f * y;
                }
            }
        }
        if (pass == 0 && gm == INFINITY)
            return 0;
        if (pass == 1) {
            if (!(sw > 0.0))
                return 0;
            c[0] = sx / sw;
            c[1] = sy / sw;
        }
    }
    return 1;
}

/* navigation._grid_graph's blocked mask: node (j, i) at (x0 + h i, y0 + h j) is
 * blocked (1) when it lies within `radius` of a part (distance < radius, 0 inside,
 * boundary inside), tested only inside each part's bounding box grown by radius, with
 * EdgeSet.distances' formulas. blocked: ny x nx bytes, zeroed by the caller. */
void pe_grid_mask(const double *verts, const int *offs, int n_parts, double radius, double x0,
                  double y0, double h, int nx, int ny, unsigned char *blocked)
{
    for (int k = 0; k < n_parts; k++) {
        const double *p = verts + 2 * offs[k];
        int nv = offs[k + 1] - offs[k];
        double bx0 = INFINITY, by0 = INFINITY, bx1 = -INFINITY, by1 = -INFINITY;
        for (int q = 0; q < nv; q++) {
            if (p[2 * q] < bx0)
                bx0 = p[2 * q];
            if (p[2 * q] > bx1)
                bx1 = p[2 * q];
            if (p[2 * q + 1] < by0)
                by0 = p[2 * q + 1];
            if (p[2 * q + 1] > by1)
                by1 = p[2 * q + 1];
        }
        bx0 -= radius;
        by0 -= radius;
        bx1 += radius;
        by1 += radius;
        /* searchsorted(left): the first node coordinate >= the bound */
        int i0 = 0, i1 = 0, j0 = 0, j1 = 0;
        while (i0 < nx && x0 + h * i0 < bx0)
            i0++;
        i1 = i0;
        while (i1 < nx && x0 + h * i1 < bx1)
            i1++;
        while (j0 < ny && y0 + h * j0 < by0)
            j0++;
        j1 = j0;
        while (j1 < ny && y0 + h * j1 < by1)
            j1++;
        for (int j = j0; j < j1; j++) {
            double py = y0 + h * j;
            for (int i = i0; i < i1; i++) {
                double px = x0 + h * i;
                double best2 = INFINITY, mincross = INFINITY;
                for (int q = 0; q < nv; q++) {
                    int q1 = (q + 1) % nv;
                    double ax = p[2 * q], ay = p[2 * q + 1];
                    double ex = p[2 * q1] - ax, ey = p[2 * q1 + 1] - ay;
                    double ll = ex * ex + ey * ey;
                    double inv = ll > 0.0 ? 1.0 / ll : 0.0;
                    double rx = px - ax, ry = py - ay;
                    double t = (rx * ex + ry * ey) * inv;
                    t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
                    double dx = rx - t * ex, dy = ry - t * ey;
                    double d2 = dx * dx + dy * dy;
                    if (d2 < best2)
                        best2 = d2;
                    double cr = ex * ry - ey * rx;
                    if (cr < mincross)
                        mincross = cr;
                }
                double d = mincross >= 0.0 ? 0.0 : sqrt(best2);
                if (d < radius)
                    blocked[(long)j * nx + i] = 1;
            }
        }
    }
}

/* A binary min-heap of (key, node) pairs in two arrays of `*size` entries. */
static void heap_push(double *key, int *node, long *size, double k, int v)
{
    long pos = (*size)++;
    while (pos > 0) {
        long par = (pos - 1) / 2;
        if (!(k < key[par]))
            break;
        key[pos] = key[par];
        node[pos] = node[par];
        pos = par;
    }
    key[pos] = k;
    node[pos] = v;
}

/* Drop the minimum (read key[0], node[0] first). */
static void heap_pop(double *key, int *node, long *size)
{
    long n = --(*size);
    if (n <= 0)
        return;
    double kd = key[n];
    int kn = node[n];
    long pos = 0;
    for (;;) {
        long c = 2 * pos + 1;
        if (c >= n)
            break;
        if (c + 1 < n && key[c + 1] < key[c])
            c++;
        if (!(key[c] < kd))
            break;
        key[pos] = key[c];
        node[pos] = node[c];
        pos = c;
    }
    key[pos] = kd;
    node[pos] = kn;
}

/* Dijkstra from node `source` over the 8-connected grid of free nodes (edges h and
 * h sqrt 2; a diagonal only where both orthogonal neighbours are free: no corner
 * cutting), as navigation._grid_graph + scipy's dijkstra. g: ny x nx distances [m]
 * (inf unreachable or blocked). heap: scratch of 2 * 8 * nx * ny + 8 entries
 * (doubles for keys, ints for nodes). Returns 0, or -1 when the heap overflows. */
int pe_grid_dijkstra(const unsigned char *blocked, int nx, int ny, double h, int source,
                     double *g, double *hkey, int *hnode, long cap)
{
    long n = (long)nx * ny;
    for (long q = 0; q < n; q++)
        g[q] = INFINITY;
    if (source < 0 || source >= n || blocked[source])
        return 0;
    double diag = h * sqrt(2.0);
    long size = 0;
    g[source] = 0.0;
    heap_push(hkey, hnode, &size, 0.0, source);
    static const int DI[8] = {1, -1, 0, 0, 1, -1, 1, -1};
    static const int DJ[8] = {0, 0, 1, -1, 1, 1, -1, -1};
    while (size > 0) {
        double d = hkey[0];
        int u = hnode[0];
        heap_pop(hkey, hnode, &size);
        if (d > g[u])
            continue; /* stale entry */
        int ui = u % nx, uj = u / nx;
        for (int e = 0; e < 8; e++) {
            int vi = ui + DI[e], vj = uj + DJ[e];
            if (vi < 0 || vi >= nx || vj < 0 || vj >= ny)
                continue;
            int v = vj * nx + vi;
            if (blocked[v])
                continue;
            double w = h;
            if (e >= 4) {
                if (blocked[uj * nx + vi] || blocked[vj * nx + ui])
                    continue;
                w = diag;
            }
            double nd = d + w;
            if (nd < g[v]) {
                g[v] = nd;
                if (size >= cap)
                    return -1;
                heap_push(hkey, hnode, &size, nd, v);
            }
        }
    }
    return 0;
}


/* ---------------------------------------------------------- resumable Dijkstra
 * pe_grid_dijkstra's field by a search that stops once the nodes asked for are
 * final and resumes from where it stopped.
 *
 * Every value is the same bits as pe_grid_dijkstra's: there, and here, a node's g is
 * fl(g[u] + w) for the neighbour u that minimises it among those settled before it,
 * i.e. the least left-to-right floating-point sum over all paths to it (fl(x + w) is
 * nondecreasing in x and > x), which does not depend on the order in which nodes of
 * equal or near-equal distance are settled, nor on when the search pauses.
 *
 * The queue is a bucket queue (Dial's): node v waits in bucket floor(g[v] / (h / 2)).
 * A relaxation from bucket b adds at least h, so lands in bucket b + 2 or later, never
 * in b: every node of the lowest bucket is final and may be settled in any order; the
 * live buckets span at most four, kept in PE_NB circular lists. `moves` holds each
 * node's allowed steps (pe_grid_moves). `comp`, when not NULL, labels the free nodes'
 * connected components (pe_grid_components): a free node outside the source's
 * component never gets a value (inf, as a blocked one), so asking for it needs no
 * search; without labels, asking for one runs the search to its end and sets
 * `missed` (the caller may then label the grid for its next searches). */

/* The 8 steps (di, dj) of the search; steps 4..7 are the diagonals. */
static const int PE_DI[8] = {1, -1, 0, 0, 1, -1, 1, -1};
static const int PE_DJ[8] = {0, 0, 1, -1, 1, 1, -1, -1};

/* The lowest set bit of m != 0 (its index 0..7). */
static int low_bit(unsigned m)
{
#if defined(__GNUC__)
    return __builtin_ctz(m);
#else
    int e = 0;
    while (!(m >> e & 1u))
        e++;
    return e;
#endif
}

/* The grid's allowed steps: moves[q] has bit e set when step e from free node q stays
 * in the grid and reaches a free node (a diagonal only where both orthogonal
 * neighbours are free: no corner cutting); 0 for a blocked node. pad: scratch of
 * (nx + 2) * (ny + 2) bytes. */
void pe_grid_moves(const unsigned char *blocked, int nx, int ny, unsigned char *moves,
                   unsigned char *pad)
{
    long w = nx + 2; /* pad: the free flags with a blocked border, row j at (j + 1) * w */
    for (long q = 0; q < w * (ny + 2); q++)
        pad[q] = 0;
    for (int j = 0; j < ny; j++)
        for (int i = 0; i < nx; i++)
            pad[(j + 1) * w + i + 1] = !blocked[(long)j * nx + i];
    for (int j = 0; j < ny; j++) {
        const unsigned char *f = pad + (j + 1) * w + 1;
        for (int i = 0; i < nx; i++, f++) {
            unsigned e = f[1], wst = f[-1], n = f[w], s = f[-w];
            unsigned m = e | wst << 1 | n << 2 | s << 3 | (f[w + 1] & e & n) << 4 |
                         (f[w - 1] & wst & n) << 5 | (f[-w + 1] & e & s) << 6 |
                         (f[-w - 1] & wst & s) << 7;
            moves[(long)j * nx + i] = (unsigned char)(f[0] ? m : 0u);
        }
    }
}

/* The connected components of the free nodes under `moves` (pe_grid_moves): comp[q] =
 * label >= 0 of a free node, -1 for a blocked one. queue: scratch of nx * ny ints.
 * Returns the number of components. */
int pe_grid_components(const unsigned char *blocked, const unsigned char *moves, int nx, int ny,
                       int *comp, int *queue)
{
    long off[8];
    for (int e = 0; e < 8; e++)
        off[e] = (long)PE_DJ[e] * nx + PE_DI[e];
    long n = (long)nx * ny;
    for (long q = 0; q < n; q++)
        comp[q] = -1;
    int label = 0;
    for (long s = 0; s < n; s++) {
        if (blocked[s] || comp[s] >= 0)
            continue;
        long head = 0, tail = 0;
        comp[s] = label;
        queue[tail++] = (int)s;
        while (head < tail) {
            long u = queue[head++];
            for (unsigned m = moves[u]; m; m &= m - 1) {
                long v = u + off[low_bit(m)];
                if (comp[v] < 0) {
                    comp[v] = label;
                    queue[tail++] = (int)v;
                }
            }
        }
        label++;
    }
    return label;
}

static long dijk_bucket(const pe_dijk *s, double x)
{
    return (long)(x * s->inv);
}

/* Link node v (g[v] set) into its bucket's list (at the head). */
static void dijk_link(pe_dijk *s, int v)
{
    int b = (int)(dijk_bucket(s, s->g[v]) % PE_NB);
    int first = s->head[b];
    s->next[v] = first;
    s->prev[v] = -1;
    if (first >= 0)
        s->prev[first] = v;
    s->head[b] = v;
    s->count++;
}

/* Unlink node v from its bucket's list (g[v] still the value it was linked under). */
static void dijk_unlink(pe_dijk *s, int v)
{
    int p = s->prev[v], nx = s->next[v];
    if (p >= 0)
        s->next[p] = nx;
    else
        s->head[dijk_bucket(s, s->g[v]) % PE_NB] = nx;
    if (nx >= 0)
        s->prev[nx] = p;
    s->count--;
}

/* Start the search from `source` (as pe_grid_dijkstra: nothing to search when it is
 * outside the grid or blocked). The caller sets the struct's arrays, sizes, h and
 * source. */
void pe_dijk_start(pe_dijk *s)
{
    long n = (long)s->nx * s->ny;
    for (long q = 0; q < n; q++) {
        s->g[q] = INFINITY;
        s->done[q] = 0;
    }
    for (int b = 0; b < PE_NB; b++)
        s->head[b] = -1;
    s->inv = 2.0 / s->h;
    s->count = 0;
    s->cur = 0;
    s->missed = 0;
    if (s->source < 0 || s->source >= n || s->blocked[s->source])
        return;
    s->g[s->source] = 0.0;
    dijk_link(s, s->source);
}

/* Continue until node `target` is settled (-1: until no node waits). A target the
 * search ends without reaching (outside the source's component, no labels to tell)
 * sets `missed`. */
static void dijk_run(pe_dijk *s, long target)
{
    double *g = s->g;
    unsigned char *done = s->done;
    const unsigned char *moves = s->moves;
    double h = s->h, diag = h * sqrt(2.0);
    long off[8];
    for (int e = 0; e < 8; e++)
        off[e] = (long)PE_DJ[e] * s->nx + PE_DI[e];
    while (s->count > 0 && !(target >= 0 && done[target])) {
        int b = (int)(s->cur % PE_NB);
        int u = s->head[b];
        if (u < 0) { /* the lowest bucket is empty: the next one */
            s->cur++;
            continue;
        }
        dijk_unlink(s, u);
        done[u] = 1;
        double d = g[u];
        for (unsigned m = moves[u]; m; m &= m - 1) {
            int e = low_bit(m);
            long v = u + off[e];
            double nd = d + (e >= 4 ? diag : h);
            if (nd < g[v]) {
                if (g[v] < INFINITY)
                    dijk_unlink(s, (int)v);
                g[v] = nd;
                dijk_link(s, (int)v);
            }
        }
    }
    if (target >= 0 && !done[target])
        s->missed = 1;
}

/* Whether node q's g is final: settled, blocked, outside the source's component (when
 * the labels are known), or the search has ended. */
static int dijk_final(const pe_dijk *s, long q)
{
    return s->done[q] || s->count == 0 || s->blocked[q] ||
           (s->comp != NULL && s->comp[q] != s->comp[s->source]);
}

/* Settle the `k` nodes idx[0..k-1] (row-major; negative: skipped). */
void pe_dijk_settle_nodes(pe_dijk *s, const int *idx, int k)
{
    for (int t = 0; t < k; t++) {
        long q = idx[t];
        if (q >= 0 && !dijk_final(s, q))
            dijk_run(s, q);
    }
}

/* Run the search to its end: g is then pe_grid_dijkstra's field. */
void pe_dijk_finish(pe_dijk *s)
{
    dijk_run(s, -1);
}

/* pe_grid_centroid over a search in progress: the nodes the rule reads are settled
 * first (their g final: the same sums as on the full field). Returns 1 and c[0..1],
 * or 0 (None). */
int pe_grid_centroid_search(const double *cell, int k, pe_dijk *s, double x0, double y0,
                            double scale, const double *bary, double *c)
{
    if (k < 3)
        return 0;
    int nx = s->nx, ny = s->ny;
    double h = s->h;
    double cx0 = cell[0], cy0 = cell[1];
    /* the nodes the rule reads, as pe_grid_centroid rounds them */
    for (int t = 1; t < k - 1 && s->count > 0; t++) {
        double x1 = cell[2 * t], y1 = cell[2 * t + 1];
        double x2 = cell[2 * t + 2], y2 = cell[2 * t + 3];
        for (int b = 0; b < 9; b++) {
            const double *w = bary + 3 * b;
            double x = w[0] * cx0 + w[1] * x1 + w[2] * x2;
            double y = w[0] * cy0 + w[1] * y1 + w[2] * y2;
            double fx = nearbyint((x - x0) / h), fy = nearbyint((y - y0) / h);
            if (fx >= 0.0 && fx < nx && fy >= 0.0 && fy < ny) {
                long q = (long)fy * nx + (long)fx;
                if (!dijk_final(s, q))
                    dijk_run(s, q);
            }
        }
    }
    return pe_grid_centroid(cell, k, s->g, nx, ny, x0, y0, h, scale, bary, c);
}


/* ------------------------------------------------------------------ evaders
 * The escape policies of agents/evaders.py: the same formulas and order of operations
 * as their numpy reference (the env's arrays are float64; numpy's hypot is libm's). */

/* geometry.polygon_centroid of cell (k vertices): 1 and the area centroid in c[0..1],
 * or 0 when twice the area is below 2e-12 m^2 (the caller takes the vertex mean). */
int pe_area_centroid(const double *cell, int k, double *c)
{
    double a2 = 0.0, cx = 0.0, cy = 0.0;
    for (int i = 0; i < k; i++) {
        int j = (i + 1) % k;
        double x0 = cell[2 * i], y0 = cell[2 * i + 1];
        double x1 = cell[2 * j], y1 = cell[2 * j + 1];
        double cr = x0 * y1 - x1 * y0;
        a2 += cr;
        cx += (x0 + x1) * cr;
        cy += (y0 + y1) * cr;
    }
    if (fabs(a2) < 2e-12)
        return 0;
    c[0] = cx / (3.0 * a2);
    c[1] = cy / (3.0 * a2);
    return 1;
}

/* v_max d / ||d|| (zero when ||d|| <= 1e-12): evaders._unit(d) * v_max. */
static void unit_times(double dx, double dy, double vmax, double *v)
{
    double n = hypot(dx, dy);
    if (n > 1e-12) {
        v[0] = dx / n * vmax;
        v[1] = dy / n * vmax;
    } else {
        v[0] = 0.0 * vmax;
        v[1] = 0.0 * vmax;
    }
}

/* GP: v_max away from the nearest of the n pursuers (pos rows 0..n-1, the first of
 * equally near ones), from the evader at (ex, ey). */
void pe_gp_velocity(const double *pos, int n, double ex, double ey, double vmax, double *v)
{
    int g = 0;
    double best = 0.0;
    for (int j = 0; j < n; j++) {
        double dx = pos[2 * j] - ex, dy = pos[2 * j + 1] - ey;
        double d2 = dx * dx + dy * dy;
        if (j == 0 || d2 < best || (d2 != d2 && best == best)) {
            best = d2;
            g = j;
        }
    }
    unit_times(ex - pos[2 * g], ey - pos[2 * g + 1], vmax, v);
}

/* x ** kappa as numpy's array ** python-float takes it (its fast exponents exactly). */
static double npy_scalar_power(double x, double kappa)
{
    if (kappa == 1.0)
        return x;
    if (kappa == 2.0)
        return x * x;
    if (kappa == 0.5)
        return sqrt(x);
    if (kappa == 0.0)
        return 1.0;
    if (kappa == -1.0)
        return 1.0 / x;
    return pow(x, kappa);
}

/* PFP: v_max along sum_j k_e (p_e - p_j) / max(||p_e - p_j||, 1e-9)^kappa
 * + c (p_e - o), over the n pursuers (pos rows 0..n-1, summed in row order). */
void pe_pfp_velocity(const double *pos, int n, double ex, double ey, double k_e, double kappa,
                     double c, double ox, double oy, double vmax, double *v)
{
    double sx = 0.0, sy = 0.0;
    for (int j = 0; j < n; j++) {
        double rx = ex - pos[2 * j], ry = ey - pos[2 * j + 1];
        double d = hypot(rx, ry);
        d = d > 1e-9 || d != d ? d : 1e-9; /* np.maximum: NaN propagates */
        double p = npy_scalar_power(d, kappa);
        double tx = k_e * rx / p, ty = k_e * ry / p;
        if (j == 0) {
            sx = tx;
            sy = ty;
        } else {
            sx += tx;
            sy += ty;
        }
    }
    sx = sx + c * (ex - ox);
    sy = sy + c * (ey - oy);
    unit_times(sx, sy, vmax, v);
}

/* MCP: the velocity [m/s] from (px, py) toward (cx, cy) at v_max, landing on it when it
 * is nearer than a step dt. */
void pe_toward(double px, double py, double cx, double cy, double vmax, double dt, double *v)
{
    double dx = cx - px, dy = cy - py;
    double dist = hypot(dx, dy);
    double s = vmax * dt;
    double step = dist < s ? dist : s;
    if (dist > 1e-12) {
        double k = step / (dist * dt);
        v[0] = dx * k;
        v[1] = dy * k;
    } else {
        v[0] = 0.0;
        v[1] = 0.0;
    }
}

/* evaders.safe_velocity's region: the box p_i +- step cut by robot i's Voronoi
 * half-planes against robots 0..m-1 buffered by radii[i] + margin (the other evaders)
 * and by the separators (buf) to the parts; q = its point nearest (tx, ty). Returns the
 * region's vertex count (0: empty, q untouched) or PE_OVERFLOW. */
int pe_safe_point(double step, double tx, double ty, const double *pos, const double *radii,
                  int m, int i, double margin, const double *verts, const int *offs,
                  const double *circ, int n_parts, const double *xverts, const int *xoffs,
                  int n_xparts, double buf, void *order_, double *work, double *planes,
                  int cap_planes, double *out, int cap, int *n_sep, double *q)
{
    double px = pos[2 * i], py = pos[2 * i + 1];
    double box[8] = {px - step, py - step, px + step, py - step,
                     px + step, py + step, px - step, py + step};
    int k = pe_cell(box, 4, pos, radii, m, i, 1, -1, margin, verts, offs, circ, n_parts, xverts,
                    xoffs, n_xparts, buf, order_, work, planes, cap_planes, out, cap, n_sep);
    if (k > 0)
        pe_point_polygon(tx, ty, out, k, q, q + 1);
    return k;
}

/* MCP (eq. 20): the velocity [m/s] toward the area centroid of robot i's Voronoi cell
 * among robots 0..m-1 (unbuffered) in `box` (4 vertices), cut by the separators (buf)
 * to the parts; the robots' cell alone when they cut it away. As
 * evaders.CentroidEvader's reference: v_max toward it, landing on it within a step dt.
 * The cell goes to out, its vertex count to *k_out. Returns 1 (v set), PE_EMPTY (no
 * cell), PE_OVERFLOW, or PE_DEGENERATE (no area: the caller takes its vertex mean). */
#define PE_DEGENERATE (-2)
int pe_mcp_velocity(const double *box, const double *pos, const double *radii, int m, int i,
                    const double *verts, const int *offs, const double *circ, int n_parts,
                    const double *xverts, const int *xoffs, int n_xparts, double buf,
                    double vmax, double dt, void *order_, double *work, double *planes,
                    int cap_planes, double *out, int cap, int *n_sep, int *k_out, double *v)
{
    int k = pe_cell(box, 4, pos, radii, m, i, 0, -1, 0.0, verts, offs, circ, n_parts, xverts,
                    xoffs, n_xparts, buf, order_, work, planes, cap_planes, out, cap, n_sep);
    if (k == PE_EMPTY) /* obstacles may have cut it away: then the robots' cell alone */
        k = pe_cell(box, 4, pos, radii, m, i, 0, -1, 0.0, verts, offs, circ, 0, xverts, xoffs,
                    0, 0.0, order_, work, planes, cap_planes, out, cap, n_sep);
    *k_out = k > 0 ? k : 0;
    if (k <= 0)
        return k;
    double c[2];
    if (!pe_area_centroid(out, k, c))
        return PE_DEGENERATE;
    pe_toward(pos[2 * i], pos[2 * i + 1], c[0], c[1], vmax, dt, v);
    return 1;
}

/* ------------------------------------------------------------------ evaders, batched
 * One evader's Random / GP / PFP step in N worlds at once (agents/evaders.py's
 * EvaderBatch): per world the same functions as the one-world act (pe_gp_velocity,
 * pe_pfp_velocity), the safe step where nothing is within reach, and the command as
 * agents.base.velocity_action takes it, so the bits are act's. */

#define PE_SPLIT 134217729.0 /* 2^27 + 1: Veltkamp's split of a double into two halves */

/* a * b (*p) and its exact rounding error (*err), by Dekker's product. */
static void two_prod(double a, double b, double *p, double *err)
{
    double ab = a * b;
    double t = PE_SPLIT * a;
    double ah = t - (t - a), al = a - ah;
    t = PE_SPLIT * b;
    double bh = t - (t - b), bl = b - bh;
    *err = ((ah * bh - ab) + ah * bl + al * bh) + al * bl;
    *p = ab;
}

/* Python's math.hypot(x, y) (CPython 3.8+'s vector_norm: a power-of-two scale, exact
 * squares, a compensated sum and one correction step), the operations of
 * pursuit_env.geometry.py_hypot. Subnormal magnitudes (below 2^-1021) take libm's
 * hypot: exact only where it matters here, the comparison with 1. */
static double py_hypot2(double x, double y)
{
    double ax = fabs(x), ay = fabs(y);
    if (isinf(ax) || isinf(ay))
        return INFINITY;
    if (ax != ax || ay != ay)
        return NAN;
    double big = ax > ay ? ax : ay;
    if (big == 0.0)
        return 0.0;
    if (big < 0x1p-1021)
        return hypot(ax, ay);
    int e;
    frexp(big, &e);
    double scale = ldexp(1.0, -e);
    double csum = 1.0, frac1 = 0.0, frac2 = 0.0, hi, lo, s;
    const double v[2] = {ax, ay};
    for (int q = 0; q < 2; q++) {
        double xs = v[q] * scale;
        two_prod(xs, xs, &hi, &lo);
        s = csum + hi;
        frac2 = frac2 + ((csum - s) + hi);
        frac1 = frac1 + lo;
        csum = s;
    }
    double h = sqrt(csum - 1.0 + (frac1 + frac2));
    two_prod(-h, h, &hi, &lo);
    s = csum + hi;
    frac2 = frac2 + ((csum - s) + hi);
    frac1 = frac1 + lo;
    csum = s;
    double xc = csum - 1.0 + (frac1 + frac2);
    h = h + xc / (2.0 * h);
    return h / scale;
}

/* math.hypot as py_hypot2, for the tests. */
double pe_py_hypot(double x, double y)
{
    return py_hypot2(x, y);
}

/* x rounded to float32 (to nearest), as a double. Through a volatile: GCC 12's SLP
 * vectoriser at -O2 drops a plain (double)(float) round trip of two neighbouring
 * stores (checked on 12.2: no conversion is emitted). */
static double to_float32(double x)
{
    volatile float f = (float)x;
    return (double)f;
}

/* agents.base.velocity_action of a single integrator: (vx, vy) [m/s] over vmax onto the
 * unit disk, rounded to float32 (returned as doubles in u[0..1]). */
static void unit_disk(double vx, double vy, double vmax, double *u)
{
    double ux = vx / vmax, uy = vy / vmax;
    double nr = py_hypot2(ux, uy);
    if (nr > 1.0) {
        ux = ux / nr;
        uy = uy / nr;
    }
    u[0] = to_float32(ux);
    u[1] = to_float32(uy);
}

/* Evader `e` (robot row) of N worlds of R robots (rows 0..n-1 the pursuers, n..R-1 the
 * evaders). pos: N x R x 2 [m]; present: N x R (0: out of play, left out as the view
 * leaves it out); live: N (0: the world's row of cmd is zeros, nothing else is done);
 * odist: N x P [m], the evader's centre distance to each obstacle part.
 *
 * kind 0: the desired velocity is given in vel (Random); 1: GP, 2: PFP (k_e, kappa, c,
 * origin (ox, oy) [m]) from the pursuers in play, at vmax [m/s]. The safe step
 * (evaders.safe_velocity): with no obstacle part (P == 0) and no other evader in play,
 * the velocity as it is; where every part's distance less `buf` and every other evader
 * in play's half distance less `buf` exceed `reach` [m] (nothing can cut the step's
 * region), the velocity of the step to p + v dt; else flag[k] = 2 and vel holds the
 * desired velocity for the caller's exact safe step. Done worlds (flag 1) get their
 * command in cmd (N x 2, velocity_action's bits), others zeros. `scratch`: room for
 * 2n doubles (the pursuers in play, packed). Returns how many worlds are flagged 2. */
int pe_evader_batch(int kind, int N, int R, int n, int e, const double *pos,
                    const unsigned char *present, const unsigned char *live,
                    const double *odist, int P, double vmax, double dt, double buf,
                    double reach, double k_e, double kappa, double c, double ox, double oy,
                    double *scratch, double *vel, unsigned char *flag, double *cmd)
{
    int n_exact = 0;
    for (int k = 0; k < N; k++) {
        double *u = cmd + 2 * k, *v = vel + 2 * k;
        u[0] = 0.0;
        u[1] = 0.0;
        flag[k] = 0;
        if (!live[k])
            continue;
        const double *w = pos + (long)2 * R * k;
        const unsigned char *in = present + (long)R * k;
        double ex = w[2 * e], ey = w[2 * e + 1];
        if (kind != 0) {
            const double *pp = w;
            int np_ = n;
            for (int j = 0; j < n; j++) {
                if (!in[j]) { /* a pursuer out of play: pack those in play */
                    np_ = 0;
                    for (int q = 0; q < n; q++)
                        if (in[q]) {
                            scratch[2 * np_] = w[2 * q];
                            scratch[2 * np_ + 1] = w[2 * q + 1];
                            np_++;
                        }
                    pp = scratch;
                    break;
                }
            }
            if (kind == 1) {
                if (np_ == 0) {
                    v[0] = 0.0;
                    v[1] = 0.0;
                } else {
                    pe_gp_velocity(pp, np_, ex, ey, vmax, v);
                }
            } else {
                pe_pfp_velocity(pp, np_, ex, ey, k_e, kappa, c, ox, oy, vmax, v);
            }
        }
        int others = 0, far = 1;
        for (int q = 0; q < P && far; q++)
            if (!(odist[(long)P * k + q] - buf > reach))
                far = 0;
        for (int j = n; j < R; j++) {
            if (j == e || !in[j])
                continue;
            others = 1;
            if (far && !(hypot(w[2 * j] - ex, w[2 * j + 1] - ey) / 2.0 - buf > reach))
                far = 0;
        }
        if (!far) {
            flag[k] = 2;
            n_exact++;
            continue;
        }
        double sx = v[0], sy = v[1];
        if (P > 0 || others) { /* the region's nearest point to the target is the target */
            sx = (ex + v[0] * dt - ex) / dt;
            sy = (ey + v[1] * dt - ey) / dt;
        }
        flag[k] = 1;
        unit_disk(sx, sy, vmax, u);
    }
    return n_exact;
}
