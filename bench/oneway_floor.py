"""How far the one-way flow's speed goals (issue 16) sit above the floor this machine allows.

Reads three measured result files, runs nothing itself:

* ``bench/results/learning_oneway_TASK.json`` (``bench_learning.py``): the plain loop's and the
  live graph's babbling rates (medians; "after" = the code measured);
* ``bench/results/transport.json`` (``bench_transport.py``): what one message round trip costs
  beyond the work, in one process and across two (the arm-like case: 1.3 ms of work per side);
* ``bench/results/flow_profile.json`` (``bench_flow_profile.py``): the learner's update per
  sample in the plain loop, which the learner node does once more in one process.

Per sample, the live graph needs at least the plain loop's work plus one message round trip
(the arm's settle request and its reply, Alg. 1 l. 13-20) and, in one process, the learner
node's own update of the same sample.  Floor = that sum; room = goal - floor: the time per
sample left for everything else rclpy does (taking and deserialising messages, the callbacks,
encoding and checking rows).  A negative room: the goal lies below the floor.

    python bench/oneway_floor.py
"""
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..'))

TASKS = ('2r_6x3', '3r_17x11', '4r_16x16x2.5')
WORK_MS = 1.3                 # the transport row that models the arm's settle (bench_transport --work)
IN_PROCESS_GOAL = 1.3         # issue 16: in one process within 1.3x of the plain loop, every robot
ACROSS_GOAL = 1.6             # across processes within 1.6x for the 3R and the 4R
ACROSS_2R_MS = 1.0            # the 2R: as close as the one remaining round trip allows (about 1 ms)


def _load(name):
    with open(os.path.join(HERE, 'results', name)) as f:
        return json.load(f)


def transport_overhead(doc, way):
    rows = [r for r in doc['rows'] if r['way'] == way and abs(r['work_ms'] - WORK_MS) < 1e-6]
    if not rows:
        raise SystemExit(f'transport.json has no row {way!r} with {WORK_MS} ms of work: run bench/bench_transport.py')
    return rows[0]['overhead_ms']


def median_rate(doc, learner, way, code):
    for r in doc['rows']:
        if r['learner'] == learner and r['way'] == way and r['code'] == code:
            return r['median_samples_per_s']
    return None


def floor_rows(flow, transport, oneway):
    """The table's rows from the three kinds of result file (``oneway``: task -> its learning_oneway doc)."""
    one = transport_overhead(transport, 'ROS 2, one process')
    two = transport_overhead(transport, 'ROS 2, two processes')
    update = {(r['task'], r['learner']): r['plain']['learner update'] for r in flow['rows']}
    rows = []
    for task in TASKS:
        doc = oneway[task]
        for learner in ('trig', 'llm'):
            plain = 1e3 / median_rate(doc, learner, 'plain', 'plain')
            live = {way: median_rate(doc, learner, way, 'after') for way in ('in-process', 'processes')}
            goal_in = IN_PROCESS_GOAL * plain
            floor_in = plain + one + update[(task, learner)]
            goal_x = plain + ACROSS_2R_MS if task.startswith('2r') else ACROSS_GOAL * plain
            floor_x = plain + two
            rows.append({'task': task, 'learner': learner, 'plain_ms': plain,
                         'in_process': {'goal_ms': goal_in, 'floor_ms': floor_in, 'room_ms': goal_in - floor_in,
                                        'floor_ratio': floor_in / plain, 'goal_ratio': IN_PROCESS_GOAL,
                                        'measured_ms': 1e3 / live['in-process'],
                                        'measured_ratio': 1e3 / live['in-process'] / plain},
                         'processes': {'goal_ms': goal_x, 'floor_ms': floor_x, 'room_ms': goal_x - floor_x,
                                       'floor_ratio': floor_x / plain, 'goal_ratio': goal_x / plain,
                                       'measured_ms': 1e3 / live['processes'],
                                       'measured_ratio': 1e3 / live['processes'] / plain}})
    return rows, one, two


def table(rows):
    head = ('| task | learner | plain [ms/sample] | way | goal [ms] (ratio) | floor [ms] (ratio) | room = goal - floor '
            '[ms] | measured [ms] (ratio) |')
    lines = [head, '|---|---|---|---|---|---|---|---|']
    for r in rows:
        for way, label in (('in_process', 'one process'), ('processes', 'processes')):
            w = r[way]
            lines.append(f"| {r['task']} | {r['learner']} | {r['plain_ms']:.2f} | {label} | {w['goal_ms']:.2f} "
                         f"({w['goal_ratio']:.2f}) | {w['floor_ms']:.2f} ({w['floor_ratio']:.2f}) | "
                         f"{w['room_ms']:+.2f} | {w['measured_ms']:.2f} ({w['measured_ratio']:.2f}) |")
    return '\n'.join(lines) + '\n'


def main(argv=None):
    flow, transport = _load('flow_profile.json'), _load('transport.json')
    oneway = {t: _load(f'learning_oneway_{t}.json') for t in TASKS}
    rows, one, two = floor_rows(flow, transport, oneway)
    from isl_ros.results import write_result
    sources = {'transport': transport['date'], 'flow_profile': flow['date'],
               **{f'learning_oneway_{t}': doc['date'] for t, doc in oneway.items()}}
    write_result(os.path.join(HERE, 'results', 'oneway_floor'),
                 {'round_trip_overhead_one_process_ms': one, 'round_trip_overhead_two_processes_ms': two,
                  'work_per_side_ms': WORK_MS, 'sources_dated': sources}, rows,
                 title="The one-way flow's speed goals against this machine's floor",
                 notes=('Per sample, wall ms.  plain = 1000 / the plain loop\'s median rate; floor = plain + one '
                        f'message round trip beyond its work (transport.json, {WORK_MS} ms of work per side: '
                        f'{one:.3f} ms in one process, {two:.3f} ms across two), and in one process also the '
                        'learner node\'s own update of the sample (flow_profile.json, the plain loop\'s "learner '
                        'update", CPU ms).  room = goal - floor, what is left per sample for all of rclpy\'s '
                        'message handling and the nodes\' glue; negative: the goal is below the floor.  measured = '
                        'the live graph\'s median rate ("after").'),
                 table=table(rows))
    print(table(rows))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
