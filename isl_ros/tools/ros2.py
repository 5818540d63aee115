"""``ros2``: hand over to the real ros2cli when it is installed, else a small rclpy shim.

The shim implements the verbs isl_ros needs (see ``msgs_doc/cli.md``):

* ``ros2 run [--prefix CMD] <pkg> <executable> [args...]``
* ``ros2 launch <pkg> <file.launch.yaml> [name:=value ...]`` (same as ``launch_graph``)
* ``ros2 topic list [-t]``, ``echo``, ``hz``, ``info``
* ``ros2 node list [-a]``
* ``ros2 param list [NODE]``, ``get NODE NAME``, ``set NODE NAME VALUE``, ``describe NODE NAME...``
* ``ros2 pkg prefix [--share] <pkg>``, ``ros2 pkg executables [--full-path] [pkg]``,
  ``ros2 pkg list``

Output formats follow ros2cli (Jazzy).  The graph verbs (topic, node) are
:mod:`isl_ros.tools.ros2_graph`, the parameter verbs :mod:`isl_ros.tools.ros2_param`,
package lookup :mod:`isl_ros.tools.packages`.

Set ``ISL_ROS2_SHIM=1`` to use the shim even where ros2cli is importable.
"""
import argparse
import os
import shlex
import sys

from isl_ros.tools import launch_graph
from isl_ros.tools.packages import (CliError, ament_packages, ament_prefix, console_scripts,
                                    entry_point_command, find_launch_file, known_packages,
                                    package_executables, resolve_executable)
from isl_ros.tools.ros2_graph import NODE_VERBS, STOPS, TOPIC_VERBS, Terminate
from isl_ros.tools.ros2_param import PARAM_VERBS

# --------------------------------------------------------------------------------------
# verbs: run, launch, pkg
# --------------------------------------------------------------------------------------

RUN_USAGE = 'usage: ros2 run [-h] [--prefix PREFIX] package_name executable_name ...'


def cmd_run(argv):
    prefix = None
    rest = list(argv)
    while rest and rest[0].startswith('-'):
        opt = rest.pop(0)
        if opt in ('-h', '--help'):
            print(RUN_USAGE + '\n\nRun a package specific executable\n\n'
                  'positional arguments:\n  package_name     Name of the ROS package\n'
                  '  executable_name  Name of the executable\n'
                  '  argv             Pass arbitrary arguments to the executable\n\n'
                  'options:\n  --prefix PREFIX  Prefix command, which should go before '
                  'the executable (e.g. --prefix "gdb -ex run --args")')
            return 0
        if opt == '--prefix' and rest:
            prefix = rest.pop(0)
        elif opt.startswith('--prefix='):
            prefix = opt.split('=', 1)[1]
        else:
            raise CliError(f'{RUN_USAGE}\nros2 run: error: unrecognized option {opt}')
    if len(rest) < 2:
        raise CliError(f'{RUN_USAGE}\nros2 run: error: the following arguments are required: '
                       'package_name, executable_name')
    package, executable, args = rest[0], rest[1], rest[2:]
    cmd = resolve_executable(package, executable) + args
    if prefix:
        cmd = shlex.split(prefix) + cmd
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        if prefix:
            os.execvp(cmd[0], cmd)
        os.execv(cmd[0], cmd)
    except OSError as exc:
        raise CliError(f"Failed to execute '{cmd[0]}': {exc}") from None

def cmd_launch(argv):
    if not argv or argv[0] in ('-h', '--help'):
        print('usage: ros2 launch [-h] package_name launch_file [name:=value ...] '
              '[--in-process] [--show-args] [--print]\n\n'
              'Run a YAML launch file (the subset in msgs_doc/cli.md). Without a package, pass a path.')
        return 0
    if len(argv) >= 2 and not os.path.isfile(argv[0]):
        package, name, rest = argv[0], argv[1], argv[2:]
        path = find_launch_file(package, name)
    else:
        path, rest = argv[0], argv[1:]
    return launch_graph.main([path] + rest)


