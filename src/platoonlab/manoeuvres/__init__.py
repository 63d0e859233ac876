"""Platoons that change: lanes, membership during a run, and manoeuvre protocols over the
beacon channel (docs/manoeuvres.md)."""

from .builtins import ATTACK_NAMES, NAMES, builtin
from .loop import ManoeuvreResult, simulate
from .setup import Manoeuvre, Setup

__all__ = ["ATTACK_NAMES", "NAMES", "builtin", "Manoeuvre", "ManoeuvreResult", "Setup", "simulate"]
