"""What the command line shows on stderr: its log lines, and the live line per garment.

Library code only logs (``logging.getLogger(__name__)``); the command line decides what
a user sees. Warnings and errors print as ``usdskintransfer: WARNING: <prim>: ...``;
``--quiet`` keeps the errors, ``--debug`` shows everything. On a terminal, one line is
rewritten in place as garments are bound (``[3/5] </Char/Shirt>: inpainting``).
"""

import logging
import sys


class ProgressHandler(logging.Handler):
    """One rewritten stderr line: ``[i/n] <garment>: <stage>``.

    Garment records carry ``progress=(i, n)``; the transfer's stage records carry
    ``stage`` and refine the current garment's line.
    """

    def __init__(self, stream):
        super().__init__(logging.INFO)
        self.stream = stream
        self.current = ""
        self.addFilter(lambda record: hasattr(record, "progress") or hasattr(record, "stage"))

    def emit(self, record):
        if hasattr(record, "progress"):
            i, n = record.progress
            self.current = f"[{i}/{n}] {record.getMessage()}"
            line = self.current
        else:
            line = f"{self.current}: {record.stage}"
        self.stream.write(f"\r\033[K{line}")
        self.stream.flush()

    def clear(self):
        self.stream.write("\r\033[K")
        self.stream.flush()


def configure_logging(prog, package_name, args, per_garment=True):
    """Route the package's log records to stderr as the command line shows them.

    Parameters
    ----------
    prog : str
        The command's name, which starts every line (``usdskintransfer: WARNING: ...``).
    package_name : str
        The logger whose records are shown (the package's).
    args : argparse.Namespace
        ``debug`` (everything, with tracebacks) and ``quiet`` (errors only).
    per_garment : bool
        Draw the live ``[i/n]`` line (on a terminal, unless quiet or debugging).

    Returns
    -------
    ProgressHandler or None
        The live line's handler, to clear before the summaries.
    """
    level = logging.DEBUG if args.debug else logging.ERROR if args.quiet else logging.WARNING
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter(f"{prog}: %(levelname)s: %(message)s"))
    handler.addFilter(lambda record: not (hasattr(record, "progress") or hasattr(record, "stage"))
                      or args.debug)
    package = logging.getLogger(package_name)
    package.handlers[:] = [handler]
    package.setLevel(logging.DEBUG if args.debug else logging.INFO)
    handler.setLevel(level)
    package.propagate = False
    progress = None
    if per_garment and not args.quiet and not args.debug and sys.stderr.isatty():
        progress = ProgressHandler(sys.stderr)
        package.addHandler(progress)
    return progress
