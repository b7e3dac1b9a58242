"""Solver failure messages carry the solver's own status text (issue 28 §8): an infeasible QP
on each path a QP can take reports what the solver said; SuperSCS, of which casadi keeps no
status, is asked to print it after a failure; where an interface keeps none at all (qpsolvers'
DAQP) the message says so in words — never "None"."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from bench import backends as bk
from bench.backends.casadi_conic import status_text
from bench.backends.qp import QP

#: x0 ≤ −1 and x0 ≥ 0: infeasible
INFEASIBLE = QP(
    np.eye(2), np.zeros(2), G=np.array([[1.0, 0.0], [-1.0, 0.0]]), h=np.array([-1.0, 0.0])
)
#: backend -> words its status must hold on INFEASIBLE (the solver's own, or the sentence)
EXPECT = {
    "direct:daqp": "infeasible",
    "casadi:daqp": "infeasible",
    "casadi:highs": "Infeasible",
    "casadi:superscs": "Infeasible (SuperSCS's printed status)",
    "qpsolvers:scs": "infeasible",
    "qpsolvers:daqp": "qpsolvers' daqp interface reports no status text",
}


@pytest.mark.parametrize("name", sorted(EXPECT))
def test_an_infeasible_qp_reports_the_solver_s_own_status(name):
    if not bk.is_available(name):
        pytest.skip(f"{name} is not installed here")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bk.make_qp(name).solve(INFEASIBLE)
    assert not res.found
    assert EXPECT[name] in res.status, res.status
    assert "None" not in res.status


def test_casadi_status_text_in_words():
    assert status_text("qpoases", {"return_status": "Initial QP could not be solved"}) == (
        "Initial QP could not be solved"
    )
    assert status_text("daqp", {"return_status": -1}) == "infeasible"
    assert status_text("daqp", {"return_status": 7}) == "exit flag 7"
    got = status_text("superscs", {"success": False, "unified_return_status": "SOLVER_RET_UNKNOWN"})
    assert got == (
        "casadi's superscs interface reports no status text: not solved, casadi's unified "
        "status SOLVER_RET_UNKNOWN"
    )
