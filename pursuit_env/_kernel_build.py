"""cffi build script of ``pursuit_env._ckernel`` (the env's compiled geometry, ``_kernel.c``).

``setup.py`` names it in ``cffi_modules``, so ``pip install`` compiles it; run it
directly (``python pursuit_env/_kernel_build.py``) to rebuild in place after editing the C.
"""

from __future__ import annotations

from pathlib import Path

from cffi import FFI

HERE = Path(__file__).resolve().parent

CDEF = """
void pe_edge_distances(const double *pts, int a, int p, int k, const double *ax,
                       const double *ay, const double *ex, const double *ey,
                       const double *inv_ll, double *dist, double *near);
void pe_encode(const double *flat, const intptr_t *gh, int a, int width, const intptr_t *rows,
               const double *pos, const double *odist, const double *onear, int n_parts,
               int take, double sensing, int col, float *out);
int pe_hull_distances(const double *pts, int n, const intptr_t *ev, int m, double eps,
                      intptr_t *order, double *hull, double *de);
"""

ffi = FFI()
ffi.cdef(CDEF)
ffi.set_source(
    "pursuit_env._ckernel",
    (HERE / "_kernel.c").read_text(),
    # no fused multiply-add: the C must round exactly as the Python reference does
    extra_compile_args=["-O2", "-ffp-contract=off", "-std=c99", "-D_DEFAULT_SOURCE"],
    libraries=["m"],
)

if __name__ == "__main__":
    import os

    os.chdir(HERE.parent)  # the repository root: the module lands in pursuit_env/
    ffi.compile(verbose=False)
