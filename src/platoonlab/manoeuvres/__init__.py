"""Platoons that change: lanes, membership during a run, and manoeuvre protocols over the
beacon channel (docs/manoeuvres.md)."""

from .builtins import NAMES, builtin
from .loop import ManoeuvreResult, simulate
from .setup import Manoeuvre, Setup

__all__ = ["NAMES", "builtin", "Manoeuvre", "ManoeuvreResult", "Setup", "simulate"]
