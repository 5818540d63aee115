"""``launch_graph``: run a ROS 2 YAML launch file (the subset of :mod:`isl_ros.tools.launch_file`).

Also reachable as ``ros2 launch isl_ros FILE`` and ``ros2 run isl_ros launch_graph FILE``.

    launch_graph learn.launch.yaml robot:=3r              # one process per node (default)
    launch_graph learn.launch.yaml robot:=3r --in-process # all nodes on one EventsExecutor
    launch_graph learn.launch.yaml --show-args            # declared arguments and defaults
    launch_graph learn.launch.yaml --print                # the commands, without running them

In process mode each node is its own subprocess started as
``<exe> --ros-args -r __node:=NAME [-r __ns:=NS] -p k:=v ... -r from:=to ...``; output lines
are prefixed ``[<exec>-<n>]``; Ctrl-C/SIGTERM stops every child (SIGINT, then SIGTERM after
``--sigterm-timeout`` s, then SIGKILL); a node entry with ``respawn: true`` is started again
when its process exits (after ``respawn_delay``, at most ``respawn_max_retries`` times; not after
exit code 2, a bad parameter); if any other node exits with an error the others are stopped
and launch_graph exits non-zero.  In-process mode builds every node as
``NODE_CLASS(cli_args=[the same --ros-args])``, the class found through the executable's
console-script module (:func:`isl_ros.tools.packages.node_class`).
"""
import argparse
import os
import shlex
import signal
import sys
import time

from isl_ros.ros.params import ParameterError
from isl_ros.ros.runtime import Runtime, StopSignals, exit_now
from isl_ros.tools.launch_file import LaunchError, load
from isl_ros.tools.packages import CliError, find_launch_file
from isl_ros.tools.processes import NodeProcess, log_line

DEFAULT_PACKAGE = 'isl_ros'
STOPPED_CODES = (-signal.SIGINT, -signal.SIGTERM, 130, 143)


def _report_exit(child, stopping):
    """Log how a child ended; its failure code (or None)."""
    code = child.returncode()
    for t in child.threads:
        t.join(timeout=1.0)
    if code == 0 or (stopping and code in STOPPED_CODES):
        log_line('INFO', child.label, f'process has finished cleanly [pid {child.pid}]')
        return None
    log_line('ERROR', child.label, f"process has died [pid {child.pid}, exit code {code}, cmd '{child.describe()}']")
    return None if stopping else (code if code > 0 else 1)


def _may_respawn(spec, code, done):
    """Launch's respawn: again unless the limit is reached; never for exit code 2 (a bad parameter)."""
    return (spec.respawn and code != 2
            and (spec.respawn_max_retries < 0 or done < spec.respawn_max_retries))


def run_processes(desc, sigterm_timeout=5.0):
    """Run every node as its own process; return the exit code."""
    children = [NodeProcess(spec.command(), spec.label) for spec in desc.nodes]
    specs = {id(c): spec for c, spec in zip(children, desc.nodes)}
    respawns, due = {}, {}              # label -> respawns so far; index -> monotonic time a respawn is due
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    if sys.stdout.isatty():
        env.setdefault('RCUTILS_COLORIZED_OUTPUT', '1')
    stops = StopSignals().install()
    seen, stop_now, failure = 0, False, None
    stage, stage_time = 0, 0.0          # 0 running, 1 SIGINT sent, 2 SIGTERM sent, 3 SIGKILL sent
    try:
        for child in children:
            if stops.count:
                break
            child.start(env)
        while True:
            for i, child in enumerate(children):
                if stage == 0 and i in due and time.monotonic() >= due[i]:
                    del due[i]
                    children[i] = NodeProcess(child.cmd, child.label).start(env)      # respawn (launch's)
                    specs[id(children[i])] = specs[id(child)]
                    continue
                if child.proc is None or child.reported or child.running():
                    continue
                child.reported = True
                spec = specs[id(child)]
                if stage == 0 and _may_respawn(spec, child.returncode(), respawns.get(child.label, 0)):
                    respawns[child.label] = respawns.get(child.label, 0) + 1
                    log_line('WARNING', child.label, f'process has died [pid {child.pid}, exit code '
                             f'{child.returncode()}]: respawning it in {spec.respawn_delay:g} s '
                             f'(respawn {respawns[child.label]})')
                    due[i] = time.monotonic() + spec.respawn_delay
                    continue
                code = _report_exit(child, stage > 0)
                if code is not None and stage == 0 and failure is None:
                    failure = code
                    log_line('INFO', 'launch', 'a node died: stopping the other nodes')
                    stop_now = True
            running = [c for c in children if c.running()]
            if not running and not due and all(c.reported or c.proc is None for c in children):
                break
            now = time.monotonic()
            escalate = stops.count > seen or stop_now or (stage in (1, 2) and now - stage_time > sigterm_timeout)
            seen, stop_now = stops.count, False
            if escalate and stage < 3:           # first request: SIGINT; a repeated Ctrl-C escalates
                due.clear()                      # no respawn once stopping
                stage, stage_time = stage + 1, now
                sig = {1: signal.SIGINT, 2: signal.SIGTERM, 3: signal.SIGKILL}[stage]
                log_line('INFO' if stage == 1 else 'WARNING', 'launch', 'stopping all nodes (SIGINT)' if stage == 1
                         else f'escalating to {signal.Signals(sig).name}')
                for c in running:
                    c.signal(sig)
            time.sleep(0.02)
    finally:
        for c in children:         # never leave a child behind, whatever happened above
            if c.running():
                c.signal(signal.SIGKILL)
                c.proc.wait()
        stops.restore()
    if failure is not None:
        return failure
    return 1 if stage == 3 else 0


