"""The live progress line of a batch on a terminal.

``[17/24] 15 done, 1 up to date, 1 failed, about 6 s left`` rewritten in place
on one line; the time left is the remaining stages at the rate stages have
completed on the cluster so far. Nothing is drawn when the stream is not a
terminal.
"""

import time


class Progress:
    """Counts stages as they complete and redraws one line.

    Parameters
    ----------
    total : int
        Stages in the batch.
    stream : file
        Where the line goes (stderr); nothing is drawn unless it is a terminal.
    """

    def __init__(self, total, stream):
        self.total, self.stream = total, stream
        self.enabled = bool(getattr(stream, "isatty", lambda: False)())
        self.counts = {"done": 0, "up-to-date": 0, "failed": 0}
        self.remote = 0
        self.started = None

    def running(self):
        """The cluster starts working now: the rate is measured from here."""
        self.started = time.monotonic()
        self._draw("starting workers")

    def update(self, outcome):
        """One more stage is over."""
        self.counts[outcome.status] += 1
        if outcome.where != "client":
            self.remote += 1
        self._draw()

    def left(self):
        """Estimated seconds until the last stage completes, or None before any rate."""
        done = sum(self.counts.values())
        if self.started is None or self.remote == 0 or done >= self.total:
            return None
        rate = self.remote / max(time.monotonic() - self.started, 1e-9)
        return (self.total - done) / rate

    def line(self, note=None):
        """The text of the line."""
        done = sum(self.counts.values())
        parts = [f"{self.counts['done']} done", f"{self.counts['up-to-date']} up to date",
                 f"{self.counts['failed']} failed"]
        left = self.left()
        tail = note or (f"about {left:.0f} s left" if left is not None else "")
        return f"[{done}/{self.total}] " + ", ".join(parts) + (f", {tail}" if tail else "")

    def _draw(self, note=None):
        if self.enabled:
            self.stream.write(f"\r\033[K{self.line(note)}")
            self.stream.flush()

    def close(self):
        """Clear the line (it is drawn again on the next update)."""
        if self.enabled:
            self.stream.write("\r\033[K")
            self.stream.flush()
