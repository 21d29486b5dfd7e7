"""The consensus controller of section 6.4: the error variables of (6.7)/(6.8) through the virtual
reference, and the agents' messages."""

import math

import pytest

from hil.consensus.graph import LeaderFollowerGraph
from hil.consensus.law import AgentState, ConsensusController, agent_state, virtual_reference
from hil.control.backstepping import wrap
from hil.control.models import TorqueRobot, rk4

ROBOT = TorqueRobot()
GRAPH_II = LeaderFollowerGraph.from_config(
    [[0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0], [1, 0, 0, 1, 0, 0], [1, 0, 1, 0, 1, 0], [0, 1, 0, 1, 0, 1],
     [0, 1, 0, 0, 1, 0]], [1, 1, 0, 0, 0, 0])


def _state(x, y, th):
    return AgentState((x, y, th), (0.1 * x, -0.2 * y, 0.3), (0.01, 0.02, -0.03))


@pytest.mark.parametrize("i", [0, 3, 4])
def test_the_law_s_z1_is_6_8_summed_over_the_neighbours_and_the_leader(i):
    """Z_i1 = sum_j a_ij (q_i + D_i - q_j - D_j + eta) + b_i (q_i + D_i - q_0 + eta), headings wrapped."""
    deltas = [(math.cos(k), math.sin(k), 0.0) for k in range(6)]
    states = {j: _state(0.3 * j, -0.2 * j, 3.0 - j) for j in range(6)}  # headings far apart: wrapping matters
    leader = _state(0.5, 0.5, -3.0)
    x = (0.2, -0.1, 2.9, 0.4, 0.1)
    c = ConsensusController(GRAPH_II, i, ROBOT, (0.5, 0.5, 1.0), (2.0, 2.0), 2.0, 0.6, deltas, compensate=False)
    ref = virtual_reference(GRAPH_II, i, x[2], states, leader, deltas)
    out, _, _ = c.decide(x, ref)
    sources = [(states[j].q, deltas[j]) for j in GRAPH_II.neighbours(i)] + (
        [(leader.q, (0.0, 0.0, 0.0))] if GRAPH_II.B[i] else [])
    want = (sum(x[0] + deltas[i][0] - q[0] - d[0] for q, d in sources),
            sum(x[1] + deltas[i][1] - q[1] - d[1] for q, d in sources),
            sum(wrap(x[2] - q[2]) for q, d in sources))
    assert c.consensus_error(out) == pytest.approx(want, abs=1e-12)
    w = GRAPH_II.weight(i)
    assert ref.dq == pytest.approx(tuple(sum(s.dq[k] for s, _ in [(states[j], 0) for j in GRAPH_II.neighbours(i)]
                                             + ([(leader, 0)] if GRAPH_II.B[i] else [])) / w for k in range(3)))


def test_an_agent_s_message_carries_its_rate_and_acceleration():
    x, u = (0.3, -0.2, 0.7, 0.5, 0.4), (1.5, -0.5)
    s = agent_state(ROBOT, x, u)
    h = 1e-6
    ahead = rk4(ROBOT.rhs, 0.0, x, u, h)
    rate_ahead = agent_state(ROBOT, ahead, u).dq
    assert s.q == x[:3] and s.dq == pytest.approx((0.5 * math.cos(0.7), 0.5 * math.sin(0.7), 0.4))
    assert s.ddq == pytest.approx(tuple((a - b) / h for a, b in zip(rate_ahead, s.dq)), rel=1e-4)


def test_the_trigger_sends_the_first_command_then_only_when_j_is_positive():
    c = ConsensusController(GRAPH_II, 0, ROBOT, (0.5, 0.5, 1.0), (2.0, 2.0), 2.0, 0.6, [(0.0, 0.0, 0.0)] * 6)
    leader = AgentState((1.0, 0.0, 0.0), (0.5, 0.0, 0.0), (0.0, 0.0, 0.0))
    ref = virtual_reference(GRAPH_II, 0, 0.0, {}, leader, [(0.0, 0.0, 0.0)] * 6)
    _, _first, sent = c.decide((0.0, 0.0, 0.0, 0.0, 0.0), ref)
    assert sent and c.u_et != (0.0, 0.0)
    _out, again, sent = c.decide((0.0, 0.0, 0.0, 0.0, 0.0), ref)
    assert not again.fire and not sent  # the same state: e = 0, and J without e is not positive here
    assert again.j0 <= 0.0


def test_the_trigger_is_6_22_on_the_consensus_error_for_a_follower_of_in_degree_three():
    """J = |e|^2 - 2 zeta (Z_i1^T C1 Z_i1 + Z_i2^T C2 Z_i2) + |Z_i2^T G|^2 with Z_i1 the consensus
    error (w_i = 3 for follower 4 of graph II), not the tracking one."""
    deltas = [(0.0, 0.0, 0.0)] * 6
    c1, c2, zeta = (0.5, 0.5, 1.0), (2.0, 2.0), 0.6
    c = ConsensusController(GRAPH_II, 3, ROBOT, c1, c2, 2.0, zeta, deltas, compensate=False)
    states = {j: _state(0.3 * j, -0.2 * j, 0.1 * j) for j in range(6)}
    ref = virtual_reference(GRAPH_II, 3, 0.2, states, None, deltas)
    out, decision, _ = c.decide((0.2, -0.1, 0.2, 0.4, 0.1), ref)
    z1, z2 = c.consensus_error(out), out.err.z2
    _, (g11, g12, g21, g22) = ROBOT.parameters(0.0)
    z2g = (z2[0] * g11 + z2[1] * g21, z2[0] * g12 + z2[1] * g22)
    j0 = z2g[0] ** 2 + z2g[1] ** 2 - 2 * zeta * (sum(a * z * z for a, z in zip(c1, z1))
                                                  + sum(a * z * z for a, z in zip(c2, z2)))
    assert decision.j0 == pytest.approx(j0, rel=1e-12) and decision.j == pytest.approx(
        sum(u * u for u in out.u) + j0, rel=1e-12)  # e = u - 0 at the first update
