"""Robot catalog and the numeric engine, checked against the seed's formulas written out
here with numpy (DH product 2.38–2.40, Jacobian 2.58, inertia matrix 3.54, 3.59), finite
differences, closed-form 2R dynamics and roboticstoolbox-python's Puma 560."""

from __future__ import annotations

import glob
import math
import os
import warnings

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from problems.kinematics import task_jacobian
from problems.robots import list_robots, load_robot
from problems.robots.urdf import joint_axes
from tests.helpers import q_from, state_from

ALL = list_robots()
DH_ROBOTS = [n for n in ALL if load_robot(n).dh is not None]
DYN = [n for n in ALL if load_robot(n).has_dynamics]
UNIT = st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7)
FAST = settings(max_examples=25, deadline=None)


# ------------------------------------------------------------------ catalog


def test_catalog_has_the_required_robots():
    for name in ("planar2r", "planar3r", "puma560", "stanford", "iiwa14", "panda", "ur5"):
        assert name in ALL


@pytest.mark.parametrize("name", ALL)
def test_robot_attributes(name):
    r = load_robot(name)
    assert r is load_robot(name)  # cached
    assert r.n == r.model.nq == r.model.nv == len(r.joint_types)
    for arr in (r.q_min, r.q_max, r.qd_max, r.tau_max, r.q_nominal):
        assert arr.shape == (r.n,)
    assert np.all(r.q_min < r.q_max) and np.all(r.qd_max > 0) and np.all(r.tau_max > 0)
    assert r.within_limits(r.q_nominal)
    assert r.tool.shape == (4, 4)
    assert r.source and r.limits_source
    rows = "planar_position" if r.planar else "all"
    assert r.inverse_condition(r.q_nominal, rows) > 0.05  # nominal pose is non-singular
    row = r.catalog_row()
    for key in ("name", "n", "joints", "q_limits", "reach_m", "dynamics", "source"):
        assert key in row
    assert 0.3 < row["reach_m"] < 3.5
    pts = r.link_positions(r.q_nominal)
    assert pts.shape == (r.n + 2, 3)
    np.testing.assert_allclose(pts[-1], r.fk(r.q_nominal)[:3, 3])


def test_specific_limit_values():
    p = load_robot("panda")
    np.testing.assert_allclose(p.qd_max, [2.175] * 4 + [2.61] * 3)
    np.testing.assert_allclose(p.tau_max, [87] * 4 + [12] * 3)
    np.testing.assert_allclose(p.q_min[3], -3.0718)
    u = load_robot("ur5")
    np.testing.assert_allclose(u.q_max, [2 * math.pi] * 2 + [math.pi] + [2 * math.pi] * 3)
    np.testing.assert_allclose(u.tau_max, [150] * 3 + [28] * 3)
    pu = load_robot("puma560")
    np.testing.assert_allclose(np.rad2deg(pu.q_min), [-160, -45, -225, -110, -100, -266])
    k = load_robot("iiwa14")
    np.testing.assert_allclose(k.tau_max, [320, 320, 176, 176, 110, 40, 40])
    assert load_robot("stanford").joint_types[2] == "P"


def test_planar_gravity_and_zero_z_motion():
    r = load_robot("planar2r")
    np.testing.assert_allclose(r.model.gravity.linear, [0, -9.81, 0])
    J = r.jacobian([0.3, 0.4])
    np.testing.assert_allclose(J[[2, 3, 4]], 0, atol=1e-14)
    np.testing.assert_allclose(task_jacobian(J, "planar_pose"), J[[0, 1, 5]])
    np.testing.assert_allclose(task_jacobian(J, "position"), J[:3])
    assert r.manipulability([0.3, 0.4]) == 0.0  # rows="all": rank 2 < 6, callers pick rows
    w = r.manipulability([0.3, 0.4], "planar_position")
    assert w == pytest.approx(abs(math.sin(0.4)))  # 2R: w = a1 a2 |sin q2|


# ------------------------------------------------------------------ seed formulas


