"""The standard-topic tasks (isl_ros.effort_control) on a small numpy pendulum: no ROS, fast.

The plant integrates at 1 kHz and reports a joint state every 10 ms; a command computed from
state k is applied only ``delay`` states later (the latency of a real loop), and its effort
field echoes the torque applied (or is absent).
"""
import numpy as np
import pytest

from isl_ros import effort_control as ec

G_MAX = 5.0          # m g l [Nm]: G(q) = G_MAX cos q (q = 0 horizontal, -pi/2 hanging)
LOWER, UPPER = np.array([-2.5]), np.array([1.2])


class Pendulum:
    def __init__(self, q=-np.pi / 2, delay=1, echo=True, damping=0.5, inertia=0.25):
        self.q, self.qd, self.t = np.array([q], float), np.zeros(1), 0.0
        self.tau = np.zeros(1)
        self.queue = [np.zeros(1)] * delay
        self.echo, self.damping, self.inertia = echo, damping, inertia

    def state(self):
        return ec.State(self.t, self.q.copy(), self.qd.copy(), self.tau.copy() if self.echo else None)

    def advance(self, command):
        """The command goes into the latency queue; the plant runs 10 ms under the oldest one."""
        self.queue.append(self.tau if command is None else np.asarray(command, float))
        self.tau = self.queue.pop(0)
        for _ in range(10):
            acc = (self.tau - G_MAX * np.cos(self.q) - self.damping * self.qd) / self.inertia
            self.qd = self.qd + 1e-3 * acc
            self.q = self.q + 1e-3 * self.qd
            out = (self.q < LOWER) | (self.q > UPPER)
            if out.any():
                self.q, self.qd = np.clip(self.q, LOWER, UPPER), np.where(out, 0.0, self.qd)
            self.t += 1e-3


def run(task, plant, limit=20000, torque_limits=None):
    """Drive ``task`` on ``plant`` one state at a time (as StandardBackend does); the commands sent."""
    sent = []
    for _ in range(limit):
        tau = task.next(plant.state())
        cmd = None
        if tau is not None:
            c = ec.safe_command(tau, 1, torque_limits)
            task.sent(c)
            cmd = c.data
            sent.append((plant.t, cmd[0]))
        if task.done:
            return sent
        plant.advance(cmd)
    raise AssertionError('task did not finish')


def G(q):
    return G_MAX * np.cos(np.atleast_1d(q))


TUNING = ec.Tuning(vel_tol=1e-4, dwell=0.2, max_time=20.0, kp=30.0, kd=2.0, command_latency=0.05)


def test_settle_ends_at_the_equilibrium_and_reports_the_static_pair():
    p = Pendulum()
    q_star = -1.0
    task = ec.SettleTask([G(q_star)], TUNING, LOWER, UPPER)
    run(task, p)
    out, = task.outcomes
    assert out.status == 'settled' and out.q == pytest.approx([q_star], abs=1e-4)
    assert out.tau_applied == pytest.approx(G(q_star)), 'the effort the arm reported'
    assert np.abs(out.qd).max() < 1e-4


@pytest.mark.parametrize('echo', [True, False])
def test_states_from_before_the_command_took_effect_do_not_count(echo):
    """The arm rests still under the old torque for 30 states (0.3 s > dwell) before the new one acts."""
    p = Pendulum(q=-np.pi / 2, delay=30, echo=echo)
    tu = ec.Tuning(vel_tol=1e-4, dwell=0.2, max_time=20.0, command_latency=0.35)
    task = ec.SettleTask([G(-1.2)], tu, LOWER, UPPER)
    run(task, p)
    out, = task.outcomes
    assert out.status == 'settled' and out.q == pytest.approx([-1.2], abs=1e-4), 'not the old rest at -pi/2'


def test_a_torque_beyond_gravity_ends_at_the_joint_limit_recognised_from_positions():
    p = Pendulum(q=-1.0)
    task = ec.SettleTask([[8.0], [G(-1.4)[0]]], TUNING, LOWER, UPPER)
    run(task, p)
    first, second = task.outcomes
    assert first.status == 'joint_limit' and first.q == pytest.approx(UPPER, abs=1e-3)
    # from the limit, G(-1.4) < G(1.2) pulls it off again (a start at a limit is no hit)
    assert second.status == "settled" and second.q == pytest.approx([-1.4], abs=1e-4)


