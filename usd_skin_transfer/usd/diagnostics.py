"""USD's own diagnostics routed to our log instead of raw stderr."""

import contextlib
import logging

from pxr import UsdUtils


@contextlib.contextmanager
def usd_diagnostics_logged(logger_name="usd_skin_transfer.usd"):
    """Collect USD's warnings and status messages in the block; log them at INFO when it ends.

    Our errors already name the prim and the problem; USD's C++ warnings about
    the same input would otherwise print, twice, around that one line (shown
    with ``--debug``).

    Parameters
    ----------
    logger_name : str
        Logger that receives them.
    """
    delegate = UsdUtils.CoalescingDiagnosticDelegate()
    try:
        yield
    finally:
        usd_log = logging.getLogger(logger_name)
        for diagnostic in delegate.TakeUncoalescedDiagnostics():
            usd_log.info("USD: %s", diagnostic.commentary)
