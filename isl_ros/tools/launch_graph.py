"""``launch_graph``: start a graph of nodes from a YAML file, the way ``ros2 launch`` would.

Also reachable as ``ros2 launch isl_ros GRAPH`` and ``ros2 run isl_ros launch_graph GRAPH``.

    launch_graph learn.yaml robot:=3r              # one process per node (default)
    launch_graph learn.yaml robot:=3r --in-process # all nodes on one EventsExecutor
    launch_graph learn.yaml --show-args            # declared arguments and defaults
    launch_graph learn.yaml --print                # the commands, without running them

The graph file format is documented in ``msgs_doc/cli.md``.  In process mode each
node is its own subprocess started as
``<exe> [arguments] --ros-args -r __node:=NAME [-r __ns:=NS] -p k:=v ... -r from:=to ...``;
output lines are prefixed ``[<executable>-<n>]``; Ctrl-C/SIGTERM stops every child
(SIGINT, then SIGTERM after ``--sigterm-timeout`` s, then SIGKILL); if a node exits
with an error the others are stopped and launch_graph exits non-zero.

In-process mode maps each executable to its node class through the console-script
entry point ``<exe> = isl_ros.nodes.<x>:main`` and the module attribute
``NODE_CLASS``; every node is built as ``NODE_CLASS(cli_args=[the same --ros-args])``.
"""
import argparse
import importlib
import os
import re
import shlex
import signal
import subprocess
import sys
import threading
import time

import yaml

from isl_ros.procutil import die_with_parent
from isl_ros.ros.params import ParameterError
from isl_ros.ros.runtime import Runtime, StopSignals
from isl_ros.tools.packages import CliError, ament_prefix, find_launch_file, resolve_executable
from isl_ros.tools.packages import node_class as package_node_class

DEFAULT_PACKAGE = 'isl_ros'
_SUBST = re.compile(r'\$\((\w[\w-]*)((?:\s+[^)\s]+)*)\s*\)')


class GraphError(RuntimeError):
    """Invalid graph file or launch argument (message printed, exit code 1)."""


# --------------------------------------------------------------------------------------
# graph file
# --------------------------------------------------------------------------------------

class NodeSpec:
    """One node entry of a graph file after substitution."""

    KEYS = {'executable', 'package', 'name', 'namespace', 'parameters', 'remappings',
            'arguments', 'ros_arguments', 'required', 'command', 'class', 'env', 'if'}

    def __init__(self, entry, index, default_package):
        unknown = set(entry) - self.KEYS
        if unknown:
            raise GraphError(f'node #{index + 1}: unknown key(s) {sorted(unknown)} '
                             f'(allowed: {sorted(self.KEYS)})')
        self.executable = entry.get('executable')
        self.command = entry.get('command')
        if (self.executable is None) == (self.command is None):
            raise GraphError(f"node #{index + 1}: give exactly one of 'executable' or 'command'")
        if self.command is not None:
            if isinstance(self.command, str):
                self.command = shlex.split(self.command)
            self.command = [str(c) for c in self.command]
        self.package = str(entry.get('package', default_package))
        self.name = entry.get('name')
        self.namespace = entry.get('namespace')
        self.parameters = dict(entry.get('parameters') or {})
        remaps = entry.get('remappings') or {}
        if isinstance(remaps, dict):
            remaps = list(remaps.items())
        self.remappings = [(str(a), str(b)) for a, b in remaps]
        self.arguments = [str(a) for a in entry.get('arguments') or []]
        self.ros_arguments = [str(a) for a in entry.get('ros_arguments') or []]
        self.required = bool(entry.get('required', False))
        self.node_class = entry.get('class')
        self.env = {str(k): str(v) for k, v in (entry.get('env') or {}).items()}
        # output prefix as ros2 launch: '<executable>-<n>'; a command node uses its name
        base = self.executable or self.name or os.path.basename(self.command[0])
        self.label = str(base)

    def ros_args(self):
        """The ``--ros-args ...`` part of the command line (also the in-process cli_args)."""
        out = ['--ros-args']
        if self.name:
            out += ['-r', f'__node:={self.name}']
        if self.namespace:
            out += ['-r', f'__ns:={self.namespace}']
        for key, value in self.parameters.items():
            out += ['-p', f'{key}:={param_text(value)}']
        for src, dst in self.remappings:
            out += ['-r', f'{src}:={dst}']
        out += self.ros_arguments
        return out if len(out) > 1 else []


def param_text(value):
    """A parameter value as rcl parses it from ``-p name:=value`` (YAML, types kept)."""
    text = yaml.safe_dump(value, default_flow_style=True, width=1 << 30)
    if text.endswith('\n...\n'):
        text = text[:-5]
    return text.strip()