def test_timeout_on_the_stamps():
    p = Pendulum(damping=0.0)                        # never still
    task = ec.SettleTask([G(-1.0)], ec.Tuning(max_time=1.5), LOWER, UPPER)
    run(task, p)
    out, = task.outcomes
    assert out.status == 'timeout' and 1.5 <= out.sim_time <= 1.6


def test_hold_moves_physically_and_holds_an_unstable_configuration():
    """q* = 0.6 (above the horizontal: unstable open loop): PD + feed-forward G(q*) holds it."""
    p = Pendulum(q=-np.pi / 2)
    task = ec.HoldTask([[0.6], [0.3]], [G(0.6), np.zeros(1)], ec.Tuning(vel_tol=1e-4, kp=30, kd=2, move_speed=1.0),
                       LOWER, UPPER)
    sent = run(task, p)
    held, offset = task.outcomes
    assert held.status == 'settled' and held.q == pytest.approx([0.6], abs=1e-4)
    assert held.tau_applied == pytest.approx(G(held.q), abs=1e-3), 'at rest the held torque is G(q)'
    assert held.sim_time > (0.6 + np.pi / 2) / 1.0, 'the reference moved at move_speed, no jump'
    assert offset.status == 'settled' and offset.q[0] < 0.3 - 0.05, 'without feed-forward the PD sags'
    assert offset.tau_applied == pytest.approx(G(offset.q), abs=1e-3)
    assert len(sent) > 100, 'one command per joint state'


def test_step_profile_rows_on_the_stamps_and_limit_ends_it():
    p = Pendulum(q=-np.pi / 2)
    task = ec.StepTask([[0.0], [0.5], [0.0]], 0.3, TUNING, LOWER, UPPER)
    run(task, p)
    t = [o.sim_time for o in task.outcomes]
    assert [o.status for o in task.outcomes] == ['moving'] * 3
    assert np.diff(t) == pytest.approx([0.3, 0.3], abs=0.011)
    p2 = Pendulum(q=0.9)
    task = ec.StepTask([[9.0], [9.0], [0.0], [0.0]], 0.5, TUNING, LOWER, UPPER)
    run(task, p2)
    assert [o.status for o in task.outcomes] == ['joint_limit'] * 4


def test_reset_from_a_limit_goes_home_physically_and_settles_under_tau_home():
    p = Pendulum(q=1.2)                              # resting against the upper limit
    q_home = np.array([-1.3])
    task = ec.ResetTask(q_home, np.zeros(1), ec.Tuning(vel_tol=1e-4, kp=30, kd=2, reset_tol=1e-4), LOWER, UPPER,
                        tau_release=G(q_home))
    run(task, p)
    out, = task.outcomes
    assert out.status == 'settled' and out.q == pytest.approx(q_home, abs=2e-4)
    assert out.tau_applied == pytest.approx(G(q_home))


def test_safe_command_is_the_one_gate():
    c = ec.safe_command([1.0, -50.0], 2, [10.0, 10.0])
    assert c.data == [1.0, -10.0] and c.clamped.tolist() == [False, True]
    for bad in ([np.nan, 0.0], [np.inf, 0.0], [1.0], [1.0, 2.0, 3.0], 'x'):
        with pytest.raises(ec.UnsafeCommand):
            ec.safe_command(bad, 2, [10.0, 10.0])
    with pytest.raises(ec.UnsafeCommand):
        ec.safe_command([1.0, 1.0], 2, [10.0, -1.0])
    assert ec.safe_command([1e6, 0.0], 2).data == [1e6, 0.0], 'no known limit: finite values pass unclamped'


def test_clamped_commands_are_flagged_and_a_bad_tuning_is_refused():
    p = Pendulum(q=-1.0)
    task = ec.SettleTask([[8.0]], TUNING, LOWER, UPPER)
    run(task, p, torque_limits=np.array([6.0]))
    assert task.outcomes[0].clamped and task.outcomes[0].tau_applied == pytest.approx([6.0])
    with pytest.raises(ValueError, match='kp'):
        ec.Tuning(kp=0.0)
