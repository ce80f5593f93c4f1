"""Builds the compiled cell geometry (agents/_kernel.c) through cffi.

The rest of the package metadata lives in pyproject.toml.
"""

from setuptools import setup

setup(cffi_modules=["agents/_kernel_build.py:ffi"])
