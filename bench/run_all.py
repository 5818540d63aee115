"""Run every benchmark and write BENCHMARKS.md from their result files.

    make bench            # or: python bench/run_all.py [--quick]
    python bench/run_all.py --collect     # only rebuild BENCHMARKS.md from bench/results/
"""
import os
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
    ('bench_data.py', 'data.md', []),
    ('compensator.py', 'compensator.md', []),          # about 20 minutes of real time (issue 12)
    ('standard_robot_time.py', 'standard_robot_time.md', []),   # about 15-30 minutes (issue 12 §2, §2b)
    ('fleet.py', 'fleet.md', []),                      # about 20 minutes (issue 13, the fleet)
    ('fleet.py', 'fleet_rtf2.md', ['--name', 'fleet_rtf2', '--rtf', '2', '--arms', '1', '2', '4']),  # about 20 minutes
    ('reliability.py', 'reliability.md', []),          # a few minutes (issue 15)
]

INTRO = """# Benchmarks

Every figure below comes from `make bench` (`python bench/run_all.py`), which
runs the scripts in `bench/` and collects their result files from
`bench/results/`.  Each table names the machine it ran on.  Ratios are measured
side by side in one run; absolute rates on this shared 2-core machine are noisy.
"""


def main():
    quick = '--quick' in sys.argv
    os.makedirs(RESULTS, exist_ok=True)
    for script, _, args in ([] if '--collect' in sys.argv else BENCHES):
        cmd = [sys.executable, os.path.join(HERE, script)] + args + (['--quick'] if quick and script == 'bench_arm.py' else [])
        print('[bench]', ' '.join(cmd), flush=True)
        subprocess.run(cmd, check=True, cwd=ROOT)
    parts = [INTRO]
    for _, result, _ in BENCHES:
        with open(os.path.join(RESULTS, result)) as f:
            text = f.read()
        # each result file starts with a '# Title'; nest it and its sections under this page
        parts.append('\n'.join('#' + line if line.startswith('#') else line for line in text.splitlines()))
    with open(os.path.join(ROOT, 'BENCHMARKS.md'), 'w') as f:
        f.write('\n\n'.join(p.strip() for p in parts) + '\n')
    print('wrote BENCHMARKS.md')


if __name__ == '__main__':
    main()