class Graph:
    def __init__(self, path, arguments, nodes):
        self.path = path
        self.arguments = arguments   # name -> {'default': ..., 'description': ...}
        self.nodes = nodes


def _declared_arguments(raw):
    declared = {}
    for name, spec in (raw or {}).items():
        if isinstance(spec, dict):
            unknown = set(spec) - {'default', 'description'}
            if unknown:
                raise GraphError(f"argument '{name}': unknown key(s) {sorted(unknown)}")
            declared[str(name)] = {'default': spec.get('default'),
                                   'description': spec.get('description', '')}
        else:
            declared[str(name)] = {'default': spec, 'description': ''}
    return declared


def _substitute(value, values, path):
    """Replace $(arg x), $(env X [default]), $(dirname), $(find-pkg-share p) in strings."""
    if isinstance(value, dict):
        return {k: _substitute(v, values, path) for k, v in value.items()}
    if isinstance(value, list):
        return [_substitute(v, values, path) for v in value]
    if not isinstance(value, str) or '$(' not in value:
        return value

    def one(match):
        kind, rest = match.group(1), match.group(2).split()
        if kind == 'arg' and len(rest) == 1:
            if rest[0] not in values:
                raise GraphError(f"$(arg {rest[0]}): argument '{rest[0]}' is not declared in "
                                 f"'arguments:' of {path}")
            if values[rest[0]] is None:
                raise GraphError(f"argument '{rest[0]}' has no default: pass {rest[0]}:=VALUE")
            return str(values[rest[0]])
        if kind == 'env' and len(rest) in (1, 2):
            if rest[0] in os.environ:
                return os.environ[rest[0]]
            if len(rest) == 2:
                return rest[1]
            raise GraphError(f"$(env {rest[0]}): environment variable not set and no default")
        if kind == 'dirname' and not rest:
            return os.path.dirname(os.path.abspath(path))
        if kind == 'find-pkg-share' and len(rest) == 1:
            prefix = ament_prefix(rest[0])
            if prefix is None:
                module = importlib.import_module(rest[0])
                return os.path.dirname(os.path.abspath(module.__file__))
            return os.path.join(prefix, 'share', rest[0])
        raise GraphError(f"unknown substitution '{match.group(0)}' (supported: $(arg NAME), "
                         "$(env NAME [DEFAULT]), $(dirname), $(find-pkg-share PKG))")

    whole = _SUBST.fullmatch(value.strip())
    result = _SUBST.sub(one, value)
    if whole is not None:
        # a value that is exactly one substitution takes the YAML type of its text
        try:
            return yaml.safe_load(result) if result != '' else ''
        except yaml.YAMLError:
            return result
    return result


def _truthy(value):
    if isinstance(value, str):
        return value.strip().lower() not in ('false', '0', 'no', 'off', '')
    return bool(value)


def load_graph(path, overrides=None, nodes=True):
    """Read a graph file; ``overrides`` is {name: text} from ``name:=value`` arguments."""
    try:
        with open(path) as f:
            doc = yaml.safe_load(f) or {}
    except OSError as exc:
        raise GraphError(f'cannot read graph file: {exc}') from None
    except yaml.YAMLError as exc:
        raise GraphError(f'{path}: invalid YAML: {exc}') from None
    if not isinstance(doc, dict) or not isinstance(doc.get('nodes'), list):
        raise GraphError(f"{path}: expected a mapping with a 'nodes:' list")
    unknown = set(doc) - {'arguments', 'nodes', 'package', 'description'}
    if unknown:
        raise GraphError(f'{path}: unknown top-level key(s) {sorted(unknown)}')
    declared = _declared_arguments(doc.get('arguments'))
    values = {k: v['default'] for k, v in declared.items()}
    for name, text in (overrides or {}).items():
        if name not in declared:
            raise GraphError(f"unknown launch argument '{name}' (declared: "
                             f"{', '.join(sorted(declared)) or 'none'})")
        values[name] = text
    package = str(doc.get('package', DEFAULT_PACKAGE))
    if not nodes:
        return Graph(path, declared, [])
    nodes = []
    for i, entry in enumerate(doc['nodes']):
        if not isinstance(entry, dict):
            raise GraphError(f'{path}: node #{i + 1} is not a mapping')
        entry = _substitute(entry, values, path)
        if 'if' in entry and not _truthy(entry['if']):
            continue
        nodes.append(NodeSpec(entry, i, package))
    counts = {}
    for spec in nodes:
        counts[spec.label] = counts.get(spec.label, 0) + 1
        spec.label = f'{spec.label}-{counts[spec.label]}'
    return Graph(path, declared, nodes)


