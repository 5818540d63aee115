"""A request that waits for its reply on a shared topic: resent when overdue, given up in the end.

Requests and replies travel on VOLATILE, RELIABLE topics, so a request can still be lost (sent
just before a reader was matched, or to a node that restarted).  Every requester in isl_ros
(the arm client, the babbler's predictions) keeps its outstanding request in one of these.
"""
import time


class PendingRequest:
    """One published request message awaiting the reply with its id.

    :meth:`check` resends it after ``timeout`` seconds without a reply (calling ``on_resend(self)``)
    and returns the give-up reason once ``max_resends`` resends went unanswered (None while it is alive).
    """

    def __init__(self, rid, msg, publisher, timeout, max_resends, what='request', on_resend=None):
        self.rid, self.msg, self.publisher = rid, msg, publisher
        self.timeout, self.max_resends, self.what = float(timeout), int(max_resends), what
        self.on_resend = on_resend
        self.resends = 0
        self.t_sent = time.monotonic()
        publisher.publish(msg)

    def check(self, now=None):
        now = time.monotonic() if now is None else now
        if now - self.t_sent <= self.timeout:
            return None
        if self.resends >= self.max_resends:
            return f'no reply to {self.what} {self.rid} after {self.resends} resends'
        self.resends += 1
        self.t_sent = now
        if self.on_resend is not None:
            self.on_resend(self)
        self.publisher.publish(self.msg)
        return None

    def postpone(self, now=None):
        """Nobody can answer now (the peer is gone): restart the timeout, use up no resend."""
        self.t_sent = time.monotonic() if now is None else now

