"""A graph of nodes from a launch description, some in this process, the others as processes.

:class:`Session` is what ``learn`` runs its phases on: it starts node entries of a
:class:`isl_ros.tools.launch_file.LaunchDescription` either on the :class:`Runtime`'s executor
(``NODE_CLASS(context=..., cli_args=[the same --ros-args])``) or as processes with their
output in ``<log_dir>/<name>.log``, tells which processes died, and stops everything (the
processes in reverse order, then the runtime's bounded teardown).

Respawn (the launch file's ``respawn``, ``respawn_delay``, ``respawn_max_retries``, as launch
does it): a process of a node entry with ``respawn: true`` that exits is started again with the
same command after ``respawn_delay`` s, at most ``respawn_max_retries`` times (-1: no limit);
its log goes on in the same file.  Unlike launch, an exit with code 2 (a bad parameter: the
node stopped at start naming it) is not respawned, it would only fail again.  ``respawns``
counts them per node, ``events`` says when and why; ``before_respawn(name, spec)`` may adjust
the entry first (``learn`` gives a respawned babbler the rest of the sample budget).
"""
import os
import time

from isl_ros.tools.processes import NodeProcess, log_line

BAD_PARAMETER = 2          # run_node's exit code for a ParameterError


class Session:
    """Nodes of one graph on ``runtime``; ``log_dir`` holds the processes' logs."""

    def __init__(self, runtime, log_dir):
        self.rt, self.log_dir = runtime, log_dir
        self.local = {}              # name -> rclpy node in this process
        self.procs = {}              # name -> NodeProcess
        self.specs = {}              # name -> the node entry a process runs (for a respawn)
        self.respawns = {}           # name -> how often its process was started again
        self.events = []             # {'node', 'exit_code', 'at_s', 'respawned'}
        self.before_respawn = None   # callable(name, spec) or None
        self._due = {}               # name -> monotonic time its respawn is due
        self._t0 = time.monotonic()

    def start(self, specs, in_process):
        """Start the node entries ``specs`` (here when ``in_process``, else each in its own process)."""
        for spec in specs:
            name = spec.name or spec.label
            if in_process:
                cls = spec.node_class()
                self.local[name] = self.rt.add(cls(context=self.rt.context, cli_args=spec.ros_args()))
            else:
                self.specs[name] = spec
                self.respawns.setdefault(name, 0)
                self._spawn(name, append=False)

    def _spawn(self, name, append):
        log = os.path.join(self.log_dir, f'{name}.log')
        self.procs[name] = NodeProcess(self.specs[name].command(), name, log=log, append=append).start(self.rt.env())

    def node(self, name):
        """The node ``name`` if it runs in this process, else None."""
        return self.local.get(name)

    def dead(self):
        """Names of the processes that have exited for good; one that may respawn is started again
        (after its delay: until then it is neither dead nor running)."""
        out, now = [], time.monotonic()
        for name, p in list(self.procs.items()):
            if p.running():
                continue
            if name in self._due:
                if now >= self._due[name]:
                    self._respawn(name)
                continue
            code, spec = p.returncode(), self.specs[name]
            again = (spec.respawn and code != BAD_PARAMETER
                     and (spec.respawn_max_retries < 0 or self.respawns[name] < spec.respawn_max_retries))
            self.events.append({'node': name, 'exit_code': code, 'at_s': round(now - self._t0, 3),
                                'respawned': bool(again)})
            if not again:
                out.append(name)
                continue
            log_line('WARNING', 'learn', f'node {name} died (exit code {code}): respawning it'
                     + (f' in {spec.respawn_delay:g} s' if spec.respawn_delay else ''))
            self._due[name] = now + spec.respawn_delay
            if not spec.respawn_delay:
                self._respawn(name)
        return out

    def _respawn(self, name):
        del self._due[name]
        self.respawns[name] += 1
        if self.before_respawn is not None:
            self.before_respawn(name, self.specs[name])
        with open(os.path.join(self.log_dir, f'{name}.log'), 'a') as log:
            log.write(f'\n[learn] ---- respawn {self.respawns[name]} of {name} ----\n')
        self._spawn(name, append=True)

    def stop(self, *names, timeout=10.0):
        """Stop these nodes now: processes get SIGINT (then SIGTERM, SIGKILL); local nodes stop spinning."""
        for name in names:
            self._due.pop(name, None)
            if name in self.procs:
                self.procs.pop(name).stop(timeout)
            elif name in self.local:
                self.rt.detach(self.local.pop(name))

    def close(self):
        self.stop(*reversed(list(self.procs)))
        self.rt.close()
