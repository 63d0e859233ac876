"""Gain synthesis for certified delay margins and string stability (docs/tune.md).

Modules, one job each: linear_form (what a controller is, linearized), exact (margins and the
grid-free string test), families (which gains a scenario's controller has), objectives (what a
trial measures), search (scipy's differential evolution, the Pareto front), verify (the
independent checks), report (the page), run (the command's pipeline).
"""

from ..analysis.linear_form import LinearForm

__all__ = ["LinearForm"]
