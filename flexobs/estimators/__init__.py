"""State estimators for elastic-joint robots.

- :mod:`.gains`: the free design choices of observer (10) and the matrices conditions (17)
  derive from them;
- :mod:`.observer`: observer (10) of the paper, as a right-hand side that any integrator (an ODE
  solver, a sampled-data update, a pass over a log) can use;
- :mod:`.literal`: the same observer written term by term, the benchmark baseline and an
  independent check.
"""

from .gains import EXAMPLE2_CASES, ObserverGains, ObserverMatrices
from .literal import LiteralObserver
from .observer import Observer

__all__ = ["EXAMPLE2_CASES", "LiteralObserver", "Observer", "ObserverGains", "ObserverMatrices"]
