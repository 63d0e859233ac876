"""The built-in manoeuvre scenarios (scenario/library/*.toml, ``kind = "manoeuvre"``) as
loop set-ups: join-back, join-middle, leave-middle, split, merge, platoon-lane-change, each
nominal and at 10 % loss."""

from __future__ import annotations

NAMES = ("join-back", "join-back-lossy", "join-middle", "join-middle-lossy", "leave-middle", "leave-middle-lossy", "split",
         "split-lossy", "merge", "merge-lossy", "platoon-lane-change", "platoon-lane-change-lossy")
# Forged manoeuvre messages, each refused by a check of the protocol or discarded by the
# detector's isolation of its sender (docs/manoeuvres.md).
ATTACK_NAMES = ("attack-fake-join-request", "attack-replayed-accept", "attack-fake-gap-ready",
                "attack-request-after-split")


def builtin(name: str, overrides=()):
    """The :class:`~platoonlab.manoeuvres.setup.Setup` of built-in ``name``, with ``a.b=value`` overrides."""
    from ..scenario.load import load
    from .kind import setup_of

    return setup_of(load(name, list(overrides)).scenario)
