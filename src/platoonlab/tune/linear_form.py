"""The linear form's public import path for controller components (docs/extending.md); it lives
in analysis/linear_form.py, where both `tune` and `certify` read it."""

from ..analysis.linear_form import LinearForm

__all__ = ["LinearForm"]
