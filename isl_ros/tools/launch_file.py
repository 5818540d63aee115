"""ROS 2 YAML launch files: the subset isl_ros runs (``ros2 launch``, ``launch_graph``, ``learn``).

The real format (``launch_ros``'s YAML frontend), of which exactly this is accepted::

    launch:
    - arg: {name: robot, default: 2r, description: robot model}
    - node:
        pkg: isl_ros            # optional: without it, exec is a path or a command on PATH
        exec: arm
        name: arm               # optional
        namespace: arm1         # optional (relative = under the root namespace)
        param:                  # optional, a list of name/value
        - {name: robot, value: $(var robot)}
        remap:                  # optional, a list of from/to
        - {from: joint_states, to: /robot/joint_states}
        respawn: true           # optional: start the process again when it exits (as launch does;
        respawn_delay: 0.5      #   seconds before that; at most respawn_max_retries times, -1 = no
        respawn_max_retries: 3  #   limit); only for nodes in their own process

Substitutions in any string: ``$(var NAME)`` (a declared arg), ``$(env NAME [DEFAULT])``,
``$(dirname)`` (the file's directory) and ``$(find-pkg-share PKG)``.  A value that is exactly
one substitution takes the YAML type of its text (``$(var rtf)`` with ``rtf:=0.0`` is a double).
Any other action, key or substitution is refused with a message naming it; on a real Jazzy
install ``ros2 launch`` runs the same files.
"""
import os
import re
import shutil
from dataclasses import dataclass, field
from typing import Optional

import yaml

from isl_ros.tools.packages import CliError, ament_prefix, launch_dirs, node_class, resolve_executable

ACTIONS = ('arg', 'node')
ARG_KEYS = ('name', 'default', 'description')
NODE_KEYS = ('pkg', 'exec', 'name', 'namespace', 'param', 'remap', 'respawn', 'respawn_delay', 'respawn_max_retries')
_SUBST = re.compile(r'\$\((\w[\w-]*)((?:\s+[^)\s]+)*)\s*\)')


class LaunchError(ValueError):
    """A launch file outside the supported subset, or a launch argument that is missing or unknown."""


@dataclass
class Arg:
    name: str
    default: Optional[str] = None        # None: required
    description: str = ''


@dataclass
class NodeSpec:
    """One ``node`` entry after substitution."""

    pkg: Optional[str]
    exec: str
    name: Optional[str] = None
    namespace: Optional[str] = None
    params: dict = field(default_factory=dict)
    remaps: list = field(default_factory=list)
    label: str = ''                      # output prefix as ros2 launch: '<exec>-<n>'
    respawn: bool = False                # start the process again when it exits (launch's respawn)
    respawn_delay: float = 0.0           # seconds before a respawn
    respawn_max_retries: int = -1        # respawns at most (-1: no limit)

    def ros_args(self):
        """The ``--ros-args ...`` part of the command line (also the in-process ``cli_args``)."""
        out = ['--ros-args']
        if self.name:
            out += ['-r', f'__node:={self.name}']
        if self.namespace:
            out += ['-r', f"__ns:={'/' + self.namespace.lstrip('/')}"]
        for key, value in self.params.items():
            out += ['-p', f'{key}:={param_text(value)}']
        for src, dst in self.remaps:
            out += ['-r', f'{src}:={dst}']
        return out if len(out) > 1 else []

    def command(self):
        """argv of the node in its own process (``ros2 run`` resolution, or exec itself)."""
        if self.pkg is None:
            path = self.exec if os.path.isfile(self.exec) else shutil.which(self.exec)
            if path is None:
                raise LaunchError(f"{self.label}: executable '{self.exec}' not found")
            return [path] + self.ros_args()
        try:
            return resolve_executable(self.pkg, self.exec) + self.ros_args()
        except CliError as exc:
            raise LaunchError(f'{self.label}: {exc}') from None

    def node_class(self):
        """The rclpy Node subclass behind ``exec`` (to run it in this process)."""
        if self.pkg is None:
            raise LaunchError(f'{self.label}: a node without pkg cannot run in process')
        try:
            return node_class(self.pkg, self.exec)
        except CliError as exc:
            raise LaunchError(f'{self.label}: {exc}') from None


