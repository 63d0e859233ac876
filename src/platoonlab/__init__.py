"""platoonlab: design, simulate, certify and attack-test cooperative driving controllers.

Public API (explicit re-exports; importing platoonlab has no side effects and loads no
plotting, solver or SUMO library). The names load on first use (PEP 562), so that the
command line starts, and answers Ctrl-C, before numpy is imported; the version too, so that
importing the package reads no other file before the command line's handlers are in place.
"""

#: public name -> (module, attribute)
_EXPORTS = {
    "__version__": ("._version", "__version__"),
    "Model": (".core.model", "Model"),
    "SimResult": (".core.model", "SimResult"),
    "simulate": (".engine", "simulate"),
    "InputError": (".core.errors", "InputError"),
    "PlatoonlabError": (".core.errors", "PlatoonlabError"),
    "RunKey": (".core.rng", "RunKey"),
    "run_keys": (".core.rng", "run_keys"),
    "build_model": (".kinds", "build"),
    "get_kind": (".kinds", "get_kind"),
    "kind_names": (".kinds", "kind_names"),
    "execute": (".run.pipeline", "execute"),
    "run_scenario": (".run.pipeline", "run_scenario"),
    "load": (".scenario.load", "load"),
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    try:
        module, attr = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'platoonlab' has no attribute {name!r}") from None
    from importlib import import_module  # here: the command line's first milliseconds import nothing more

    value = getattr(import_module(module, __name__), attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