def seed_dh_fk(r, q):
    """0A_i by eqs 2.38–2.40, written out (standard DH)."""
    T = np.array(r.dh.base, dtype=float)
    out = [T]
    for row, qi in zip(r.dh.rows, q):
        th = row.theta + (qi if row.joint == "R" else 0.0)
        d = row.d + (qi if row.joint == "P" else 0.0)
        ct, st_, ca, sa = math.cos(th), math.sin(th), math.cos(row.alpha), math.sin(row.alpha)
        A = np.array(
            [
                [ct, -ca * st_, sa * st_, row.a * ct],
                [st_, ca * ct, -sa * ct, row.a * st_],
                [0, sa, ca, d],
                [0, 0, 0, 1],
            ]
        )
        T = T @ A
        out.append(T)
    return out


def seed_dh_jacobian(r, q):
    """Columns of eq. 2.58 from the DH frames: [z_{i-1} × (p_e − p_{i-1}); z_{i-1}] or
    [z_{i-1}; 0]."""
    Ts = seed_dh_fk(r, q)
    Te = Ts[-1] @ r.tool
    pe = Te[:3, 3]
    cols = []
    for i, jt in enumerate(r.joint_types):
        z, p = Ts[i][:3, 2], Ts[i][:3, 3]
        cols.append(np.r_[np.cross(z, pe - p), z] if jt == "R" else np.r_[z, 0, 0, 0])
    return Te, np.array(cols).T


@pytest.mark.parametrize("name", DH_ROBOTS)
@FAST
@given(u=UNIT)
def test_dh_seed_formulas_match_pinocchio(name, u):
    r = load_robot(name)
    q = q_from(r, u)
    Te, Jseed = seed_dh_jacobian(r, q)
    T, J = r.fk_jacobian(q)
    np.testing.assert_allclose(T, Te, atol=1e-10)
    np.testing.assert_allclose(J, Jseed, atol=1e-10)
    np.testing.assert_allclose(r.fk(q), Te, atol=1e-10)
    # every DH frame of the pinocchio model is the seed's 0A_i
    pin.framesForwardKinematics(r.model, r.data, q)
    for i, Ti in enumerate(seed_dh_fk(r, q)[1:], start=1):
        Tp = r.data.oMf[r.model.getFrameId(f"dh_{i}")].homogeneous
        np.testing.assert_allclose(Tp, Ti, atol=1e-10)


def fd_jacobian(r, q, h=1e-6):
    cols = []
    for e in np.eye(r.n):
        Tp, Tm = r.fk(q + h * e), r.fk(q - h * e)
        v = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        w = pin.log3(Tp[:3, :3] @ Tm[:3, :3].T) / (2 * h)  # world-frame angular velocity
        cols.append(np.r_[v, w])
    return np.array(cols).T


@pytest.mark.parametrize("name", ALL)
@FAST
@given(u=UNIT)
def test_jacobian_matches_finite_differences(name, u):
    r = load_robot(name)
    q = q_from(r, u, margin=0.01)
    np.testing.assert_allclose(r.jacobian(q), fd_jacobian(r, q), atol=1e-7)


# ------------------------------------------------------------------ dynamics


def seed_mass_matrix(r, q):
    """M = Σ m_i J_Pᵀ J_P + J_Oᵀ R_i I_i R_iᵀ J_O with COM Jacobians (eq. 3.54)."""
    m, d = r.model, r.data
    pin.forwardKinematics(m, d, q)
    axes = joint_axes(m)
    z = [d.oMi[j].rotation @ ax for j, (_, ax) in enumerate(axes, start=1)]
    p = [d.oMi[j].translation for j in range(1, r.n + 1)]
    M = np.zeros((r.n, r.n))
    for i in range(1, r.n + 1):
        Y = m.inertias[i]
        R = d.oMi[i].rotation
        pc = d.oMi[i].act(Y.lever)
        JP = np.zeros((3, r.n))
        JO = np.zeros((3, r.n))
        for j in range(i):
            if axes[j][0] == "R":
                JP[:, j] = np.cross(z[j], pc - p[j])
                JO[:, j] = z[j]
            else:
                JP[:, j] = z[j]
        M += Y.mass * JP.T @ JP + JO.T @ R @ Y.inertia @ R.T @ JO
    return M


