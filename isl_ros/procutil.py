"""Child processes that do not outlive the tool that started them."""
import ctypes
import signal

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
