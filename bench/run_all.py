"""Run every benchmark and write BENCHMARKS.md from their result files.

    make bench            # or: python bench/run_all.py [--quick]
    python bench/run_all.py --collect     # only rebuild BENCHMARKS.md from bench/results/ and bench/notes/

BENCHMARKS.md is generated, never edited by hand: it is ``collect()``, the parts of ``PAGE`` in
order, each a result file of ``bench/results/`` (a ``Result``, its headings nested and each
declared with ``<!-- results: ... -->``, see ``isl_ros/results.py``) or a hand-written section
of ``bench/notes/`` (a ``Notes`` file, with its own headings and declarations).  To change the
page, change a notes file or rerun a benchmark, then ``--collect``; ``tests/test_results.py``
checks that the page is exactly ``collect()`` and that each number it quotes is in its files.
"""
import os
import re
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
RESULTS = os.path.join(HERE, 'results')

BENCHES = [
    ('bench_arm.py', 'arm.md', []),
    ('bench_transport.py', 'transport.md', []),
    ('bench_learning.py', 'learning.md', []),
    ('bench_learning.py', 'learning_3r_17x11.md', ['--samples', '3000', '--task', '3r_17x11']),
    ('bench_learning.py', 'learning_4r_16x16x2.5.md', ['--samples', '2000', '--task', '4r_16x16x2.5']),
    ('bench_trig_update.py', 'trig_update.md', []),   # seconds (issue 16: the trig update, kernel by kernel)
    ('oneway_floor.py', 'oneway_floor.md', []),        # reads result files only (issue 16: goals against the floor)
    ('bench_data.py', 'data.md', []),
    ('compensator.py', 'compensator.md', []),          # about 20 minutes of real time (issue 12)
    ('standard_robot_time.py', 'standard_robot_time.md', []),   # about 15-30 minutes (issue 12 §2, §2b)
    ('fleet.py', 'fleet.md', []),                      # about 20 minutes (issue 13, the fleet)
    ('fleet.py', 'fleet_rtf2.md', ['--name', 'fleet_rtf2', '--rtf', '2', '--arms', '1', '2', '4']),  # about 20 minutes
    ('reliability.py', 'reliability.md', []),          # a few minutes (issue 15)
]

NOTES = os.path.join(HERE, 'notes')


class Result:
    """A generated section: ``bench/results/NAME`` nested so its title is a heading of ``level``.

    ``preface``: a notes file (no heading of its own) printed under the title, before the
    result's own text.  The collector writes a ``<!-- results: ... -->`` declaration under
    every heading of the result (its .md, and its .json where there is one).
    """

    def __init__(self, name, level=2, preface=None):
        self.name, self.level, self.preface = name, level, preface


class Notes:
    """A hand-written section: ``bench/notes/NAME``, copied as it is (its own headings and declarations)."""

    def __init__(self, name):
        self.name = name


# The page, in order: what BENCHMARKS.md is built from, and nothing else.
PAGE = [
    Notes('intro.md'),
    Result('arm.md'),
    Result('transport.md'),
    Result('learning.md', preface='learning_2r_6x3.md'),
    Result('learning_3r_17x11.md', preface='learning_3r_17x11.md'),
    Result('learning_4r_16x16x2.5.md', preface='learning_4r_16x16x2.5.md'),
    Notes('oneway.md'),
    Result('learning_oneway_2r_6x3.md', level=3),
    Result('learning_oneway_3r_17x11.md', level=3),
    Result('learning_oneway_4r_16x16x2.5.md', level=3),
    Result('flow_profile.md', level=3, preface='flow_profile.md'),
    Result('trig_update.md', level=3, preface='trig_update.md'),
    Result('oneway_floor.md', level=3, preface='oneway_floor.md'),
    Notes('oneway_analysis.md'),
    Notes('payload.md'),
    Result('data.md'),
    Result('compensator.md'),
    Result('standard_robot_time.md'),
    Notes('fleet.md'),
    Notes('fleet_quiet.md'),
    Result('fleet_quiet.md', level=4),
    Notes('fleet_shared.md'),
    Result('fleet_shared.md', level=4),
    Notes('fleet_before.md'),
    Result('fleet.md', level=4),
    Result('fleet_rtf2.md', level=4),
    Result('reliability.md'),
]


def _read(path):
    with open(path) as f:
        return f.read().strip()


def _declaration(name, results=RESULTS):
    """``<!-- results: bench/results/X.md bench/results/X.json -->`` (the .json only if committed)."""
    stem = name[:-len('.md')]
    files = [f'bench/results/{name}'] + ([f'bench/results/{stem}.json']
                                         if os.path.isfile(os.path.join(results, stem + '.json')) else [])
    return f'<!-- results: {" ".join(files)} -->'


def result_section(part, results=RESULTS, notes=NOTES):
    """A result file as a section of the page: headings nested to ``part.level``, each declared."""
    lines = _read(os.path.join(results, part.name)).splitlines()
    declaration, out, first = _declaration(part.name, results), [], True
    for line in lines:
        if line.startswith('#'):
            out += ['#' * (part.level - 1) + line, '', declaration]
            if first and part.preface:
                out += ['', _read(os.path.join(notes, part.preface))]
            first = False
            continue
        out.append(line)
    return '\n'.join(out)


def collect(page=PAGE, results=RESULTS, notes=NOTES):
    """The text of BENCHMARKS.md, built from ``page``'s result and notes files (nothing written)."""
    parts = [result_section(p, results, notes) if isinstance(p, Result) else _read(os.path.join(notes, p.name))
             for p in page]
    text = '\n\n'.join(p.strip() for p in parts) + '\n'
    return re.sub(r'\n{3,}', '\n\n', text)


def main():
    quick = '--quick' in sys.argv
    os.makedirs(RESULTS, exist_ok=True)
    for script, _, args in ([] if '--collect' in sys.argv else BENCHES):
        cmd = [sys.executable, os.path.join(HERE, script)] + args + (['--quick'] if quick and script == 'bench_arm.py' else [])
        print('[bench]', ' '.join(cmd), flush=True)
        subprocess.run(cmd, check=True, cwd=ROOT)
    with open(os.path.join(ROOT, 'BENCHMARKS.md'), 'w') as f:
        f.write(collect())
    print('wrote BENCHMARKS.md')


if __name__ == '__main__':
    main()