def run_in_process(desc):
    """Run every node in this process on one EventsExecutor (isl_ros.ros.runtime); return the exit code."""
    classes = [(spec, spec.node_class()) for spec in desc.nodes]
    rt = Runtime([sys.argv[0]], own_context=False, name='launch')   # our name:=value words are no remap rules
    try:
        for spec, cls in classes:
            node = rt.add(cls(cli_args=spec.ros_args()))
            log_line('INFO', 'launch', f'{spec.label}: {node.get_fully_qualified_name()} '
                                       f'({cls.__module__}.{cls.__name__}) in process')
        rt.spin_until_stopped()
        log_line('INFO', 'launch', 'stopping all nodes')
    except ParameterError as exc:
        log_line('ERROR', 'launch', str(exc), sys.stderr)
        rt.code = 2
    except KeyboardInterrupt:
        log_line('INFO', 'launch', 'stopping all nodes')
    except Exception:
        import traceback
        traceback.print_exc()
        rt.code = 1
    finally:
        rt.close()
    return rt.code


def show_args(desc):
    if not desc.args:
        print('No arguments.')
        return
    print("Arguments (pass arguments as '<name>:=<value>'):")
    for name, arg in desc.args.items():
        print(f"\n    '{name}':")
        print(f'        {arg.description or "no description given"}')
        print('        (required)' if arg.default is None else f"        (default: '{arg.default}')")


def resolve_path(words):
    """(path, remaining words) from ``FILE`` or ``PACKAGE FILE``."""
    if not words:
        raise LaunchError('no launch file given')
    first = words[0]
    try:
        if os.path.isfile(first):
            return first, words[1:]
        if len(words) >= 2 and ':=' not in words[1] and not words[1].startswith('-'):
            try:
                return find_launch_file(first, words[1]), words[2:]
            except CliError:
                pass
        return find_launch_file(DEFAULT_PACKAGE, first), words[1:]
    except CliError as exc:
        raise LaunchError(str(exc)) from None


def parse_overrides(words):
    """``name:=value`` words -> {name: value}."""
    out = {}
    for word in words:
        if ':=' not in word:
            raise LaunchError(f"unexpected argument '{word}' (launch arguments are name:=value)")
        name, _, value = word.partition(':=')
        out[name] = value
    return out


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = argparse.ArgumentParser(prog='launch_graph',
                                     description='Run a ROS 2 YAML launch file (the subset in msgs_doc/cli.md).')
    parser.add_argument('file', nargs='+', metavar='[PACKAGE] FILE [name:=value ...]',
                        help='launch file path, or name in PACKAGE (default isl_ros) share/launch; '
                             'then launch arguments name:=value')
    parser.add_argument('--in-process', action='store_true',
                        help='all nodes in this process on one EventsExecutor (needs NODE_CLASS)')
    parser.add_argument('--show-args', '-s', action='store_true', help='show the declared arguments')
    parser.add_argument('--print', '-p', dest='print_only', action='store_true',
                        help='print the node commands instead of running them')
    parser.add_argument('--sigterm-timeout', type=float, default=5.0,
                        help='seconds after SIGINT before SIGTERM, and then SIGKILL (default 5)')
    args = parser.parse_args(argv)
    try:
        path, rest = resolve_path(args.file)
        desc = load(path, parse_overrides(rest), nodes=not args.show_args)
        if args.show_args:
            show_args(desc)
            return 0
        if args.print_only:
            for spec in desc.nodes:
                if args.in_process:
                    cls = spec.node_class()
                    print(f'{spec.label}: {cls.__module__}.{cls.__name__}(cli_args={spec.ros_args()!r})')
                else:
                    print(f'{spec.label}: {shlex.join(spec.command())}')
            return 0
        if not desc.nodes:
            log_line('INFO', 'launch', 'the launch file has no nodes to start')
            return 0
        if args.in_process:
            exit_now(run_in_process(desc))          # the process ends with its nodes (within 2 s of a signal)
        return run_processes(desc, args.sigterm_timeout)
    except LaunchError as exc:
        print(f'launch_graph: error: {exc}', file=sys.stderr)
        return 1


if __name__ == '__main__':
    sys.exit(main())
