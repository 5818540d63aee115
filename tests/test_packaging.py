"""The colcon / ament_python path: build isl_ros into a temporary workspace.

Checks what ``ros2 run`` and ``ros2 launch`` rely on: colcon identifies the package
as ament_python (a package.xml catkin_pkg rejects would silently make it plain
Python), the executables sit in install/isl_ros/lib/isl_ros, package.xml and the
launch files in share/isl_ros/launch, the ament resource marker exists, the sim symlink is
followed (sim package and URDFs installed), and after sourcing
install/local_setup.bash the ament index and the ``ros2`` shim resolve the
installed package.
"""
import os
import subprocess
import sys

import pytest

PKG_DIR = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'isl_ros'))
SIM_DIR = os.path.join(PKG_DIR, 'sim')
BIN = os.path.dirname(sys.executable)
COLCON = os.path.join(BIN, 'colcon')
EXECUTABLES = ['arm', 'learner', 'babbler', 'symmetry_discovery', 'compensator', 'learn', 'evaluate', 'batch',
               'launch_graph', 'ros2']
PY = f'python{sys.version_info.major}.{sys.version_info.minor}'


def _env():
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ISL_ROS2_SHIM='1')
    for var in ('AMENT_PREFIX_PATH', 'COLCON_PREFIX_PATH', 'PYTHONPATH'):
        env.pop(var, None)
    return env


@pytest.fixture(scope='module')
def ws(tmp_path_factory):
    """A workspace with isl_ros built by colcon (build/install/log bases inside it)."""
    root = tmp_path_factory.mktemp('colcon_ws')
    r = subprocess.run(
        [COLCON, '--log-base', str(root / 'log'), 'build', '--base-paths', PKG_DIR,
         '--build-base', str(root / 'build'), '--install-base', str(root / 'install'),
         '--event-handlers', 'console_direct-'],
        cwd=root, env=_env(), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    return root


def test_colcon_sees_ament_python(tmp_path):
    r = subprocess.run([COLCON, '--log-base', str(tmp_path / 'log'), 'list', '--base-paths', PKG_DIR],
                       cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    name, path, kind = r.stdout.split()
    assert (name, os.path.realpath(path), kind) == ('isl_ros', os.path.realpath(PKG_DIR), '(ros.ament_python)')


def test_install_layout(ws):
    prefix = ws / 'install' / 'isl_ros'
    lib = prefix / 'lib' / 'isl_ros'
    for exe in EXECUTABLES:
        path = lib / exe
        assert path.is_file() and os.access(path, os.X_OK), f'missing executable {path}'
        assert path.read_text().startswith('#!'), path
    share = prefix / 'share' / 'isl_ros'
    assert (share / 'package.xml').is_file()
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'isl_ros').is_file()
    for name in ('arm', 'learn', 'symmetry_discovery'):
        assert (share / 'launch' / f'{name}.launch.yaml').is_file()
    site = prefix / 'lib' / PY / 'site-packages' / 'isl_ros'
    for module in ('__init__.py', 'ros/runtime.py', 'wire.py', 'tools/ros2.py', 'tools/launch_graph.py',
                   'launch/learn.launch.yaml', 'sim/__init__.py'):
        assert (site / module).is_file(), f'{module} not installed'
    assert not (site / 'sim').is_symlink()      # the ../sim link was followed and copied


def test_install_has_urdfs(ws):
    source = sorted(f for f in os.listdir(os.path.join(SIM_DIR, 'urdf')) if f.endswith('.urdf'))
    if not source:
        pytest.xfail('sim/urdf has no URDF files yet')
    prefix = ws / 'install' / 'isl_ros'
    assert sorted(os.listdir(prefix / 'share' / 'isl_ros' / 'urdf')) == source
    site_urdf = prefix / 'lib' / PY / 'site-packages' / 'isl_ros' / 'sim' / 'urdf'
    assert sorted(f for f in os.listdir(site_urdf) if f.endswith('.urdf')) == source


def test_sourced_workspace_resolves_executables(ws):
    install = ws / 'install'
    prefix = str(install / 'isl_ros')
    script = f"""
set -e
source {install}/local_setup.bash
python -c "from ament_index_python.packages import get_package_prefix as p; print(p('isl_ros'))"
python -c "import isl_ros; print(isl_ros.__file__)"
{BIN}/ros2 pkg prefix isl_ros
{BIN}/ros2 pkg prefix --share isl_ros
{BIN}/ros2 pkg executables --full-path isl_ros
echo ==
{BIN}/ros2 pkg executables isl_ros
echo ==
{BIN}/ros2 launch isl_ros learn.launch.yaml robot:=3r --print
"""
    r = subprocess.run(['bash', '-c', script], env=_env(), cwd=ws, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    head, execs, launch = r.stdout.split('==\n')
    lines = head.splitlines()
    assert lines[0] == prefix
    assert lines[1].startswith(prefix + os.sep), 'installed isl_ros is not the one imported'
    assert lines[2] == prefix
    assert lines[3] == os.path.join(prefix, 'share', 'isl_ros')
    full = lines[4:]
    for exe in EXECUTABLES:
        assert os.path.join(prefix, 'lib', 'isl_ros', exe) in full
        assert f'isl_ros {exe}' in execs.splitlines()
    # `ros2 run` / `ros2 launch` resolve to install/isl_ros/lib/isl_ros/<exe>
    assert f"arm-1: {os.path.join(prefix, 'lib', 'isl_ros', 'arm')} --ros-args" in launch, launch


def test_sourced_ros2_run_execs_installed_script(ws):
    install = ws / 'install'
    script = f"""
source {install}/local_setup.bash
{BIN}/ros2 run isl_ros launch_graph arm.launch.yaml --print
{BIN}/ros2 run isl_ros no_such_exe
"""
    r = subprocess.run(['bash', '-c', script], env=_env(), cwd=ws, capture_output=True, text=True,
                       timeout=60)
    # launch_graph ran from the install space: it found the installed graph and executables
    assert f"arm-1: {install}/isl_ros/lib/isl_ros/arm --ros-args -r __node:=arm" in r.stdout, r.stdout + r.stderr
    assert "No executable 'no_such_exe' found in package 'isl_ros'" in r.stderr
    assert r.returncode == 1
