"""sphval: validation and benchmark suite for two-fluid (liquid + dust) SPH.

The numerical core is a C99 library (``csrc/``) driven through cffi; this package
composes scenes, runs cases and writes reports.  Importing the package does not load
the compiled core; :mod:`sphval.core` does.
"""

__version__ = "0.1.0"
