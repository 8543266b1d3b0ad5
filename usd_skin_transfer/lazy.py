"""Module attributes that load on first access (PEP 562), for the package ``__init__`` files.

A package that lists its public names here imports the modules behind them only
when a name is first used, so importing the package stays cheap (no USD, no libigl).
"""

import importlib


def lazy_attributes(module_globals, homes):
    """``(__getattr__, __dir__)`` for a module whose names in ``homes`` load on first access.

    Parameters
    ----------
    module_globals : dict
        The module's ``globals()``.
    homes : dict
        Public name -> the dotted name of the module that defines it.

    Returns
    -------
    (callable, callable)
        Assign them to the module's ``__getattr__`` and ``__dir__``.
    """
    module = module_globals["__name__"]

    def __getattr__(name):
        if name in homes:
            return getattr(importlib.import_module(homes[name]), name)
        raise AttributeError(f"module {module!r} has no attribute {name!r}")

    def __dir__():
        return sorted(set(module_globals) | set(homes))

    return __getattr__, __dir__