@dataclass
class LaunchDescription:
    path: str
    args: dict                           # name -> Arg
    nodes: list                          # NodeSpec

    def node(self, name):
        """The node entry named ``name`` (LaunchError if there is none)."""
        for spec in self.nodes:
            if spec.name == name:
                return spec
        raise LaunchError(f"{self.path}: no node named '{name}'")


def param_text(value):
    """A parameter value as rcl parses it from ``-p name:=value`` (YAML, types kept)."""
    text = yaml.safe_dump(value, default_flow_style=True, width=1 << 30)
    if text.endswith('\n...\n'):
        text = text[:-5]
    return text.strip()


def _only(entry, allowed, where):
    if not isinstance(entry, dict):
        raise LaunchError(f'{where}: expected a mapping, got {entry!r}')
    unknown = [k for k in entry if k not in allowed]
    if unknown:
        raise LaunchError(f"{where}: unsupported key '{unknown[0]}' (the isl_ros launch subset has "
                          f"{', '.join(allowed)})")


def _substitute(value, values, path):
    """Replace $(var x), $(env X [default]), $(dirname), $(find-pkg-share p) in strings."""
    if isinstance(value, dict):
        return {k: _substitute(v, values, path) for k, v in value.items()}
    if isinstance(value, list):
        return [_substitute(v, values, path) for v in value]
    if not isinstance(value, str) or '$(' not in value:
        return value

    def one(match):
        kind, rest = match.group(1), match.group(2).split()
        if kind == 'var' and len(rest) == 1:
            if rest[0] not in values:
                raise LaunchError(f"$(var {rest[0]}): no arg '{rest[0]}' is declared in {path}")
            if values[rest[0]] is None:
                raise LaunchError(f"argument '{rest[0]}' has no default: pass {rest[0]}:=VALUE")
            return str(values[rest[0]])
        if kind == 'env' and len(rest) in (1, 2):
            if rest[0] in os.environ:
                return os.environ[rest[0]]
            if len(rest) == 2:
                return rest[1]
            raise LaunchError(f'$(env {rest[0]}): environment variable not set and no default')
        if kind == 'dirname' and not rest:
            return os.path.dirname(os.path.abspath(path))
        if kind == 'find-pkg-share' and len(rest) == 1:
            prefix = ament_prefix(rest[0])
            if prefix is not None:
                return os.path.join(prefix, 'share', rest[0])
            dirs = launch_dirs(rest[0])
            if not dirs:
                raise LaunchError(f"$(find-pkg-share {rest[0]}): package '{rest[0]}' not found")
            return os.path.dirname(dirs[-1])
        raise LaunchError(f"unsupported substitution '{match.group(0)}' (supported: $(var NAME), "
                          '$(env NAME [DEFAULT]), $(dirname), $(find-pkg-share PKG))')

    result = _SUBST.sub(one, value)
    if _SUBST.fullmatch(value.strip()) is not None:
        try:           # a value that is exactly one substitution takes the YAML type of its text
            return yaml.safe_load(result) if result != '' else ''
        except yaml.YAMLError:
            return result
    return result


