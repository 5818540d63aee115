"""A graph of nodes from a launch description, some in this process, the others as processes.

:class:`Session` is what ``learn`` runs its phases on: it starts node entries of a
:class:`isl_ros.tools.launch_file.LaunchDescription` either on the :class:`Runtime`'s executor
(``NODE_CLASS(context=..., cli_args=[the same --ros-args])``) or as processes with their
output in ``<log_dir>/<name>.log``, tells which processes died, and stops everything (the
processes in reverse order, then the runtime's bounded teardown).
"""
import os

from isl_ros.tools.processes import NodeProcess


class Session:
    """Nodes of one graph on ``runtime``; ``log_dir`` holds the processes' logs."""

    def __init__(self, runtime, log_dir):
        self.rt, self.log_dir = runtime, log_dir
        self.local = {}              # name -> rclpy node in this process
        self.procs = {}              # name -> NodeProcess

    def start(self, specs, in_process):
        """Start the node entries ``specs`` (here when ``in_process``, else each in its own process)."""
        for spec in specs:
            name = spec.name or spec.label
            if in_process:
                cls = spec.node_class()
                self.local[name] = self.rt.add(cls(context=self.rt.context, cli_args=spec.ros_args()))
            else:
                log = os.path.join(self.log_dir, f'{name}.log')
                self.procs[name] = NodeProcess(spec.command(), name, log=log).start(self.rt.env())

    def node(self, name):
        """The node ``name`` if it runs in this process, else None."""
        return self.local.get(name)

    def dead(self):
        """Names of the processes that have exited."""
        return [name for name, p in self.procs.items() if not p.running()]

    def stop(self, *names, timeout=10.0):
        """Stop these nodes now: processes get SIGINT (then SIGTERM, SIGKILL); local nodes stop spinning."""
        for name in names:
            if name in self.procs:
                self.procs.pop(name).stop(timeout)
            elif name in self.local:
                self.rt.detach(self.local.pop(name))

    def close(self):
        self.stop(*reversed(list(self.procs)))
        self.rt.close()