def node_command(spec):
    """argv for a node in its own process."""
    if spec.command is not None:
        base = list(spec.command)
    else:
        try:
            base = resolve_executable(spec.package, spec.executable)
        except CliError as exc:
            raise GraphError(f'{spec.label}: {exc}') from None
    return base + spec.arguments + spec.ros_args()


def _import(spec, module_name):
    try:
        return importlib.import_module(module_name)
    except ImportError as exc:
        raise GraphError(f'{spec.label}: cannot import {module_name}: {exc}') from None


def node_class(spec):
    """The rclpy Node subclass for in-process mode (``class:`` or the module's NODE_CLASS)."""
    if spec.node_class:
        module_name, _, attr = str(spec.node_class).partition(':')
        cls = getattr(_import(spec, module_name), attr or 'NODE_CLASS', None)
        if cls is None:
            raise GraphError(f"{spec.label}: module {module_name} has no {attr or 'NODE_CLASS'}")
        return cls
    if spec.command is not None:
        raise GraphError(f"{spec.label}: a 'command' node cannot run --in-process "
                         "(give 'class: module:Class')")
    try:
        return package_node_class(spec.package, spec.executable)
    except CliError as exc:
        raise GraphError(f'{spec.label}: {exc}') from None


# --------------------------------------------------------------------------------------
# running
# --------------------------------------------------------------------------------------

def _log(level, who, text, stream=None):
    stream = stream or sys.stdout
    with _OUT_LOCK:
        stream.write(f'[{level}] [{who}]: {text}\n')
        stream.flush()


_OUT_LOCK = threading.Lock()


def _pump(pipe, label, stream):
    """Copy a child's output line by line with a ``[label] `` prefix."""
    try:
        for raw in iter(pipe.readline, b''):
            line = raw.decode(errors='replace').rstrip('\n')
            with _OUT_LOCK:
                stream.write(f'[{label}] {line}\n')
                stream.flush()
    except (OSError, ValueError):
        pass
    finally:
        try:
            pipe.close()
        except OSError:
            pass


class _Child:
    def __init__(self, spec, cmd):
        self.spec = spec
        self.cmd = cmd
        self.proc = None
        self.threads = []
        self.reported = False

    def start(self, env):
        env = dict(env, **self.spec.env)
        self.proc = subprocess.Popen(
            self.cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            env=env, process_group=0, preexec_fn=die_with_parent)
        for pipe, stream in ((self.proc.stdout, sys.stdout), (self.proc.stderr, sys.stderr)):
            t = threading.Thread(target=_pump, args=(pipe, self.spec.label, stream), daemon=True)
            t.start()
            self.threads.append(t)
        _log('INFO', self.spec.label, f'process started with pid [{self.proc.pid}]')

    def signal(self, sig):
        if self.proc is not None and self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                pass


def run_processes(graph, sigterm_timeout=5.0):
    """Run every node as its own process; return the exit code."""
    children = [_Child(spec, node_command(spec)) for spec in graph.nodes]
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    if sys.stdout.isatty():
        env.setdefault('RCUTILS_COLORIZED_OUTPUT', '1')
    stops = StopSignals().install()
    seen, stop_now = 0, False       # stop signals handled so far; a node died
    failure = None
    stop_stage = 0          # 0 running, 1 SIGINT sent, 2 SIGTERM sent, 3 SIGKILL sent
    stage_time = 0.0
    try:
        for child in children:
            if stops.count:
                break
            child.start(env)
        while True:
            for child in children:
                if child.proc is None or child.reported or child.proc.poll() is None:
                    continue
                child.reported = True
                code = child.proc.returncode
                for t in child.threads:
                    t.join(timeout=1.0)
                stopping = stop_stage > 0
                if code == 0 or (stopping and code in (-signal.SIGINT, -signal.SIGTERM, 130, 143)):
                    _log('INFO', child.spec.label, f'process has finished cleanly [pid {child.proc.pid}]')
                else:
                    _log('ERROR', child.spec.label,
                         f"process has died [pid {child.proc.pid}, exit code {code}, "
                         f"cmd '{shlex.join(child.cmd)}']")
                    if not stopping and failure is None:
                        failure = code if code > 0 else 1
                if stop_stage == 0 and (failure is not None or child.spec.required):
                    why = ('a node died' if failure is not None
                           else f'required node {child.spec.label} exited')
                    _log('INFO', 'launch', f'{why}: stopping the other nodes')
                    stop_now = True
            running = [c for c in children if c.proc is not None and c.proc.poll() is None]
            if not running and all(c.reported or c.proc is None for c in children):
                break
            now = time.monotonic()
            escalate = False
            if stops.count > seen or stop_now:
                seen, stop_now = stops.count, False
                escalate = True       # first request: SIGINT; a repeated Ctrl-C escalates
            elif stop_stage in (1, 2) and now - stage_time > sigterm_timeout:
                escalate = True
            if escalate and stop_stage < 3:
                stop_stage += 1
                stage_time = now
                sig = {1: signal.SIGINT, 2: signal.SIGTERM, 3: signal.SIGKILL}[stop_stage]
                if stop_stage == 1:
                    _log('INFO', 'launch', 'stopping all nodes (SIGINT)')
                else:
                    _log('WARNING', 'launch', f'escalating to {signal.Signals(sig).name}')
                for c in running:
                    c.signal(sig)
            time.sleep(0.02)
    finally:
        for c in children:         # never leave a child behind, whatever happened above
            if c.proc is not None and c.proc.poll() is None:
                c.signal(signal.SIGKILL)
                c.proc.wait()
        stops.restore()
    if failure is not None:
        return failure
    return 1 if stop_stage == 3 else 0