def seed_potential(r, q):
    """Potential energy U(q) = −Σ m_i g·p_Ci of the link masses (seed §3.2), from the COM
    positions placed by FK: an independent route to G(q) = ∂U/∂q."""
    m, d = r.model, r.data
    pin.forwardKinematics(m, d, q)
    g = np.asarray(m.gravity.linear)
    return -sum(
        m.inertias[i].mass * g.dot(d.oMi[i].act(m.inertias[i].lever)) for i in range(1, r.n + 1)
    )


def lagrange_torque(r, q, qd, qdd, h=1e-6):
    """τ = M q̈ + C(q, q̇) q̇ + G (seed 3.59) from the Lagrangian: M by eq. 3.54
    (:func:`seed_mass_matrix`), the Christoffel symbols c_ijk = ½(∂M_ij/∂q_k + ∂M_ik/∂q_j −
    ∂M_jk/∂q_i) and G = ∂U/∂q by central differences — no recursive Newton–Euler anywhere."""
    n = r.n
    dM = np.empty((n, n, n))  # dM[k] = ∂M/∂q_k
    G = np.empty(n)
    for k, e in enumerate(np.eye(n)):
        dM[k] = (seed_mass_matrix(r, q + h * e) - seed_mass_matrix(r, q - h * e)) / (2 * h)
        G[k] = (seed_potential(r, q + h * e) - seed_potential(r, q - h * e)) / (2 * h)
    # V_i = Σ_jk c_ijk q̇_j q̇_k with c_ijk = ½(dM[k][i, j] + dM[j][i, k] − dM[i][j, k])
    V = np.einsum("kij,j,k->i", dM, qd, qd) - 0.5 * np.einsum("ijk,j,k->i", dM, qd, qd)
    return seed_mass_matrix(r, q) @ qdd + V + G


@pytest.mark.parametrize("name", DYN)
@FAST
@given(u=UNIT, v=UNIT, a=UNIT)
def test_dynamics_identities(name, u, v, a):
    r = load_robot(name)
    q, qd, qdd = state_from(r, u, v, a)
    tau = r.rnea(q, qd, qdd)
    scale = 1.0 + np.abs(tau).max()
    np.testing.assert_allclose(tau, lagrange_torque(r, q, qd, qdd), atol=1e-6 * scale)
    M = r.mass_matrix(q)
    np.testing.assert_allclose(M, M.T, atol=0)
    np.testing.assert_allclose(M, seed_mass_matrix(r, q), atol=1e-10)
    assert np.linalg.eigvalsh(M).min() > 0
    G, V = r.gravity(q), r.coriolis(q, qd)
    np.testing.assert_allclose(tau, M @ qdd + V + G, atol=1e-9)  # eq. 3.59
    np.testing.assert_allclose(G, r.rnea(q, np.zeros(r.n), np.zeros(r.n)), atol=1e-10)


