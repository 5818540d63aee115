"""Where a package's executables, node classes and launch files are, the way ros2cli finds them.

The ament index first (a sourced colcon workspace: ``<prefix>/lib/<pkg>/<exe>``,
``<prefix>/share/<pkg>/launch``), then the console scripts of the installed Python
distribution (a venv, where pip ignores ``setup.cfg``'s script dir: ``docs/layout.md``).
Used by the ``ros2`` shim, ``launch_graph`` and ``learn``.
"""
import importlib
import importlib.metadata
import os
import sys
import sysconfig

class CliError(RuntimeError):
    """A user-facing error: printed to stderr without a traceback, exit code 1."""



def ament_prefix(package):
    """Install prefix of an ament package, or None if AMENT_PREFIX_PATH does not know it."""
    try:                      # optional: a plain venv may lack the ament index package
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    except ImportError:  # pragma: no cover - ament_index_python is a dependency
        return None
    try:
        return get_package_prefix(package)
    except (PackageNotFoundError, ValueError, LookupError, OSError):
        return None  # OSError: AMENT_PREFIX_PATH unset (a plain venv)


def ament_executables(package, prefix):
    """{name: path} of the executables in <prefix>/lib/<package> (what ros2cli lists)."""
    libdir = os.path.join(prefix, 'lib', package)
    found = {}
    if os.path.isdir(libdir):
        for entry in sorted(os.listdir(libdir)):
            path = os.path.join(libdir, entry)
            if os.path.isfile(path) and os.access(path, os.X_OK):
                found[entry] = path
    return found


def _distribution(package):
    try:
        return importlib.metadata.distribution(package)
    except importlib.metadata.PackageNotFoundError:
        return None


def console_scripts(package):
    """{name: EntryPoint} of the console scripts of the installed distribution ``package``."""
    dist = _distribution(package)
    if dist is None:
        return {}
    return {ep.name: ep for ep in dist.entry_points if ep.group == 'console_scripts'}


def _script_path(name):
    """The wrapper pip put into the environment's scripts dir, if it exists."""
    for d in (sysconfig.get_path('scripts'), os.path.dirname(sys.executable)):
        path = os.path.join(d, name)
        if os.path.isfile(path) and os.access(path, os.X_OK):
            return path
    return None


def entry_point_command(ep):
    """argv prefix that runs a console-script entry point (its wrapper if there is one)."""
    path = _script_path(ep.name)
    if path is not None:
        return [path]
    module, _, attr = ep.value.partition(':')
    attr = attr.strip() or 'main'
    code = (f'import sys; sys.argv[0] = {ep.name!r}; from {module.strip()} import '
            f'{attr.split(".")[0]} as _m; sys.exit(_m{attr[len(attr.split(".")[0]):]}())')
    return [sys.executable, '-c', code]


def package_executables(package):
    """(source, {name: path-or-EntryPoint}) where source is 'ament' or 'python'; None if unknown."""
    prefix = ament_prefix(package)
    if prefix is not None:
        return 'ament', ament_executables(package, prefix)
    scripts = console_scripts(package)
    if scripts:
        return 'python', scripts
    return None


def ament_packages():
    """{package: prefix} of the ament index ({} when AMENT_PREFIX_PATH is unset)."""
    try:                      # optional, as in ament_prefix
        from ament_index_python.packages import get_packages_with_prefixes
        return dict(get_packages_with_prefixes())
    except (ImportError, OSError):
        return {}


def known_packages():
    """Packages with executables: ament packages with a lib/<pkg> dir, plus isl_ros."""
    names = {pkg for pkg, prefix in ament_packages().items() if ament_executables(pkg, prefix)}
    if console_scripts('isl_ros'):
        names.add('isl_ros')
    return sorted(names)


def resolve_executable(package, executable):
    """argv prefix that runs ``executable`` of ``package``, like ``ros2 run`` finds it."""
    found = package_executables(package)
    if found is None:
        avail = ', '.join(known_packages()) or '(none)'
        raise CliError(f"Package '{package}' not found (packages with executables: {avail})")
    source, table = found
    if executable not in table:
        avail = ', '.join(sorted(table)) or '(none)'
        raise CliError(f"No executable '{executable}' found in package '{package}' "
                       f"(available: {avail})")
    if source == 'ament':
        return [table[executable]]
    return entry_point_command(table[executable])



def launch_dirs(package):
    """Where launch files of ``package`` are looked for: share/<pkg>/launch and share/<pkg> of the ament
    index, then the ``launch`` directory of the Python package (a venv install)."""
    dirs = []
    prefix = ament_prefix(package)
    if prefix is not None:
        share = os.path.join(prefix, 'share', package)
        dirs += [os.path.join(share, 'launch'), share]
    try:
        module = importlib.import_module(package)
        dirs += [os.path.join(base, 'launch') for base in getattr(module, '__path__', [])]
    except ImportError:
        pass
    return dirs


def find_launch_file(package, name):
    """Path of a launch file given as a path, or by name (``.launch.yaml`` optional) in the package."""
    if os.path.isfile(name):
        return name
    candidates = [name] if name.endswith(('.yaml', '.yml')) else [name + '.launch.yaml', name + '.yaml', name]
    dirs = launch_dirs(package)
    for d in dirs:
        for c in candidates:
            path = os.path.join(d, c)
            if os.path.isfile(path):
                return path
    if not dirs:
        raise CliError(f"Package '{package}' not found")
    raise CliError(f"file '{name}' was not found in the share directory of package "
                   f"'{package}' (looked in: {', '.join(dirs)})")


def node_class(package, executable):
    """The rclpy Node subclass behind an executable (its console script's module, ``NODE_CLASS``)."""
    ep = console_scripts(package).get(executable)
    if ep is None:
        raise CliError(f"no console script '{executable}' in package '{package}' to find its node class")
    module_name = ep.value.partition(':')[0].strip()
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise CliError(f'cannot import {module_name}: {exc}') from None
    cls = getattr(module, 'NODE_CLASS', None)
    if cls is None:
        raise CliError(f'module {module_name} defines no NODE_CLASS, so it cannot run in process')
    return cls
