"""ipp: informative path planning on a Rust core.

* ``ipp.kriging.OrdinaryKriging``: PyKrige's ``OrdinaryKriging`` calls
  (same signature, defaults and results) at Rust speed.
* ``ipp.env.PlannerSelectionEnv``: the paper's planner-selection task as a
  Gymnasium environment (``gymnasium.make("ipp/PlannerSelection-v0")``).
* ``ipp.datasets.load``: a dataset folder's fields and splits as numpy
  arrays.

``ipp.env`` needs Gymnasium (``pip install "./crates/python[env]"``); the
rest needs only numpy.
"""

from importlib.metadata import PackageNotFoundError, version as _version

from . import datasets, kriging

try:
    __version__ = _version("ipp")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"

__all__ = ["datasets", "kriging", "__version__"]