@FAST
@given(u=UNIT, v=UNIT, a=UNIT)
def test_planar2r_closed_form_dynamics(u, v, a):
    r = load_robot("planar2r")
    q = q_from(r, u)
    qd = (np.asarray(v[:2]) - 0.5) * 4
    qdd = (np.asarray(a[:2]) - 0.5) * 10
    m1 = m2 = 1.0
    l1, lc1, lc2, g = 1.0, 0.5, 0.5, 9.81
    I1 = I2 = 1.0 / 12.0
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    c1, c12 = math.cos(q[0]), math.cos(q[0] + q[1])
    M = np.array(
        [
            [m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + I1 + I2,
             m2 * (lc2**2 + l1 * lc2 * c2) + I2],
            [m2 * (lc2**2 + l1 * lc2 * c2) + I2, m2 * lc2**2 + I2],
        ]
    )  # fmt: skip
    h = m2 * l1 * lc2 * s2
    V = np.array([-h * (2 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2])
    G = np.array([(m1 * lc1 + m2 * l1) * g * c1 + m2 * lc2 * g * c12, m2 * lc2 * g * c12])
    np.testing.assert_allclose(r.mass_matrix(q), M, atol=1e-12)
    np.testing.assert_allclose(r.coriolis(q, qd), V, atol=1e-12)
    np.testing.assert_allclose(r.gravity(q), G, atol=1e-12)
    np.testing.assert_allclose(r.rnea(q, qd, qdd), M @ qdd + V + G, atol=1e-12)


def test_torque_limits_exceed_static_gravity_load():
    rng = np.random.default_rng(0)
    for name in DYN:
        r = load_robot(name)
        gmax = np.max([np.abs(r.gravity(r.random_q(rng))) for _ in range(300)], axis=0)
        assert np.all(gmax < r.tau_max), (name, gmax, r.tau_max)


# ------------------------------------------------------------------ manipulability


def rows_choices(r):
    if r.planar:
        return ["planar_position", (1, 0)] + (["planar_pose"] if r.n >= 3 else [])
    return ["all", "position", "orientation"]


@pytest.mark.parametrize("name", ALL)
def test_manipulability_gradient_matches_finite_differences(name):
    r = load_robot(name)
    rng = np.random.default_rng(42)
    h = 1e-6
    for rows in rows_choices(r):
        for _ in range(8):
            q = r.random_q(rng, margin=0.02)
            w, g = r.manipulability_and_gradient(q, rows)
            assert w == pytest.approx(r.manipulability(q, rows), rel=1e-10, abs=1e-14)
            np.testing.assert_allclose(r.manipulability_gradient(q, rows), g, rtol=1e-12)
            Jr = task_jacobian(r.jacobian(q), rows)
            assert w == pytest.approx(math.sqrt(np.linalg.det(Jr @ Jr.T)), rel=1e-8)
            fd = np.array(
                [
                    (r.manipulability(q + h * e, rows) - r.manipulability(q - h * e, rows))
                    / (2 * h)
                    for e in np.eye(r.n)
                ]
            )
            scale = max(np.abs(fd).max(), 1e-3)
            np.testing.assert_allclose(g, fd, rtol=0, atol=1e-6 * scale + 1e-9)
            s = np.linalg.svd(Jr, compute_uv=False)
            assert r.inverse_condition(q, rows) == pytest.approx(s[-1] / s[0])


def test_manipulability_at_a_singularity_is_zero():
    r = load_robot("puma560")
    q = np.array([0.2, 0.5, -0.4, 0.3, 0.0, 0.1])  # q5 = 0: wrist singularity
    assert r.manipulability(q) < 1e-8
    assert r.inverse_condition(q) < 1e-8


# ------------------------------------------------------------------ references


def test_puma560_matches_roboticstoolbox():
    rtb = pytest.importorskip("roboticstoolbox", reason="roboticstoolbox-python not installed")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = rtb.models.DH.Puma560()
        # rigid-body dynamics only: no friction, no motor (armature) inertia.  The copy is
        # used for rne only: rtb 1.5.0's nofriction() copy has a broken ETS (all joints
        # become q0), so fkine/jacob0/manipulability use the original model.
        ref_dyn = ref.nofriction(coulomb=True, viscous=True)
        for link in ref_dyn.links:
            link.Jm = 0.0
    r = load_robot("puma560")
    np.testing.assert_allclose(ref.qlim.T, np.c_[r.q_min, r.q_max], atol=1e-12)
    rng = np.random.default_rng(7)
    for _ in range(10):
        q = r.random_q(rng)
        qd, qdd = rng.normal(size=6), rng.normal(size=6)
        np.testing.assert_allclose(ref.fkine(q).A, r.fk(q), atol=1e-10)
        np.testing.assert_allclose(ref.jacob0(q), r.jacobian(q), atol=1e-10)
        np.testing.assert_allclose(ref_dyn.rne(q, qd, qdd), r.rnea(q, qd, qdd), atol=1e-9)
        assert ref.manipulability(q) == pytest.approx(r.manipulability(q), rel=1e-9, abs=1e-12)


def test_iiwa14_dh_matches_the_urdf():
    """The α signs of the iiwa14 DH table, validated against the rtb-data URDF (its
    ±0.436 mm x offsets at joints 2 and 4 bound the difference)."""
    r = load_robot("iiwa14")
    np.testing.assert_allclose(r.fk(np.zeros(7))[:3, 3], [0, 0, 0.36 + 0.42 + 0.40 + 0.126])
    assert np.linalg.matrix_rank(r.jacobian(r.q_nominal)) == 6
    try:
        import rtbdata
    except ImportError:
        pytest.skip("rtb-data not installed: no iiwa14 URDF to compare with")
    hits = glob.glob(
        os.path.join(os.path.dirname(rtbdata.__file__), "**", "lbr_iiwa_14_r820.urdf"),
        recursive=True,
    )
    if not hits:
        pytest.skip("lbr_iiwa_14_r820.urdf not found in rtb-data")
    m = pin.buildModelFromUrdf(hits[0])
    d = m.createData()
    fid = m.getFrameId("tool0")
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = r.random_q(rng)
        pin.framesForwardKinematics(m, d, q)
        np.testing.assert_allclose(d.oMf[fid].homogeneous, r.fk(q), atol=1.5e-3)


@pytest.mark.parametrize("name,n,tool", [("panda", 7, "panda_hand_tcp"), ("ur5", 6, "tool0")])
def test_urdf_robots_load_offline(name, n, tool):
    r = load_robot(name)
    assert r.n == n and r.has_dynamics
    from problems.robots import erd_robots_dir

    assert os.path.isdir(erd_robots_dir())
    pin.framesForwardKinematics(r.model, r.data, r.q_nominal)
    np.testing.assert_allclose(
        r.data.oMf[r.model.getFrameId(tool)].homogeneous, r.fk(r.q_nominal), atol=1e-12
    )


# ------------------------------------------------------------------ bad input


def test_bad_input_raises_value_error():
    with pytest.raises(ValueError, match="available: .*panda"):
        load_robot("no_such_robot")
    r = load_robot("panda")
    with pytest.raises(ValueError, match=r"shape \(7,\)"):
        r.fk(np.zeros(6))
    with pytest.raises(ValueError, match="finite"):
        r.jacobian([0, 0, np.nan, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="finite"):
        r.rnea(np.zeros(7), np.r_[np.inf, np.zeros(6)], np.zeros(7))
    with pytest.raises(ValueError, match="shape"):
        r.rnea(np.zeros(7), np.zeros(7), np.zeros(3))
    with pytest.raises(ValueError, match="rows"):
        r.manipulability(r.q_nominal, rows="bogus")
    with pytest.raises(ValueError, match="kinematics-only"):
        load_robot("stanford").rnea(np.zeros(6), np.zeros(6), np.zeros(6))
    with pytest.raises(ValueError, match="margin"):
        r.random_q(np.random.default_rng(0), margin=0.7)
    with pytest.raises(ValueError):
        task_jacobian(np.zeros((3, 7)), "position")


def test_random_q_and_within_limits():
    rng = np.random.default_rng(1)
    for name in ALL:
        r = load_robot(name)
        for _ in range(20):
            q = r.random_q(rng, margin=0.1)
            assert r.within_limits(q)
            span = r.q_max - r.q_min
            assert np.all(q >= r.q_min + 0.1 * span - 1e-12)
        assert not r.within_limits(r.q_max + 1e-3)


# ------------------------------------------------------------------ the default start


def _c_scaled(r, q) -> float:
    """c̃ written out here with numpy (problems/robots/nominal.py's definition): σ_min/σ_max of
    the Jacobian, its linear rows divided by the chain length L (successive joint origins and
    the tool at mid-range) and its prismatic columns times L."""
    L = _chain_length(r)
    J = np.array(r.jacobian(q))
    J[:3] /= L
    J[:, [t == "P" for t in r.joint_types]] *= L
    rows = ([0, 1, 5] if r.n >= 3 else [0, 1]) if r.planar else slice(None)
    s = np.linalg.svd(J[rows], compute_uv=False)
    return float(s[-1] / s[0])


def _chain_length(r) -> float:
    pts = r.link_positions(0.5 * (r.q_min + r.q_max))[1:]  # joint origins 1..n, then the tool
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


@pytest.mark.parametrize("name", ALL)
def test_catalog_starts_are_well_conditioned(name):
    """The catalog keeps its documented start where it is well-conditioned: c̃ at least a
    quarter of the best the seeded search finds, at least the search's margin from the limits."""
    from problems.robots.nominal import MARGIN, search_nominal

    r = load_robot(name)
    best = search_nominal(r.model, r.joint_types, r.planar)
    assert "catalog" in r.q_nominal_source
    assert _c_scaled(r, r.q_nominal) >= 0.25 * best.conditioning
    span = r.q_max - r.q_min
    assert np.all(np.minimum(r.q_nominal - r.q_min, r.q_max - r.q_nominal) >= MARGIN * span)
