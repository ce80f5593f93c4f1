"""cffi build script of ``agents._ckernel`` (the controllers' compiled geometry, ``_kernel.c``).

``setup.py`` names it in ``cffi_modules``, so ``pip install`` compiles it; run it
directly (``python agents/_kernel_build.py``) to rebuild in place after editing the C.
"""

from __future__ import annotations

from pathlib import Path

from cffi import FFI

HERE = Path(__file__).resolve().parent

CDEF = """
double pe_point_polygon(double px, double py, const double *pts, int k, double *qx, double *qy);
int pe_cell(const double *box, int k_box, const double *pos, const double *radii, int m, int i,
            int buffered, int unbuffered, double margin, const double *verts, const int *offs,
            const double *circ, int n_parts, const double *xverts, const int *xoffs,
            int n_xparts, double buf, void *order_, double *work, double *planes,
            int cap_planes, double *out, int cap, int *n_sep);
int pe_segment_blocked(double ax, double ay, double bx, double by, const double *verts,
                       const int *offs, const double *circ, int n_parts, double clearance);
int pe_euclidean_centroid(const double *cell, int k, double tx, double ty, double lam,
                          double *edges, double *c);
int pe_grid_centroid(const double *cell, int k, const double *g, int nx, int ny, double x0,
                     double y0, double h, double scale, const double *bary, double *c);
void pe_grid_mask(const double *verts, const int *offs, int n_parts, double radius, double x0,
                  double y0, double h, int nx, int ny, unsigned char *blocked);
int pe_grid_dijkstra(const unsigned char *blocked, int nx, int ny, double h, int source,
                     double *g, double *hkey, int *hnode, long cap);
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
void pe_grid_moves(const unsigned char *blocked, int nx, int ny, unsigned char *moves,
                   unsigned char *pad);
int pe_grid_components(const unsigned char *blocked, const unsigned char *moves, int nx, int ny,
                       int *comp, int *queue);
void pe_dijk_start(pe_dijk *s);
void pe_dijk_settle_nodes(pe_dijk *s, const int *idx, int k);
void pe_dijk_finish(pe_dijk *s);
int pe_grid_centroid_search(const double *cell, int k, pe_dijk *s, double x0, double y0,
                            double scale, const double *bary, double *c);
int pe_area_centroid(const double *cell, int k, double *c);
void pe_gp_velocity(const double *pos, int n, double ex, double ey, double vmax, double *v);
void pe_pfp_velocity(const double *pos, int n, double ex, double ey, double k_e, double kappa,
                     double c, double ox, double oy, double vmax, double *v);
void pe_toward(double px, double py, double cx, double cy, double vmax, double dt, double *v);
int pe_safe_point(double step, double tx, double ty, const double *pos, const double *radii,
                  int m, int i, double margin, const double *verts, const int *offs,
                  const double *circ, int n_parts, const double *xverts, const int *xoffs,
                  int n_xparts, double buf, void *order_, double *work, double *planes,
                  int cap_planes, double *out, int cap, int *n_sep, double *q);
int pe_mcp_velocity(const double *box, const double *pos, const double *radii, int m, int i,
                    const double *verts, const int *offs, const double *circ, int n_parts,
                    const double *xverts, const int *xoffs, int n_xparts, double buf,
                    double vmax, double dt, void *order_, double *work, double *planes,
                    int cap_planes, double *out, int cap, int *n_sep, int *k_out, double *v);
double pe_py_hypot(double x, double y);
int pe_evader_batch(int kind, int N, int R, int n, int e, const double *pos,
                    const unsigned char *present, const unsigned char *live,
                     const double *odist, int P, double vmax, double dt, double buf,
                     double reach, double k_e, double kappa, double c, double ox, double oy,
                     double *scratch, double *vel, unsigned char *flag, double *cmd);
"""

ffi = FFI()
ffi.cdef(CDEF)
ffi.set_source(
    "agents._ckernel",
    (HERE / "_kernel.c").read_text(),
    # no fused multiply-add: the C must round exactly as the Python reference does
    extra_compile_args=["-O2", "-ffp-contract=off", "-std=c99", "-D_DEFAULT_SOURCE"],
    libraries=["m"],
)

if __name__ == "__main__":
    import os

    os.chdir(HERE.parent)  # the repository root: the module lands in agents/
    ffi.compile(verbose=False)
