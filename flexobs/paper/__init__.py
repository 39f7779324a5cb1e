"""The paper's two examples, and their reproduction: runs, Figs. 1-3 and a summary table.

- :mod:`.examples`: Example 1 (the elastic pendulum) and Example 2 (the PUMA 560) with exactly
  the paper's parameters (also reachable as ``flexobs.examples``);
- :mod:`.reproduce`: every run in parallel processes, saved as it arrives;
- :mod:`.summary`: error norms and fitted rates;
- :mod:`.figures`: Figs. 1-3 with matplotlib.
"""

from . import examples, figures, reproduce, summary

__all__ = ["examples", "figures", "reproduce", "summary"]
