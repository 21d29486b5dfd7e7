"""The leader-follower graph of section 6.2: Figure 6.1's examples, and the graphs refused."""

import pytest

from hil.consensus.graph import LeaderFollowerGraph
from hil.errors import ConfigError

GRAPH_I = ([[0, 0, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0], [0, 0, 1, 0]], [1, 0, 0, 0])
GRAPH_II = ([[0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0], [1, 0, 0, 1, 0, 0], [1, 0, 1, 0, 1, 0], [0, 1, 0, 1, 0, 1],
             [0, 1, 0, 0, 1, 0]], [1, 1, 0, 0, 0, 0])


def test_figure_6_1_s_graphs_have_the_printed_in_degrees_and_links():
    g1, g2 = LeaderFollowerGraph.from_config(*GRAPH_I), LeaderFollowerGraph.from_config(*GRAPH_II)
    assert [sum(r) for r in g1.A] == [0, 1, 1, 1] and [sum(r) for r in g2.A] == [0, 0, 2, 3, 3, 2]  # A-bar
    assert g1.neighbours(3) == (2,) and g2.neighbours(3) == (0, 2, 4)
    assert [g2.weight(i) for i in range(6)] == [1, 1, 2, 3, 3, 2]
    assert g1.links() == [(None, 0), (0, 1), (0, 2), (2, 3)]
    assert len(g2.links()) == 2 + 10


def test_chains_and_rings_of_any_size_are_reachable():
    for n in (2, 4, 128):
        for g in (LeaderFollowerGraph.chain(n), LeaderFollowerGraph.ring(n)):
            assert g.reachable() == set(range(n)) and LeaderFollowerGraph.from_config(
                [list(r) for r in g.A], list(g.B)) == g


@pytest.mark.parametrize("A, B, message", [
    ([[0, 0], [0, 0]], [1, 0], "follower 2 cannot be reached from the leader"),
    ([[0, 0, 0], [0, 0, 1], [0, 1, 0]], [1, 0, 0], "followers 2, 3 cannot be reached from the leader"),
    ([[0, 0], [1, 1]], [1, 0], "A[2][2] = 1 is a self-loop at follower 2"),
    ([[0, 0], [1, 0], [0, 1]], [1, 0], "A must be 2 x 2 (B lists 2 followers), got 3 rows"),
    ([[0, 0, 0], [1, 0]], [1, 0], "A must be 2 x 2"),
    ([[0, 2], [1, 0]], [1, 0], "A[1][2] = 2 must be 0 or 1"),
    ([[0, 0], [1, 0]], [1, 0.5], "B[2] = 0.5 must be 0 or 1"),
    ([[0]], [], "B must list one 0/1 entry per follower"),
])
def test_a_bad_graph_is_refused_naming_what_is_wrong(A, B, message):
    with pytest.raises(ConfigError) as exc:
        LeaderFollowerGraph.from_config(A, B)
    assert message in str(exc.value)
