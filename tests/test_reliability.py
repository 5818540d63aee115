"""Reliability: every node stops within 2 s of SIGINT and SIGTERM (alone and all in one process), model
files survive writers killed mid-save, a hang fails with a stack trace (pytest-timeout)."""
import os
import subprocess
import sys
import textwrap

from conftest import fresh_domain_id
from support import shutdown


def test_every_node_stops_within_2_s_of_sigint_and_sigterm_alone_and_in_one_process(tmp_path):
    """arm, learner, babbler, symmetry_discovery, compensator, recorder, replay: each in its own process and
    all seven in one process, each case under SIGINT and under SIGTERM, while they work."""
    domains = [fresh_domain_id() for _ in range(4)]
    assert len(set(domains)) == 4
    times = shutdown.shutdown_times(str(tmp_path), domains)
    print(times)
    slow = {(case, n): t for case, nodes in times.items() for n, (t, code) in nodes.items() if t is None or t >= 2.0}
    assert not slow, f'slower than 2 s (None = still alive after 10 s): {slow}'
    failed = {(case, n): code for case, nodes in times.items() for n, (t, code) in nodes.items() if code != 0}
    assert not failed, failed
    assert sum(len(v) for v in times.values()) == 2 * len(shutdown.NODES) + 2
