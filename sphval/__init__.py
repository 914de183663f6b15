"""sphval: validation and benchmark suite for two-fluid (liquid + dust) SPH.

The numerical core is a C99 library (``csrc/``) driven through cffi; this package
composes scenes, runs cases and writes reports.  Importing the package does not load
the compiled core: the public names below are resolved on first use.

>>> import sphval
>>> scene = sphval.prepare("sedimentation", {"rows": 10, "t_end": 0.02})
>>> result = sphval.run(scene, threads=1)
>>> result.summary["status"], result.summary["passed"]
('ok', False)
>>> import tempfile, pathlib
>>> folder = sphval.save(result, pathlib.Path(tempfile.mkdtemp()) / "run")
>>> sphval.is_complete(folder)
True

(``passed`` is False here: 0.02 s is far too short for the layer to settle to v_ref.)
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import Any

__version__ = "0.1.0"

#: public name -> the module that defines it (imported on first access, so that
#: ``import sphval`` stays cheap and the package itself depends on nothing above it at
#: import time)
_PUBLIC = {
    "prepare": "sphval.api", "run": "sphval.api",
    "save": "sphval.output", "is_complete": "sphval.output", "OutputError": "sphval.output",
    "RunResult": "sphval.run", "check_report": "sphval.check",
    "SphvalError": "sphval.core", "UnstableError": "sphval.core",
    "SceneError": "sphval.model",
}

__all__ = ["__version__", *_PUBLIC]


def __getattr__(name: str) -> Any:
    """The public API (:data:`__all__`), imported from its module on first access."""
    if name in _PUBLIC:
        value = getattr(importlib.import_module(_PUBLIC[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'sphval' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)


class _Package(types.ModuleType):
    """The package's module type: ``sphval.run`` is the function :func:`sphval.api.run`,
    also after the submodule ``sphval.run`` is imported (the import system would otherwise
    bind the submodule to that attribute; the submodule stays ``sys.modules["sphval.run"]``
    and ``from sphval.run import run_scene`` works as before)."""

    @property
    def run(self) -> Any:
        """:func:`sphval.api.run`."""
        return importlib.import_module("sphval.api").run

    @run.setter
    def run(self, value: Any) -> None:
        pass  # the import system binding the submodule sphval.run: the function stays


sys.modules[__name__].__class__ = _Package
