"""``learn --payload-change SAMPLES:KG``: the arm picks up a payload while it learns, and how fast the model recovers.

After SAMPLES learning samples the arm's ``payload`` parameter is set to KG through the arm
node's parameter service (``<arm>/set_parameters``, what ``ros2 param set /arm payload KG``
does).  The learning curve is judged with the payload the arm carried when each point's
samples were taken (the evaluation side: :class:`isl_ros.evaluation.Evaluator` with that
payload), densely for a while after the change, and the final model with the final payload.
``adaptation.samples_to_recover`` in metrics.json: the learning samples after the change
until the error over all targets (training and testing, as ``meets_paper``) is back at or
under the row's paper figures; null if it never is.  Nothing here reaches the learning side:
the learner and the babbler only see the arm change.
"""
import csv
import json
import os
import time

from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from std_msgs.msg import Float64MultiArray

from isl_ros import wire

DENSE_EVERY = 5          # samples between learning-curve points after the change ...
DENSE_WINDOW = 300       # ... for this many samples
CURVE_BEFORE = 100       # samples before the change kept in the adaptation curve


def parse_change(text):
    """'SAMPLES:KG' -> (samples, kg): samples an int >= 1, kg a finite mass >= 0 (ValueError otherwise)."""
    samples, sep, kg = str(text).partition(':')
    try:
        n, m = int(samples), float(kg)
    except ValueError:
        n = m = None
    if not sep or n is None or n < 1 or not (m == m and 0 <= m < float('inf')):
        raise ValueError(f'expected SAMPLES:KG with SAMPLES >= 1 and KG >= 0, e.g. 600:0.5, got {text!r}')
    return n, m


def arm_node_name(spec):
    """The fully qualified name of the arm node of a launch entry (its namespace and name)."""
    ns = (spec.namespace or '').strip('/')
    return f"/{ns + '/' if ns else ''}{spec.name or 'arm'}"


class PayloadChanger:
    """Sets the arm's payload once, after ``samples`` learning samples, through its parameter service.

    ``poll(n)`` is called with the learning samples seen so far (on every sample message).  The
    change counts from ``requested_after``, the samples seen when it was requested:
    conservative, since the arm finishes the settle it is in before it takes the request (so
    one more sample may still be without the payload); ``applied_after`` is the count when the
    arm confirmed it (samples in flight arrive meanwhile).
    """

    def __init__(self, node, arm, samples, kg, initial=0.0):
        self.arm, self.samples, self.kg, self.initial = arm, int(samples), float(kg), float(initial)
        self.client = node.create_client(SetParameters, f'{arm}/set_parameters')
        self.future = None
        self.requested_after = self.applied_after = None
        self.t_applied = None
        self.error = ''

    @property
    def applied(self):
        return self.applied_after is not None

    @property
    def requested(self):
        return self.requested_after is not None

    def payload_for(self, count):
        """The payload the arm carries for a curve point of ``count`` samples (the new one from the request on)."""
        return self.kg if self.requested and count >= self.requested_after else self.initial

    def poll(self, n):
        """Request the change once ``n >= samples``; True when the arm has just confirmed it."""
        if self.future is None and n >= self.samples and self.client.service_is_ready():
            value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=self.kg)
            self.future = self.client.call_async(SetParameters.Request(
                parameters=[ParameterMsg(name='payload', value=value)]))
            self.requested_after = n
        if self.future is None or self.applied or self.error or not self.future.done():
            return False
        result = self.future.result()
        if result is None or not result.results or not result.results[0].successful:
            reason = result.results[0].reason if result and result.results else self.future.exception()
            self.error = f'the arm refused payload {self.kg:g} kg: {reason}'
            raise SystemExit(f'--payload-change: {self.error}')
        self.applied_after, self.t_applied = n, time.monotonic()
        return True

    def info(self):
        return {'arm': self.arm, 'kg': self.kg, 'initial_kg': self.initial, 'after_samples': self.samples,
                'requested_after': self.requested_after, 'applied_after': self.applied_after}


def adaptation_metrics(curve, change, paper_train, paper_test):
    """The adaptation block of metrics.json from the learning curve (rows [samples, train, test, torque, wall,
    payload]) and the change (:meth:`PayloadChanger.info`).

    ``samples_to_recover``: first point after the change at or under both paper figures, minus
    the change's sample count ``requested_after`` (null if none); ``recovered_between``: that point and the one
    before it (the resolution).  ``before``/``right_after``/``final``: the points just before the
    change, the first after it, and the last.
    """
    at = change.get('requested_after')
    out = dict(change, paper={'train_m': paper_train, 'test_m': paper_test}, samples_to_recover=None,
               recovered_between=None, before=None, right_after=None, final=None, curve=[])
    if at is None or not curve:
        return out
    rows = [list(r) for r in curve]
    after = [r for r in rows if r[0] >= at]
    before = [r for r in rows if r[0] < at]
    point = (lambda r: None if r is None else {'samples': int(r[0]), 'train_m': r[1], 'test_m': r[2],
                                                'torque_rmse_nm': r[3], 'payload_kg': r[5]})
    out['before'] = point(before[-1] if before else None)
    out['right_after'] = point(after[0] if after else None)
    out['final'] = point(rows[-1])
    if paper_train is not None and paper_test is not None:
        prev = before[-1][0] if before else None
        for r in after:
            if r[1] <= paper_train and r[2] <= paper_test:
                out['samples_to_recover'] = int(r[0] - at)
                out['recovered_between'] = [None if prev is None else int(max(prev, at) - at), int(r[0] - at)]
                break
            prev = r[0]
    out['curve'] = [r for r in rows if r[0] >= at - CURVE_BEFORE]
    return out


