"""The core's warnings name the garment they are about.

The numeric core knows arrays, not prims, so a warning such as "a region of 157 points
could not be factored as it is" would leave a TD to guess which garment of a wardrobe it
meant. While :func:`naming_garment` is active, every warning the core logs starts with the
garment's ``<path>``, as every message of the tool does. The path is held in a context
variable, so garments transferred in several threads at once each name their own.
"""

import contextlib
import contextvars
import logging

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


def _core_loggers():
    """Every logger of the core created so far; a logger's filters see only its own records."""
    names = [name for name in logging.root.manager.loggerDict if name == _CORE or name.startswith(_CORE + ".")]
    return [logging.getLogger(name) for name in names]


@contextlib.contextmanager
def naming_garment(path):
    """Within the block, the core's warnings start with ``<path>: ``.

    Parameters
    ----------
    path : str or Sdf.Path
        The garment prim being transferred.
    """
    for logger in _core_loggers():
        if _NAMING not in logger.filters:
            logger.addFilter(_NAMING)
    token = _garment_path.set(str(path))
    try:
        yield
    finally:
        _garment_path.reset(token)


__all__ = ["naming_garment"]