def run_in_process(graph):
    """Run every node in this process on one EventsExecutor (isl_ros.ros.runtime); return the exit code."""
    classes = [(spec, node_class(spec)) for spec in graph.nodes]
    for spec, _ in classes:
        if spec.arguments:
            _log('WARNING', spec.label, f'--in-process ignores arguments {spec.arguments}')
    rt = Runtime(own_context=False, name='launch')
    try:
        for spec, cls in classes:
            node = rt.add(cls(cli_args=spec.ros_args()))
            _log('INFO', 'launch', f'{spec.label}: {node.get_fully_qualified_name()} '
                                   f'({cls.__module__}.{cls.__name__}) in process')
        rt.spin_until_stopped()
        _log('INFO', 'launch', 'stopping all nodes')
    except ParameterError as exc:
        _log('ERROR', 'launch', str(exc), sys.stderr)
        rt.code = 2
    except KeyboardInterrupt:
        _log('INFO', 'launch', 'stopping all nodes')
    except Exception:
        import traceback
        traceback.print_exc()
        rt.code = 1
    finally:
        rt.close()
    return rt.code


# --------------------------------------------------------------------------------------
# command line
# --------------------------------------------------------------------------------------

def show_args(graph):
    if not graph.arguments:
        print('No arguments.')
        return
    print("Arguments (pass arguments as '<name>:=<value>'):")
    for name, spec in graph.arguments.items():
        print(f"\n    '{name}':")
        print(f"        {spec['description'] or 'no description given'}")
        if spec['default'] is None:
            print('        (required)')
        else:
            print(f"        (default: '{spec['default']}')")


def resolve_graph_path(words):
    """(path, remaining words) from ``GRAPH`` or ``PACKAGE GRAPH``."""
    if not words:
        raise GraphError('no graph file given')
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
        raise GraphError(str(exc)) from None


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = argparse.ArgumentParser(
        prog='launch_graph',
        description='Start a graph of ROS 2 nodes from a graph YAML file (see msgs_doc/cli.md).')
    parser.add_argument('graph', nargs='+', metavar='[PACKAGE] GRAPH [name:=value ...]',
                        help='graph file path, or name in PACKAGE (default isl_ros) share/graphs; '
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
        path, rest = resolve_graph_path(args.graph)
        overrides = {}
        for word in rest:
            if ':=' not in word:
                raise GraphError(f"unexpected argument '{word}' (launch arguments are name:=value)")
            name, _, value = word.partition(':=')
            overrides[name] = value
        graph = load_graph(path, overrides, nodes=not args.show_args)
        if args.show_args:
            show_args(graph)
            return 0
        if args.print_only:
            for spec in graph.nodes:
                if args.in_process:
                    cls = node_class(spec)
                    print(f'{spec.label}: {cls.__module__}.{cls.__name__}'
                          f'(cli_args={spec.ros_args()!r})')
                else:
                    print(f'{spec.label}: {shlex.join(node_command(spec))}')
            return 0
        if not graph.nodes:
            _log('INFO', 'launch', 'the graph has no nodes to start')
            return 0
        if args.in_process:
            return run_in_process(graph)
        return run_processes(graph, args.sigterm_timeout)
    except GraphError as exc:
        print(f'launch_graph: error: {exc}', file=sys.stderr)
        return 1


if __name__ == '__main__':
    sys.exit(main())