def cmd_pkg(argv):
    parser = argparse.ArgumentParser(prog='ros2 pkg', description='Various package related sub-commands')
    sub = parser.add_subparsers(dest='verb', metavar='Call `ros2 pkg <command> -h` for more detailed usage.')
    p = sub.add_parser('prefix', help='Output the prefix path of a package')
    p.add_argument('package_name')
    p.add_argument('--share', action='store_true', help='Show share directory for the package')
    p = sub.add_parser('executables', help='Output a list of package specific executables')
    p.add_argument('package_name', nargs='?')
    p.add_argument('--full-path', action='store_true', help='Output the full path of the executables')
    sub.add_parser('list', help='Output a list of available packages')
    args = parser.parse_args(argv)
    if args.verb == 'prefix':
        prefix = ament_prefix(args.package_name)
        if prefix is None:
            raise CliError('Package not found')
        print(os.path.join(prefix, 'share', args.package_name) if args.share else prefix)
    elif args.verb == 'executables':
        packages = [args.package_name] if args.package_name else known_packages()
        for pkg in packages:
            found = package_executables(pkg)
            if found is None:
                raise CliError('Package not found')
            source, table = found
            for name in sorted(table):
                if args.full_path:
                    print(table[name] if source == 'ament' else ' '.join(entry_point_command(table[name])))
                else:
                    print(f'{pkg} {name}')
    elif args.verb == 'list':
        names = set(ament_packages())
        if console_scripts('isl_ros'):
            names.add('isl_ros')
        for name in sorted(names):
            print(name)
    else:
        parser.print_help()
    return 0



def _dispatch(table, group, argv):
    if not argv or argv[0] in ('-h', '--help'):
        print(f'usage: ros2 {group} <command> ...\n\ncommands (isl_ros shim): {", ".join(table)}')
        return 0
    verb = table.get(argv[0])
    if verb is None:
        raise CliError(f"ros2 {group}: unknown command '{argv[0]}' (supported by the isl_ros "
                       f"shim: {', '.join(table)})")
    return verb(argv[1:])


COMMANDS = {
    'run': cmd_run,
    'launch': cmd_launch,
    'pkg': cmd_pkg,
    'topic': lambda argv: _dispatch(TOPIC_VERBS, 'topic', argv),
    'node': lambda argv: _dispatch(NODE_VERBS, 'node', argv),
    'param': lambda argv: _dispatch(PARAM_VERBS, 'param', argv),
}

USAGE = """usage: ros2 <command> [options]

isl_ros ros2 shim (ros2cli is not installed). Commands:
  run       Run a package specific executable
  launch    Run a YAML launch file (the subset in msgs_doc/cli.md)
  pkg       prefix | executables | list
  topic     list | echo | hz | info
  node      list
  param     list | get | set | describe

  Call `ros2 <command> -h` for more detailed usage."""


def _real_ros2cli():
    if os.environ.get('ISL_ROS2_SHIM') == '1':
        return None
    try:
        from ros2cli.cli import main as real_main
    except ImportError:
        return None
    return real_main

def main(argv=None):
    real = _real_ros2cli()
    if real is not None:
        if argv is not None:
            sys.argv = ['ros2'] + list(argv)
        return real()
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ('-h', '--help'):
        print(USAGE)
        return 0
    command = COMMANDS.get(argv[0])
    if command is None:
        print(USAGE, file=sys.stderr)
        print(f"ros2: error: unknown command '{argv[0]}' (the isl_ros shim supports: "
              f"{', '.join(COMMANDS)})", file=sys.stderr)
        return 2
    if argv[0] != 'launch':             # launch_graph counts its own signals
        STOPS.count, STOPS.last = 0, None
        STOPS.install()
    try:
        return command(argv[1:]) or 0
    except CliError as exc:
        print(exc, file=sys.stderr)
        return 1
    except (KeyboardInterrupt, Terminate):
        return 0
    except Exception as exc:  # rclpy's ExternalShutdownException after Ctrl-C, broken pipe
        if type(exc).__name__ == 'ExternalShutdownException':
            return 0
        if isinstance(exc, BrokenPipeError):
            return 0
        raise
    finally:
        STOPS.restore()


if __name__ == '__main__':
    sys.exit(main())
