"""The core's warnings name the garment they are about.

The numeric core knows arrays, not prims, so a warning such as "a region of 157 points
could not be factored as it is" would leave a TD to guess which garment of a wardrobe it
meant. While :func:`naming_garment` is active, every warning the core logs starts with the
garment's ``<path>``, as every message of the tool does. The path is held in a context
variable, so garments transferred in several threads at once each name their own.
"""

import contextlib
import contextvars
import functools
import logging
import pkgutil
from pathlib import Path

from ..errors import prim_message

_CORE = "usd_skin_transfer.core"
_garment_path = contextvars.ContextVar("garment_path", default=None)


class _NamingFilter(logging.Filter):
    """Prefixes a warning with the garment being transferred in this context, if any."""

    def filter(self, record):
        path = _garment_path.get()
        if path is not None and record.levelno >= logging.WARNING:
            message = record.getMessage()
            if not message.startswith("<"):
                record.msg, record.args = prim_message(path, message), ()
        return True


_NAMING = _NamingFilter()


def _module_names(directory, prefix):
    """Dotted names of every module and package under ``directory``, none of them imported."""
    for info in pkgutil.iter_modules([str(directory)], prefix):
        yield info.name
        if info.ispkg:
            yield from _module_names(Path(directory) / info.name.rpartition(".")[2], info.name + ".")


@functools.cache
def _filter_the_core():
    """Put the naming filter on the logger of every core module, once, made now if need be.

    A logger's filters see only its own records, and a module imported later gets the
    logger made here, filter and all, from ``logging.getLogger(__name__)``.
    """
    for name in (_CORE, *_module_names(Path(__file__).parent.parent / "core", _CORE + ".")):
        logging.getLogger(name).addFilter(_NAMING)


@contextlib.contextmanager
def naming_garment(path):
    """Within the block, the core's warnings start with ``<path>: ``.

    Parameters
    ----------
    path : str or Sdf.Path
        The garment prim being transferred.
    """
    _filter_the_core()
    token = _garment_path.set(str(path))
    try:
        yield
    finally:
        _garment_path.reset(token)


__all__ = ["naming_garment"]
