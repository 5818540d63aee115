"""Node processes of a tool: started in their own process group, never outliving the tool, stopped in stages.

Used by ``launch_graph`` (output copied line by line with a ``[label]`` prefix, as ros2
launch prints it) and ``learn``/``batch`` (output to a log file).
"""
import os
import shlex
import signal
import subprocess
import sys
import threading

from isl_ros.procutil import die_with_parent

_OUT_LOCK = threading.Lock()


def log_line(level, who, text, stream=None):
    """``[LEVEL] [who]: text`` (the launch log format), one line at a time across threads."""
    stream = stream or sys.stdout
    with _OUT_LOCK:
        stream.write(f'[{level}] [{who}]: {text}\n')
        stream.flush()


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


class NodeProcess:
    """One command in its own process group (``PR_SET_PDEATHSIG``: it dies with this process).

    ``log``: a path to write its output to (``append``: after what is there, e.g. a respawn's), or
    None to copy it to our stdout/stderr with a ``[label]`` prefix.
    """

    def __init__(self, cmd, label, log=None, env=None, append=False):
        self.cmd, self.label, self.log_path, self.extra_env = list(cmd), label, log, dict(env or {})
        self.append = append
        self.proc = None
        self.threads = []
        self.reported = False

    def start(self, env):
        env = dict(env, **self.extra_env)
        if self.log_path is not None:
            with open(self.log_path, 'a' if self.append else 'w') as log:
                self.proc = subprocess.Popen(self.cmd, stdin=subprocess.DEVNULL, stdout=log,
                                             stderr=subprocess.STDOUT, env=env, process_group=0,
                                             preexec_fn=die_with_parent)
            return self
        self.proc = subprocess.Popen(self.cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, env=env, process_group=0, preexec_fn=die_with_parent)
        for pipe, stream in ((self.proc.stdout, sys.stdout), (self.proc.stderr, sys.stderr)):
            t = threading.Thread(target=_pump, args=(pipe, self.label, stream), daemon=True)
            t.start()
            self.threads.append(t)
        log_line('INFO', self.label, f'process started with pid [{self.proc.pid}]')
        return self

    @property
    def pid(self):
        return None if self.proc is None else self.proc.pid

    def running(self):
        return self.proc is not None and self.proc.poll() is None

    def returncode(self):
        return None if self.proc is None else self.proc.poll()

    def signal(self, sig):
        if self.running():
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                pass

    def stop(self, timeout=10.0):
        """SIGINT, then SIGTERM and SIGKILL each after ``timeout`` s; returns the exit code."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if not self.running():
                break
            self.signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                continue
        if self.proc is not None:
            self.proc.wait()
        for t in self.threads:
            t.join(timeout=1.0)
        return self.returncode()

    def describe(self):
        return shlex.join(self.cmd)

    def output_tail(self, chars=500):
        """The end of the log file (for an error message), or ''."""
        if self.log_path is None or not os.path.exists(self.log_path):
            return ''
        with open(self.log_path, errors='replace') as f:
            return f.read()[-chars:]
