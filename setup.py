"""Build hook: cffi compiles the C core (csrc/) into sphval._core.

All metadata lives in pyproject.toml; setuptools needs this file only because
cffi's ``cffi_modules`` keyword has no pyproject equivalent.
"""

from setuptools import setup

setup(cffi_modules=["sphval/_build.py:ffibuilder"])
