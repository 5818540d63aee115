"""Registry of the paper's three robots and a loader for any revolute-joint URDF.

No pybullet and no ROS here: a :class:`RobotSpec` is plain data read from the
URDF (joint names, limits, effort limits, damping) plus a home configuration.
"""
import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace

import numpy as np

URDF_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'urdf')


@dataclass(frozen=True)
class RobotSpec:
    """Everything the simulator and the nodes need to know about one arm."""

    name: str
    urdf: str
    joint_names: tuple
    lower: np.ndarray
    upper: np.ndarray
    torque_limits: np.ndarray
    damping: np.ndarray          # default viscous joint damping [Nm s/rad]
    home: np.ndarray             # stable configuration (dG/dq positive definite)
    ee_link: str
    physics_rate: float = 100.0  # default physics rate [Hz] (measured: fast yet stable)
    description: str = ''
    extra: dict = field(default_factory=dict)

    @property
    def n(self):
        return len(self.joint_names)


def _f(elem, attr, default):
    if elem is None or elem.get(attr) is None:
        return default
    return float(elem.get(attr))


def parse_urdf(path):
    """Read joints (in URDF order) and the tip link of a serial revolute chain.

    Raises ValueError if the file is missing, not XML, or has no revolute joint.
    """
    if not isinstance(path, str) or not os.path.isfile(path):
        raise ValueError(f'URDF not found or not a file: {path!r}')
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ValueError(f'URDF {path!r} is not valid XML: {exc}') from None
    if root.tag != 'robot':
        raise ValueError(f'URDF {path!r}: root element is <{root.tag}>, expected <robot>')
    names, lower, upper, effort, damping = [], [], [], [], []
    parents, children = set(), []
    for j in root.findall('joint'):
        parents.add(j.find('parent').get('link') if j.find('parent') is not None else None)
        child = j.find('child')
        children.append(child.get('link') if child is not None else None)
        jtype = j.get('type')
        if jtype in ('revolute', 'continuous'):
            lim = j.find('limit')
            names.append(j.get('name'))
            if jtype == 'continuous' or lim is None:
                lower.append(-math.pi)
                upper.append(math.pi)
            else:
                lower.append(_f(lim, 'lower', -math.pi))
                upper.append(_f(lim, 'upper', math.pi))
            eff = _f(lim, 'effort', 0.0)
            effort.append(eff if eff > 0 else np.inf)
            damping.append(_f(j.find('dynamics'), 'damping', 0.0))
        elif jtype not in ('fixed',):
            raise ValueError(f'URDF {path!r}: joint {j.get("name")!r} has unsupported type {jtype!r}')
    if not names:
        raise ValueError(f'URDF {path!r} has no revolute joints')
    if any(lo >= hi for lo, hi in zip(lower, upper)):
        raise ValueError(f'URDF {path!r}: a joint has lower limit >= upper limit')
    leaves = [c for c in children if c not in parents]
    ee = leaves[-1] if leaves else children[-1]
    return dict(joint_names=tuple(names), lower=np.array(lower), upper=np.array(upper),
                torque_limits=np.array(effort), damping=np.array(damping), ee_link=ee,
                name=root.get('name', os.path.basename(path)))


def _builtin(name, home, physics_rate, description):
    path = os.path.join(URDF_DIR, f'{name}.urdf')
    info = parse_urdf(path)
    return RobotSpec(name=name, urdf=path, joint_names=info['joint_names'], lower=info['lower'],
                     upper=info['upper'], torque_limits=info['torque_limits'],
                     damping=info['damping'], home=np.asarray(home, dtype=float),
                     ee_link=info['ee_link'], physics_rate=physics_rate, description=description)


ROBOTS = {
    '2r': _builtin('2r', [-math.pi / 2, 0.0], 25.0,
                   'planar 2R in a vertical plane (paper Fig. 6); home hangs straight down'),
    '3r': _builtin('3r', [0.2, 0.1, 0.5], 25.0,
                   'simplified human right arm: shoulder flexion, shoulder abduction, elbow'),
    '4r': _builtin('4r', [-0.25, 0.8, 0.9, 1.4], 50.0,
                   'COMAN-like humanoid right arm: shoulder pitch, roll, yaw, elbow'),
}


def load_spec(robot=None, urdf=None, home=None):
    """The spec of a registered robot, or of any URDF (``urdf`` path wins over ``robot``).

    ``home`` overrides the home configuration; for an unregistered URDF it
    defaults to zeros clipped into the joint limits.
    """
    if urdf:
        info = parse_urdf(urdf)
        default_home = np.clip(np.zeros(len(info['joint_names'])), info['lower'], info['upper'])
        spec = RobotSpec(name=robot or info['name'], urdf=os.path.abspath(urdf),
                         joint_names=info['joint_names'], lower=info['lower'], upper=info['upper'],
                         torque_limits=info['torque_limits'], damping=info['damping'],
                         home=default_home, ee_link=info['ee_link'], description=f'URDF {urdf}')
    else:
        if robot not in ROBOTS:
            raise ValueError(f'unknown robot {robot!r}; known: {", ".join(sorted(ROBOTS))}')
        spec = ROBOTS[robot]
    if home is not None and len(home) > 0:
        home = np.asarray(home, dtype=float)
        if home.shape != (spec.n,) or not np.all(np.isfinite(home)):
            raise ValueError(f'home must be {spec.n} finite joint values, got {list(home)}')
        if np.any(home < spec.lower) or np.any(home > spec.upper):
            raise ValueError(f'home {list(home)} is outside the joint limits')
        spec = replace(spec, home=home)
    return spec
