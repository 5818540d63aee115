"""isl_ros: learning inverse statics models (gravity compensation) online.

Algorithms live in plain numpy/scipy modules of this package (no rclpy import);
the ROS 2 nodes in :mod:`isl_ros.nodes` are thin event-driven shells around them.
"""
import os as _os

__version__ = '0.1.0'

# One BLAS thread.  Every matrix here is small (at most 81 x 81: the 4R trig basis), and OpenBLAS's
# threads cost more than they save on them: the trig learner's triangular solve of the 4R takes
# about 2.8x as long with OpenBLAS's default threads (``python bench/bench_trig_update.py``), and
# a node's BLAS threads would compete with the other nodes for the cores.
# It takes effect when isl_ros is imported before numpy (every node and tool is); a user's own
# setting wins, and processes started from here inherit it.
for _var in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
    _os.environ.setdefault(_var, '1')

