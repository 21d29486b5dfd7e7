"""The communication graph of a leader and N followers (thesis section 6.2).

a_ij = 1 when follower i receives follower j's state (6.1), b_i = 1 when follower i receives
the leader's (6.2); a-bar_i = sum_j a_ij is follower i's in-degree. Followers are numbered
1..N in messages and tables, 0..N-1 in code.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any

from hil.errors import ConfigError


@dataclass(frozen=True)
class LeaderFollowerGraph:
    """A validated directed graph: adjacency A (N x N, 0/1, zero diagonal) and leader links B
    (N entries, 0/1), every follower reachable from the leader.

    Parameters
    ----------
    A : rows of the adjacency matrix; A[i][j] = 1 if follower i+1 listens to follower j+1
    B : b_i = 1 if follower i+1 listens to the leader
    """

    A: tuple[tuple[int, ...], ...]
    B: tuple[int, ...]
    _neighbours: tuple[tuple[int, ...], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # N_i of every follower, computed once (the law asks at every step)
        object.__setattr__(self, "_neighbours", tuple(tuple(j for j, a in enumerate(row) if a) for row in self.A))

    @classmethod
    def from_config(cls, A: Any, B: Any, where: str = "graph") -> LeaderFollowerGraph:
        """Validate A and B as read from a scenario file; ConfigError naming what is wrong."""
        if not isinstance(B, list) or not B:
            raise ConfigError(f"{where}: B must list one 0/1 entry per follower, got {B!r}")
        n = len(B)
        if not isinstance(A, list) or len(A) != n or not all(isinstance(row, list) and len(row) == n for row in A):
            shape = f"{len(A)} rows" if isinstance(A, list) else repr(A)
            raise ConfigError(f"{where}: A must be {n} x {n} (B lists {n} followers), got {shape}"
                              + (f" of lengths {[len(r) if isinstance(r, list) else r for r in A]}"
                                 if isinstance(A, list) else ""))
        for i, row in enumerate(A):
            for j, a in enumerate(row):
                if a not in (0, 1) or isinstance(a, bool):
                    raise ConfigError(f"{where}: A[{i + 1}][{j + 1}] = {a!r} must be 0 or 1")
            if row[i]:
                raise ConfigError(f"{where}: A[{i + 1}][{i + 1}] = 1 is a self-loop at follower {i + 1}")
        for i, b in enumerate(B):
            if b not in (0, 1) or isinstance(b, bool):
                raise ConfigError(f"{where}: B[{i + 1}] = {b!r} must be 0 or 1")
        graph = cls(tuple(tuple(row) for row in A), tuple(B))
        reached = graph.reachable()
        unreachable = [i + 1 for i in range(n) if i not in reached]
        if unreachable:
            raise ConfigError(f"{where}: follower{'s' if len(unreachable) > 1 else ''} "
                              f"{', '.join(map(str, unreachable))} cannot be reached from the leader")
        return graph

    @classmethod
    def chain(cls, n: int) -> LeaderFollowerGraph:
        """Leader -> 1 -> 2 -> ... -> n."""
        return cls(tuple(tuple(int(j == i - 1) for j in range(n)) for i in range(n)), (1,) + (0,) * (n - 1))

    @classmethod
    def ring(cls, n: int) -> LeaderFollowerGraph:
        """Leader -> 1, and i -> i+1 around a ring (n -> 1); n >= 2."""
        if n < 2:
            raise ValueError(f"a ring needs 2 or more followers, got {n}")
        return cls(tuple(tuple(int(j == (i - 1) % n) for j in range(n)) for i in range(n)), (1,) + (0,) * (n - 1))

    @property
    def size(self) -> int:
        """N, the number of followers."""
        return len(self.B)

    def neighbours(self, i: int) -> tuple[int, ...]:
        """The followers whose state follower i receives (N_i)."""
        return self._neighbours[i]

    def weight(self, i: int) -> int:
        """a-bar_i + b_i: how many states follower i's consensus error sums."""
        return len(self._neighbours[i]) + self.B[i]

    def reachable(self) -> set[int]:
        """The followers a path from the leader reaches."""
        seen = {i for i, b in enumerate(self.B) if b}
        todo = deque(seen)
        listeners: list[list[int]] = [[] for _ in range(self.size)]
        for i in range(self.size):
            for j in self.neighbours(i):
                listeners[j].append(i)
        while todo:
            j = todo.popleft()
            for i in listeners[j]:
                if i not in seen:
                    seen.add(i)
                    todo.append(i)
        return seen

    def links(self) -> list[tuple[int | None, int]]:
        """Every (sender, receiver) pair: None is the leader."""
        return [(None, i) for i, b in enumerate(self.B) if b] + [
            (j, i) for i in range(self.size) for j in self.neighbours(i)]
