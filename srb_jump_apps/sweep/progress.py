"""Progress of a sweep on stderr: done/total, rate, ETA, failures so far.

On a terminal one line is redrawn in place (at most 10 times a second); otherwise (a log file,
a pipe) a plain line is printed when a case finishes, at most once a second, and at the end.
Messages printed through `message()` (the failed cases and their reproduction commands) clear
the bar first, so they never mix with it.
"""

import sys
import time

BAR_WIDTH = 24
REDRAW_S = 0.1
PLAIN_EVERY_S = 1.0


def _clock(seconds):
    if seconds is None or seconds != seconds or seconds == float("inf"):
        return "--:--"
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


class Progress:
    """Counts finished cases of this run (plus `done` ones found when resuming)."""

    def __init__(self, total, done=0, failures=0, stream=None, out=None, enabled=True):
        """Track `total` cases, of which `done` (with `failures`) finished before this run."""
        self.total, self.done, self.failures = int(total), int(done), int(failures)
        self.start_done = self.done
        self.stream = stream if stream is not None else sys.stderr
        self.out = out if out is not None else sys.stdout
        self.enabled = enabled
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.monotonic()
        self._last = 0.0
        self._drawn = False

    @property
    def rate(self):
        """Cases per second in this run (None before the first)."""
        n = self.done - self.start_done
        elapsed = time.monotonic() - self.t0
        return n / elapsed if n and elapsed > 0 else None

    def line(self):
        """The progress text."""
        rate = self.rate
        left = self.total - self.done
        eta = left / rate if rate else None
        share = self.done / self.total if self.total else 1.0
        filled = int(round(BAR_WIDTH * share))
        bar = "#" * filled + "." * (BAR_WIDTH - filled)
        rate_text = f"{rate:.2f} cases/s" if rate else "- cases/s"
        return (f"[{bar}] {self.done}/{self.total} {100 * share:3.0f}% {rate_text} "
                f"ETA {_clock(eta)} failures {self.failures}")

    def update(self, success):
        """One more case finished."""
        self.done += 1
        self.failures += 0 if success else 1
        self._draw()

    def message(self, text):
        """Print a line on `out` without tearing the bar."""
        self._clear()
        print(text, file=self.out, flush=True)
        if self.tty:
            self._draw(force=True)

    def finish(self, note=""):
        """Final state, on a line of its own."""
        if not self.enabled:
            return
        self._clear()
        print(self.line() + (f" {note}" if note else ""), file=self.stream, flush=True)

    def _draw(self, force=False):
        if not self.enabled:
            return
        now = time.monotonic()
        if self.tty:
            if force or now - self._last >= REDRAW_S:
                self.stream.write("\r\x1b[K" + self.line())
                self.stream.flush()
                self._drawn = True
                self._last = now
        elif self.done == self.total and not force:
            return  # finish() prints the last line
        elif force or now - self._last >= PLAIN_EVERY_S:
            if self.done > self.start_done:
                print(self.line(), file=self.stream, flush=True)
            self._last = now

    def _clear(self):
        if self.tty and self._drawn:
            self.stream.write("\r\x1b[K")
            self.stream.flush()
            self._drawn = False
