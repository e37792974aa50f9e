"""The areal solver accepts an answer only on a gap computed afresh (issue 19).

Polonsky-Keer updates the displacement incrementally (a few columns of K after a step that
clipped or let in a few nodes) and refreshes it by a full FFT product before its acceptance
test. A solver that accepted on the incremental gap passed every other areal test, since
in exact arithmetic the two agree. Here the incremental updates are made to drift
(add_columns adds 0.1 % too much): a solver that tests on a fresh gap still returns an
answer within the tolerance, measured below by an FFT product of the returned pressure;
one that tests on its drifted gap returns an answer the post-solve check refuses.
"""

from __future__ import annotations

import numpy as np

from roughcli.contact.areal import ArealOperator, areal_gap
from roughcli.solvers.areal import solve_areal

E_PRIME = 2.0 * 210e3 / (1 - 0.3**2) / 2.0  # steel on steel [MPa]


def test_acceptance_uses_a_fresh_gap_not_the_incremental_one(monkeypatch):
    n = 128
    dx = 1.0 / n
    op = ArealOperator(n, n, dx, dx, E_PRIME)
    gap = areal_gap(n, n, dx, dx, np.zeros((n, n)), 10.0, 10.0)  # a sphere, R = 10 mm
    calls = []
    original = ArealOperator.add_columns

    def drifting(self, u, index, weights):
        calls.append(len(index))
        original(self, u, index, np.asarray(weights) * 1.001)

    monkeypatch.setattr(ArealOperator, "add_columns", drifting)
    sol = solve_areal(op, gap, g0=-0.00625)  # contact radius 0.25 mm
    monkeypatch.undo()
    assert calls, "the incremental update was not used: the test would prove nothing"
    assert sol.success, sol.message
    e = op.matvec(sol.pressure) + sol.g0 + gap
    on = sol.pressure > 0
    scale = float(np.max(-(sol.g0 + gap)))  # the largest initial interference
    assert float(np.max(np.abs(e[on]))) <= 1e-9 * scale
    assert float(np.max(-e[~on], initial=0.0)) <= 1e-9 * scale
