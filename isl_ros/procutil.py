"""Processes that end: children that do not outlive their tool, teardowns that cannot hang."""
import ctypes
import os
import signal
import sys
import threading

_PR_SET_PDEATHSIG = 1


def die_with_parent():
    """``preexec_fn`` for subprocess.Popen: the child gets SIGTERM when its parent dies.

    Without it, node processes of a tool that was killed (for example by a
    timeout) keep running and pollute later graphs on the same DDS domain.
    Linux only; a no-op elsewhere.
    """
    try:
        ctypes.CDLL('libc.so.6', use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        pass


TEARDOWN_TIMEOUT = 3.0


def teardown_watchdog(name, code, timeout=None):
    """A timer that ends the process if the middleware teardown hangs.

    Destroying a node or shutting down its context can, rarely, block for good
    inside the DDS layer: a CI run saw a node ignore SIGINT, then SIGTERM,
    until the launcher's SIGKILL.  By the time the teardown starts, the node
    has done its own work (final checkpoint, replies), so after ``timeout``
    seconds the process says so on stderr and exits with ``code``.
    """
    def fire():
        print(f'[{name}] ROS teardown did not finish in {t:g} s (middleware hang); exiting without it',
              file=sys.stderr, flush=True)
        os._exit(code)

    t = TEARDOWN_TIMEOUT if timeout is None else timeout
    timer = threading.Timer(t, fire)
    timer.daemon = True
    timer.start()
    return timer