def _read(path):
    try:
        with open(path) as f:
            doc = yaml.safe_load(f)
    except OSError as exc:
        raise LaunchError(f'cannot read launch file: {exc}') from None
    except yaml.YAMLError as exc:
        raise LaunchError(f'{path}: invalid YAML: {exc}') from None
    if not isinstance(doc, dict) or list(doc) != ['launch'] or not isinstance(doc['launch'], list):
        raise LaunchError(f"{path}: expected a root 'launch:' holding a list of actions")
    entries = []
    for i, entry in enumerate(doc['launch']):
        if not isinstance(entry, dict) or len(entry) != 1:
            raise LaunchError(f'{path}: action #{i + 1} must be a mapping with one key (arg or node)')
        (action, body), = entry.items()
        if action not in ACTIONS:
            raise LaunchError(f"{path}: unsupported action '{action}' (the isl_ros launch subset has "
                              f"{', '.join(ACTIONS)})")
        entries.append((action, body, f'{path}: {action} #{i + 1}'))
    return entries


def _declare(body, where):
    _only(body, ARG_KEYS, where)
    if 'name' not in body:
        raise LaunchError(f"{where}: an arg needs a 'name'")
    default = body.get('default')
    return Arg(str(body['name']), None if default is None else str(default), str(body.get('description', '')))


def _node(body, where):
    _only(body, NODE_KEYS, where)
    if 'exec' not in body:
        raise LaunchError(f"{where}: a node needs 'exec'")
    params = {}
    for p in body.get('param') or []:
        _only(p, ('name', 'value'), f'{where} param')
        if 'name' not in p or 'value' not in p:
            raise LaunchError(f'{where}: a param needs name and value, got {p!r}')
        params[str(p['name'])] = p['value']
    remaps = []
    for r in body.get('remap') or []:
        _only(r, ('from', 'to'), f'{where} remap')
        if 'from' not in r or 'to' not in r:
            raise LaunchError(f'{where}: a remap needs from and to, got {r!r}')
        remaps.append((str(r['from']), str(r['to'])))
    opt = lambda k: None if body.get(k) in (None, '') else str(body[k])  # noqa: E731
    return NodeSpec(pkg=opt('pkg'), exec=str(body['exec']), name=opt('name'), namespace=opt('namespace'),
                    params=params, remaps=remaps, **_respawn(body, where))


def _respawn(body, where):
    """respawn (a bool, or its text 'true'/'false'), respawn_delay (s >= 0), respawn_max_retries (int >= -1)."""
    flag = body.get('respawn', False)
    if isinstance(flag, str) and flag.strip().lower() in ('true', 'false'):
        flag = flag.strip().lower() == 'true'
    if not isinstance(flag, bool):
        raise LaunchError(f"{where}: respawn must be true or false, got {flag!r}")
    try:
        delay = float(body.get('respawn_delay', 0.0))
        retries = body.get('respawn_max_retries', -1)
        if isinstance(retries, bool) or float(retries) != int(retries):
            raise ValueError
        retries = int(retries)
    except (TypeError, ValueError):
        raise LaunchError(f'{where}: respawn_delay must be a number and respawn_max_retries an integer') from None
    if not delay >= 0 or retries < -1:
        raise LaunchError(f'{where}: respawn_delay must be >= 0 and respawn_max_retries >= -1')
    return {'respawn': flag, 'respawn_delay': delay, 'respawn_max_retries': retries}


def load(path, overrides=None, nodes=True):
    """Read a launch file; ``overrides`` is {name: text} from ``name:=value`` arguments."""
    entries = _read(path)
    declared = {}
    for action, body, where in entries:
        if action == 'arg':
            arg = _declare(body, where)
            declared[arg.name] = arg
    values = {k: a.default for k, a in declared.items()}
    for name, text in (overrides or {}).items():
        if name not in declared:
            raise LaunchError(f"unknown launch argument '{name}' (declared: {', '.join(sorted(declared)) or 'none'})")
        values[name] = text
    specs = []
    if nodes:
        for action, body, where in entries:
            if action == 'node':
                specs.append(_node(_substitute(body, values, path), where))
    counts = {}
    for spec in specs:
        base = os.path.basename(spec.exec)
        counts[base] = counts.get(base, 0) + 1
        spec.label = f'{base}-{counts[base]}'
    return LaunchDescription(path, declared, specs)
