"""Progress shown to a person: a count of finished points (grids) and a one-line status (the
solver's iterations), on a stream (stderr), drawn with tqdm.

The caller decides what is shown (this module never reads a command line): ``enabled=False``
(``-q``, or the Python API's default) shows nothing and does not import tqdm; ``terminal``
(default: the stream's ``isatty()``) picks a bar redrawn in place with ``\\r`` on a terminal,
or plain lines, one per change, with no ``\\r``, when the stream is a file or a pipe.

tqdm, not rich (both well kept): tqdm imports faster than ``rich.progress``
(``python -X importtime``, docs/benchmarks.md) and is one small package; it is imported only
when progress is shown. tqdm formats the line (``tqdm.format_meter``: counts, elapsed time, ETA from the rate
of the points finished here, not of those resumed from a file) and redraws the bar.
"""

from __future__ import annotations

import os
import sys
import time

GRID_FORMAT = ("{desc}: {n_fmt}/{total_fmt} points ({percentage:.0f}%){postfix}, "
               "{elapsed} elapsed, ETA {remaining}")
BAR_FORMAT = ("{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} points{postfix} "
              "[{elapsed}<{remaining}]")


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):      # no isatty, or a closed file
        return False


def _width(stream):
    """tqdm's options for the terminal's size: follow it, or 80 x 24 when the terminal reports
    none (a pseudo-terminal of size 0, where tqdm would hide the bar)."""
    try:
        size = os.get_terminal_size(stream.fileno())
        if size.columns > 0 and size.lines > 0:
            return dict(dynamic_ncols=True)
    except (AttributeError, ValueError, OSError):
        pass
    return dict(ncols=80, nrows=24)


class CountProgress:
    """``done/total`` points finished and how many failed, on ``stream`` (default stderr).

    Monotone: ``update(done, failed)`` never shows fewer points than it showed before (a
    count that goes down, e.g. a part file read while a worker writes it, is held at the
    highest seen), so the count is of finished points whatever order the workers finish in.
    ``enabled=False`` shows nothing; ``terminal`` (default ``stream.isatty()``): a bar redrawn
    in place, else one plain line (``\\n``-ended, no ``\\r``) each time the count changes.
    """

    def __init__(self, total: int, *, stream=None, enabled: bool = True, terminal=None,
                 label: str = "grid"):
        self.total = int(total)
        self.stream = sys.stderr if stream is None else stream
        self.enabled = bool(enabled)
        self.terminal = _is_terminal(self.stream) if terminal is None else bool(terminal)
        self.label = label
        self.done = self.failed = None       # the highest counts shown
        self.initial = None                  # the first count (resumed points: not in the rate)
        self.t0 = time.monotonic()
        self._bar = None
        self._meter = None

    def update(self, done: int, failed: int = 0):
        """Show ``done`` finished points of which ``failed`` failed (held monotone)."""
        if not self.enabled:
            return
        done = min(int(done), self.total)
        if self.done is not None:
            done, failed = max(done, self.done), max(int(failed), self.failed)
        if (done, failed) == (self.done, self.failed):
            return
        self.done, self.failed = done, int(failed)
        postfix = f", {self.failed} failed"
        if self.terminal:
            if self._bar is None:
                from tqdm import tqdm
                self.initial = done
                self._bar = tqdm(total=self.total, initial=done, desc=self.label,
                                 file=self.stream, bar_format=BAR_FORMAT, leave=True,
                                 postfix=postfix[2:], mininterval=0, **_width(self.stream))
                return
            self._bar.set_postfix_str(postfix[2:], refresh=False)
            self._bar.update(done - self._bar.n)
            self._bar.refresh()
            return
        if self._meter is None:
            from tqdm import tqdm
            self._meter = tqdm.format_meter
            self.initial = done
        line = self._meter(done, self.total, time.monotonic() - self.t0, prefix=self.label,
                           bar_format=GRID_FORMAT, postfix=postfix[2:], initial=self.initial)
        self.stream.write(line + "\n")
        self.stream.flush()

    __call__ = update

    def close(self):
        """End the display (the terminal bar's last state stays on its line)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None


class StatusLine:
    """A one-line status (``progress(text)``: the solver's level and iteration), redrawn in
    place on a terminal; nothing when ``enabled`` is false or the stream is not a terminal
    (a status redrawn at every iteration has no place in a log file). ``done()`` clears it."""

    def __init__(self, stream=None, enabled: bool = True, terminal=None):
        self.stream = sys.stderr if stream is None else stream
        if terminal is None:
            terminal = _is_terminal(self.stream)
        self.enabled = bool(enabled) and bool(terminal)
        self._bar = None

    def __call__(self, text: str):
        if not self.enabled:
            return
        if self._bar is None:
            from tqdm import tqdm
            self._bar = tqdm(total=None, file=self.stream, bar_format="[{elapsed}] {desc}",
                             desc=text[:90], leave=False, mininterval=0,
                             **_width(self.stream))
            return
        self._bar.set_description_str(text[:90], refresh=True)

    def done(self):
        """Clear the status line."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
