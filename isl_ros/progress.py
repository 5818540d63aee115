"""Progress of long commands (``learn``, ``batch``, ``fit``, benchmarks): a bar on a terminal, lines in a log.

``Progress(total, desc, unit)`` decides how to show itself:

* **bar** -- the output is a terminal: a ``tqdm`` bar with count, rate and ETA,
  redrawn in place at most every 0.25 s, with the caller's status after it;
* **lines** -- the output is not a terminal (a log file, CI) or ``quiet`` is
  given: one plain line every ``interval`` seconds (default 10), plus the first
  and the last, each with the same count, rate, ETA and status;
* **off** -- nothing at all.

The environment variable ``ISL_PROGRESS`` (``bar``, ``lines``, ``off``) overrides
the automatic choice, and ``ISL_PROGRESS_INTERVAL`` (seconds) the time between plain lines.  Typical use::

    with Progress(total=budget, desc='learn', unit='samples', quiet=args.quiet) as bar:
        ...
        bar.set(samples_so_far, f'train {err:.3f} mm')     # absolute count, or
        bar.update(1)                                       # an increment
        bar.note('relations discovered: 7')                  # a line that does not break the bar
"""
import os
import sys
import time

MODES = ('bar', 'lines', 'off')
DEFAULT_INTERVAL = 10.0       # s between plain lines
LINE_FORMAT = '{desc}: {percentage:3.0f}% {n_fmt}/{total_fmt} [{elapsed}<{remaining}, {rate_fmt}{postfix}]'
LINE_FORMAT_OPEN = '{desc}: {n_fmt}{unit} [{elapsed}, {rate_fmt}{postfix}]'


def choose_mode(stream, quiet=False, mode=None):
    """'bar', 'lines' or 'off': explicit ``mode``, else $ISL_PROGRESS, else lines if quiet or not a TTY."""
    mode = mode or os.environ.get('ISL_PROGRESS', '').strip().lower() or None
    if mode is not None:
        if mode not in MODES:
            raise ValueError(f"progress mode must be one of {', '.join(MODES)}, got {mode!r}")
        return mode
    isatty = getattr(stream, 'isatty', None)
    return 'lines' if quiet or not (isatty and isatty()) else 'bar'


def _postfix(info):
    if not info:
        return ''
    if isinstance(info, dict):
        return ', '.join(f'{k} {v}' for k, v in info.items())
    return str(info)


class Progress:
    """A progress display; see the module docstring.  ``total`` None = unknown (no percentage or ETA)."""

    def __init__(self, total=None, desc='', unit='it', *, quiet=False, mode=None, stream=None,
                 interval=DEFAULT_INTERVAL, clock=time.monotonic):
        self.stream = sys.stderr if stream is None else stream
        self.mode = choose_mode(self.stream, quiet, mode)
        self.total, self.desc, self.unit = total, desc, unit
        env = os.environ.get('ISL_PROGRESS_INTERVAL', '').strip()
        self.interval, self.clock = float(env) if env else float(interval), clock
        self.n, self.info = 0, ''
        self.lines = 0                    # plain lines written
        self._t0 = clock()
        self._last_line = self._last_n = None
        self._bar = None
        self._closed = False
        if self.mode == 'bar':
            from tqdm import tqdm
            self._bar = tqdm(total=total, desc=desc, unit=' ' + unit if unit else 'it', file=self.stream,
                             dynamic_ncols=True, mininterval=0.25, smoothing=0.1, leave=True)

    # ------------------------------------------------------------ counting
    def update(self, n=1, info=None):
        """Add ``n`` to the count (and set the status shown after it)."""
        self.set(self.n + n, info)

    def set(self, done, info=None, total=None):
        """Set the count to ``done`` (and the status, and a new total if given)."""
        if total is not None:
            self.total = total
            if self._bar is not None:
                self._bar.total = total
        if info is not None:
            self.info = _postfix(info)
        delta, self.n = done - self.n, done
        if self._bar is not None:
            if info is not None:
                self._bar.set_postfix_str(self.info, refresh=False)
            self._bar.update(delta)
        elif self.mode == 'lines':
            now = self.clock()
            if self._last_line is None or now - self._last_line >= self.interval:
                self._line(now)

    def note(self, text):
        """A line of its own (above the bar on a terminal, in the log otherwise)."""
        if self.mode == 'off':
            return
        if self._bar is not None:
            self._bar.write(str(text), file=self.stream)
        else:
            print(text, file=self.stream, flush=True)

    # ------------------------------------------------------------ output
    def format(self, now=None):
        """The current status as one line (count, percentage, elapsed, ETA, rate, status)."""
        from tqdm import tqdm
        elapsed = (self.clock() if now is None else now) - self._t0
        fmt = LINE_FORMAT if self.total else LINE_FORMAT_OPEN
        return tqdm.format_meter(self.n, self.total or None, elapsed, prefix=self.desc,
                                 unit=' ' + self.unit if self.unit else 'it', bar_format=fmt,
                                 postfix=self.info or None)

    def _line(self, now):
        self._last_line, self._last_n = now, self.n
        self.lines += 1
        print(self.format(now), file=self.stream, flush=True)

    def close(self):
        if self._closed:
            return
        self._closed = True
        if self._bar is not None:
            self._bar.close()
        elif self.mode == 'lines' and (self._last_line is None or self._last_n != self.n):
            self._line(self.clock())             # the final state, unless the last line showed it

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def track(iterable, total=None, desc='', unit='it', **kwargs):
    """Iterate with a :class:`Progress` (total from ``len()`` when it has one)."""
    if total is None and hasattr(iterable, '__len__'):
        total = len(iterable)
    with Progress(total, desc, unit, **kwargs) as bar:
        for item in iterable:
            yield item
            bar.update(1)
