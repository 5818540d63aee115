"""Progress: a bar with rate and ETA on a terminal, a plain line every few seconds in a log."""
import io

import pytest

from isl_ros.progress import Progress, choose_mode, track


class Terminal(io.StringIO):
    def isatty(self):
        return True


class FakeClock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t


def test_a_log_gets_a_line_every_interval_with_rate_and_eta(monkeypatch):
    monkeypatch.delenv('ISL_PROGRESS', raising=False)
    log, clock = io.StringIO(), FakeClock()
    with Progress(total=40000, desc='learn', unit='samples', stream=log, interval=10.0, clock=clock) as bar:
        assert bar.mode == 'lines'
        for k in range(1, 40001):                 # 150 s of work, one update per sample
            clock.t += 150.0 / 40000
            bar.set(k, info={'error': f'{1.0 / k:.3g} mm'})
    lines = log.getvalue().splitlines()
    assert 15 <= len(lines) <= 17, lines           # the first, one per 10 s, the last
    assert all(line.startswith('learn: ') and 'samples/s' in line for line in lines)
    assert '<' in lines[1] and 'error' in lines[1], lines[1]            # elapsed<remaining
    assert lines[-1].startswith('learn: 100% 40000/40000') and '02:30<00:00' in lines[-1]
    assert '\r' not in log.getvalue()


def test_a_terminal_gets_a_bar_and_quiet_gets_lines(monkeypatch):
    monkeypatch.delenv('ISL_PROGRESS', raising=False)
    term = Terminal()
    with Progress(total=50, desc='fit', unit='msgs', stream=term) as bar:
        assert bar.mode == 'bar'
        for _ in range(50):
            bar.update(1, 'pairs 3')
        bar.note('a note above the bar')
    out = term.getvalue()
    assert '\r' in out and '|' in out and '50/50' in out and 'msgs/s' in out and 'pairs 3' in out
    assert 'a note above the bar' in out
    assert Progress(total=5, stream=Terminal(), quiet=True).mode == 'lines'


def test_mode_overrides_and_unknown_totals(monkeypatch):
    monkeypatch.setenv('ISL_PROGRESS', 'off')
    log = io.StringIO()
    with Progress(total=3, stream=log) as bar:
        bar.update(3)
        bar.note('hidden')
    assert log.getvalue() == ''
    monkeypatch.setenv('ISL_PROGRESS', 'lines')
    assert choose_mode(Terminal()) == 'lines'
    monkeypatch.setenv('ISL_PROGRESS', 'fancy')
    with pytest.raises(ValueError, match='progress mode'):
        choose_mode(io.StringIO())
    monkeypatch.delenv('ISL_PROGRESS')
    log = io.StringIO()
    assert list(track(iter(range(4)), desc='read', unit='msgs', stream=log)) == [0, 1, 2, 3]
    assert log.getvalue().splitlines()[-1].startswith('read: 4 msgs [')      # no total: count, no ETA
