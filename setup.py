"""Builds the two compiled geometry kernels through cffi.

The env's (pursuit_env/_kernel.c) and the controllers' (agents/_kernel.c).
The rest of the package metadata lives in pyproject.toml. Without a working C compiler
the install still succeeds (with a warning) and the controllers run the plain-Python
reference of the same geometry, several times slower (see agents/kernel.py and
pursuit_env/geometry.py).
"""

from setuptools import setup
from setuptools.command.build_ext import build_ext
from setuptools.errors import CCompilerError, CompileError, ExecError, FileError, PlatformError


class OptionalBuildExt(build_ext):
    """build_ext that warns instead of failing when the C extension cannot be built."""

    def build_extension(self, ext):  # noqa: D102
        try:
            super().build_extension(ext)
        except (CCompilerError, CompileError, ExecError, PlatformError, OSError) as exc:
            print(f"WARNING: could not build {ext.name} ({exc}); using the pure-Python path")
            self._failed = [*getattr(self, "_failed", []), ext.name]

    def copy_extensions_to_source(self):  # noqa: D102
        try:
            super().copy_extensions_to_source()
        except FileError:  # the extension that failed to build has nothing to copy
            if not getattr(self, "_failed", None):
                raise


setup(
    cffi_modules=["pursuit_env/_kernel_build.py:ffi", "agents/_kernel_build.py:ffi"],
    cmdclass={"build_ext": OptionalBuildExt},
)