def write_adaptation(out_dir, metrics, adaptation, title):
    """metrics.json gets ``adaptation``; adaptation.csv (the curve around the change) and adaptation.png."""
    metrics['adaptation'] = adaptation
    with open(os.path.join(out_dir, 'metrics.json'), 'w') as f:
        json.dump(metrics, f, indent=2, default=float)
    with open(os.path.join(out_dir, 'adaptation.csv'), 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(['samples', 'task_rmse_train_m', 'task_rmse_test_m', 'torque_rmse_targets_nm', 'wall_s',
                    'payload_kg'])
        w.writerows(adaptation['curve'])
    plot_adaptation(os.path.join(out_dir, 'adaptation.png'), adaptation, title)


def plot_adaptation(path, a, title):
    """Task errors (all targets) around the change, the paper's figures, the change and the recovery."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np
    rows = np.array(a['curve'], dtype=float).reshape(-1, 6)
    fig, ax = plt.subplots(figsize=(7, 4))
    if len(rows):
        x = rows[:, 0] - a['requested_after']
        ax.semilogy(x, rows[:, 1], 'o-', ms=3, label='training targets (task RMSE, all)')
        ax.semilogy(x, rows[:, 2], 's-', ms=3, label='testing targets (task RMSE, all)')
    p = a['paper']
    if p['train_m'] is not None:
        ax.axhline(p['train_m'], color='C0', ls='--', lw=0.8, label='paper, training')
        ax.axhline(p['test_m'], color='C1', ls=':', lw=0.8, label='paper, testing')
    ax.axvline(0, color='k', lw=0.8)
    rec = a.get('samples_to_recover')
    if rec is not None:
        ax.axvline(rec, color='C2', lw=0.8, ls='-.', label=f'recovered after {rec} samples')
    ax.set(xlabel=f"learning samples after the change ({a['initial_kg']:g} -> {a['kg']:g} kg at sample "
                  f"{a['requested_after']})", ylabel='task error [m]', title=title)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# -- the hooks ``learn`` calls (isl_ros/tools/learn.py) -------------------------------------------
def argument(text):
    """argparse type of ``--payload-change``."""
    import argparse
    try:
        return parse_change(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


SST_MARGIN = 0.2
"""The babbler's ``sst_margin`` in a payload-change run (unless ``--param babbler.sst_margin`` says
otherwise): the SST estimate explored without the payload does not hold the torques the targets need
with it (3r_17x11, 0.5 kg: 12 of 41 targets inside), so noisy torques up to 0.2 spans outside it are
applied and it grows by those that settle (msgs_doc/learning.md "Payload changes")."""


def check_args(args, params):
    """SAMPLES before the budget; the babbler may grow the SST (``SST_MARGIN``) unless told otherwise."""
    samples, _ = args.payload_change
    if args.max_samples and samples >= args.max_samples:
        raise SystemExit(f'--payload-change {samples}:...: the change must come before the sample budget '
                         f'(--max-samples {args.max_samples})')
    if not any(p.startswith('babbler.sst_margin:=') for p in args.param):
        params['babbler']['sst_margin'] = SST_MARGIN


def attach(monitor, arm_spec, args, evaluator, params):
    """The changer of a run: polled on the monitor's node; the monitor judges each point with its payload."""
    samples, kg = args.payload_change
    initial = float(params['arm'].get('payload', 0.0) or 0.0)
    evaluator.set_payload(initial)
    changer = PayloadChanger(monitor.node, arm_node_name(arm_spec), samples, kg, initial)
    monitor.payload_for = changer.payload_for
    normal_every = monitor.eval_every
    seen = [0]

    def tick(n):
        was = changer.requested
        if changer.poll(n) and not monitor.quiet:
            print(f'[learn] payload {initial:g} -> {kg:g} kg on {changer.arm}: requested after '
                  f'{changer.requested_after} samples, confirmed after {changer.applied_after}', flush=True)
        if changer.requested and not was:
            monitor.eval_every, monitor.next_eval = DENSE_EVERY, changer.requested_after + 1
        elif changer.requested and n >= changer.requested_after + DENSE_WINDOW:
            monitor.eval_every = normal_every

    def on_samples(msg):
        try:
            seen[0] += len(wire.SAMPLE.decode(msg, monitor.n)[0])
        except wire.BadMessage:
            return
        tick(seen[0])
    monitor.node.create_subscription(Float64MultiArray, wire.SAMPLES, on_samples, wire.RELIABLE)
    monitor.node.create_timer(0.02, lambda: tick(seen[0]))       # service late, or the reply
    return changer


def report(out_dir, metrics, changer, curve, task, evaluator):
    """The adaptation block, CSV and plot of a finished run (after ``write_report``)."""
    rows = [list(r[:5]) + [changer.payload_for(r[0])] for r in curve]
    a = adaptation_metrics(rows, changer.info(), task.paper_train_m, task.paper_test_m)
    a['evaluated_with_payload_kg'] = evaluator.payload
    write_adaptation(out_dir, metrics, a, f"{metrics['robot']} {metrics['task']}: payload change")
    return a
