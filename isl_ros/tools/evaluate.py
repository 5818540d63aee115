"""``ros2 run isl_ros evaluate --model PATH --out DIR``: judge a saved model.

Loads a model written by the learner node (or by ``learn``/``batch``), takes
the robot and task from its metadata (or ``--robot``/``--task``), and writes
``metrics.json``, ``targets_*.csv``, ``table.md`` and ``targets.png`` into DIR:
the open-loop task-space error on the task's training and testing targets, and
the torque RMSE against the exact G over the whole joint range.
"""
import argparse
import os

from isl_ros.evaluation import Evaluator
from isl_ros.learners import load_learner
from isl_ros.report import evaluate_model, write_summary
from isl_ros.sim.robots import load_spec
from isl_ros.evaluation import random_stable_targets
from isl_ros.targets import DEFAULT_TASK, TABLE1, task_targets


def main(argv=None):
    ap = argparse.ArgumentParser(prog='ros2 run isl_ros evaluate', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--model', required=True)
    ap.add_argument('--out', required=True)
    ap.add_argument('--robot', default='', help='default: from the model file')
    ap.add_argument('--urdf', default='')
    ap.add_argument('--task', default='', help=f'one of {", ".join(TABLE1)}; default: per robot')
    args = ap.parse_args(argv)

    try:
        model = load_learner(args.model)
    except (OSError, ValueError) as exc:
        raise SystemExit(f'--model {args.model}: {exc}')
    meta = getattr(model, 'meta', {}) or {}
    robot = args.robot or meta.get('robot') or ''
    try:
        spec = load_spec(robot=robot or None, urdf=args.urdf or None)
    except ValueError as exc:
        raise SystemExit(f'--robot/--urdf: {exc}')
    names = meta.get('joint_names')
    if names and list(names) != list(spec.joint_names):
        raise SystemExit(f'the model is for joints {names}, robot {spec.name} has {list(spec.joint_names)}')
    task_name = args.task or meta.get('task') or DEFAULT_TASK.get(spec.name) or 'random_stable'
    os.makedirs(args.out, exist_ok=True)
    ev = Evaluator(spec)
    if task_name == 'random_stable':      # as `learn --urdf` makes them (seed 0)
        task, targets = random_stable_targets(spec, ev.gt, seed=0)
    else:
        if task_name not in TABLE1 or TABLE1[task_name].robot != spec.name:
            raise SystemExit(f"--task: '{task_name}' is not a task for robot {spec.name}")
        task = TABLE1[task_name]
        targets = task_targets(task, spec)
    metrics, r_train, r_test = evaluate_model(args.out, spec, task, targets, ev, model)
    metrics['model'] = os.path.abspath(args.model)
    metrics['samples'] = meta.get('samples_applied')
    table = write_summary(args.out, metrics, r_train, r_test, task,
                          f'{spec.name} {task.name}: {os.path.basename(args.model)}')
    ev.close()
    print(table)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
