"""isl_ros: one ament_python package whose Python import package is this directory.

The directory ``isl_ros/`` is at once the ROS package (package.xml, setup.py,
resource marker) and the Python package ``isl_ros`` (``package_dir`` maps it to
``.``), so the design card's ``isl_ros/nodes/`` is the node sub-package.  The
simulator ``sim/`` lives at the repository top and is linked in as
``isl_ros/sim`` (a symlink), so it installs as ``isl_ros.sim``.
"""
import glob
import os

from setuptools import setup

PACKAGE = 'isl_ros'
HERE = os.path.dirname(os.path.abspath(__file__))

NODES = ['arm', 'learner', 'babbler', 'symmetry_discovery', 'compensator']
TOOLS = ['learn', 'evaluate', 'batch', 'launch_graph', 'record', 'replay', 'fit']


def _rel(paths):
    return [os.path.relpath(p, HERE) for p in paths]


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=[PACKAGE] + [f'{PACKAGE}.{sub}' for sub in ('nodes', 'tools', 'learners', 'ros', 'sim', 'symmetry')],
    package_dir={PACKAGE: '.'},
    package_data={PACKAGE + '.sim': ['urdf/*.urdf', 'README.md'],
                  PACKAGE: ['launch/*.launch.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/urdf', _rel(glob.glob(os.path.join(HERE, 'sim', 'urdf', '*.urdf')))),
        ('share/' + PACKAGE + '/launch', _rel(glob.glob(os.path.join(HERE, 'launch', '*.launch.yaml')))),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='isl_ros maintainers',
    maintainer_email='isl-ros-maintainers@example.com',
    description='Online learning of inverse statics models (gravity compensation) with ROS 2.',
    license='Apache-2.0',
    entry_points={
        'console_scripts':
            [f'{n} = {PACKAGE}.nodes.{n}:main' for n in NODES]
            + [f'{t} = {PACKAGE}.tools.{t}:main' for t in TOOLS]
            + [f'ros2 = {PACKAGE}.tools.ros2:main'],
    },
)
