"""The schema of each kind's scenario files, by the name in a file's ``kind``.

What a kind does (build, run, report) is registered in :mod:`platoonlab.kinds`, which sits
above the scenario package; this is what a file of each kind holds, all the loader needs
(tests/kinds holds the two registries to the same names)."""

from __future__ import annotations

from ..core.errors import InputError

DEFAULT_KIND = "platoon"
KIND_NAMES = ("platoon", "junction", "manoeuvre")


def schema_of(name, field: str = "kind", source: str | None = None) -> type:
    """The pydantic model of ``name``'s scenario files; an unknown name is InputError naming ``field``."""
    if not isinstance(name, str) or name not in KIND_NAMES:
        raise InputError(f"unknown kind {name!r}; expected one of {', '.join(KIND_NAMES)}", source=source, field=field)
    if name == "junction":
        from .junction import JunctionScenario

        return JunctionScenario
    if name == "manoeuvre":
        from .manoeuvre import ManoeuvreScenario

        return ManoeuvreScenario
    from .schema import Scenario

    return Scenario
