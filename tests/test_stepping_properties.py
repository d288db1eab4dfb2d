"""Property tests of Moreau's midpoint scheme on random scenes, for every solver.

At every step of random passive scenes (point masses and a rigid box under
gravity, on a floor and against a wall, with random restitution and friction):

- normal impulses of unilateral contacts are >= 0;
- Newton's law: the post-step normal velocity is >= -eps times the pre-step one;
- Coulomb's law: |Lambda_T| <= mu Lambda_N, and friction opposes sliding
  (at its bound against the post-step slip velocity);
- the energy balance of the scheme holds exactly,
  E_E - E_A = Lambda^T (gamma_E + gamma_A) / 2 (constant forces), and the
  energy never grows by more than the scheme's bound (see
  ``test_models_exact``) per step.

Solvers that are exact for every LCP (``exact_for`` holds "any"), and Lemke's
method, which processes the friction LCPs of these scenes (Anitescu & Potra
1997), must solve every step. Iterative solvers may stop with a
:class:`~nsdyn.StepFailure` on a frictional step they cannot solve to their
tolerance (that is a clear error, not a wrong answer); until then, every step
they report solved must satisfy the laws.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st
from nsdyn.solvers import available, solver_class
from nsdyn.solvers.pgs import PGS

import nsdyn
from nsdyn.modelfile import load_model

G = 9.81
DT = 1e-3


@st.composite
def scenes(draw):
    b = nsdyn.SceneBuilder("random")
    n_masses = draw(st.integers(1, 3))
    floor_pt = b.fixed_point()
    wall_pt = b.fixed_point(x=-1.0)
    total_mass = 0.0
    for i in range(n_masses):
        m = draw(st.floats(0.1, 5.0))
        total_mass += m
        body = b.point_mass(f"m{i}", mass=m, x=f"x{i}", y=f"y{i}")
        eps = draw(st.sampled_from([0.0, 0.3, 0.7, 1.0]))
        mu = draw(st.sampled_from([0.0, 0.2, 0.8]))
        b.unilateral(f"floor{i}", b.gap(f"floor{i}", floor_pt, body.point()), restitution=eps, friction=mu)
        b.unilateral(
            f"wall{i}",
            b.gap(f"wall{i}", wall_pt, body.point(), normal=(1.0, 0.0)),
            restitution=eps,
            friction=mu,
        )
        b.constant_force(f"gravity{i}", {f"y{i}": -m * G})
        b.initial(
            q={f"x{i}": draw(st.floats(-0.95, 0.5)), f"y{i}": draw(st.floats(0.0, 0.05))},
            u={f"x{i}": draw(st.floats(-3.0, 3.0)), f"y{i}": draw(st.floats(-3.0, 1.0))},
        )
    if draw(st.booleans()):
        m, w, h = draw(st.floats(0.2, 2.0)), 0.2, 0.1
        total_mass += m
        box = b.rigid_body("box", mass=m, inertia=m * (w**2 + h**2) / 12, x="bx", y="by", angle="th")
        mu = draw(st.sampled_from([0.0, 0.3, 0.9]))
        eps = draw(st.sampled_from([0.0, 0.5]))
        for side, dx in (("left", -w / 2), ("right", w / 2)):
            gap = b.gap(f"box_{side}", floor_pt, box.point(dx, -h / 2))
            b.unilateral(f"box_{side}", gap, restitution=eps, friction=mu)
        b.constant_force("box gravity", {"by": -m * G})
        b.initial(
            q={"bx": 0.0, "by": h / 2 + draw(st.floats(0.0, 0.05)), "th": draw(st.floats(-0.3, 0.3))},
            u={
                "bx": draw(st.floats(-2.0, 2.0)),
                "by": draw(st.floats(-2.0, 0.5)),
                "th": draw(st.floats(-5, 5)),
            },
        )
    return b.build(), total_mass


def _energy(scene, q, u):
    h = scene.h(q, u, 0.0)  # constant forces: V = -h^T q
    return scene.kinetic_energy(u) - float(h @ q)


def must_solve(solver: str, scene) -> bool:
    """Whether the solver is bound to solve every step of the scene."""
    exact = solver_class(solver).exact_for
    frictionless = not any(c.frictional for c in scene.contacts)
    return "any" in exact or solver == "lemke" or (frictionless and "symmetric-psd" in exact)


@pytest.mark.parametrize("solver", available())
@settings(max_examples=15)
@given(data=scenes())
def test_contact_laws_and_energy_at_every_step(solver, data):
    scene, total_mass = data
    stepper = nsdyn.MoreauMidpoint(scene, DT, solver=solver)
    try:
        _check_steps(scene, total_mass, stepper, steps=100)
    except nsdyn.StepFailure as failure:
        if must_solve(solver, scene):
            raise
        assert "was not solved" in str(failure) and solver in str(failure)
        event(f"{solver}: step failure on a frictional scene")


def _check_steps(scene, total_mass, stepper, steps):
    q, u = scene.q0.copy(), scene.u0.copy()
    contacts = scene.contacts
    v_scale = 1.0 + float(np.max(np.abs(u)))
    tol_v = 1e-6 * v_scale
    gain_bound = 0.5 * total_mass * (G * DT) ** 2
    for k in range(steps):
        t = k * DT
        qM = q + 0.5 * DT * u
        q_new, u_new = stepper.step(t, q, u)
        info = stepper.info
        e_gain = _energy(scene, q_new, u_new) - _energy(scene, q, u)
        balance = 0.0
        for j, c in enumerate(contacts):
            if not info.active[j]:
                assert info.impulse_normal[j] == 0.0 and info.impulse_tangent[j] == 0.0
                continue
            wn, wt = c.gap.jacobian(qM), c.gap.tangent_jacobian(qM)
            pn, pt = info.impulse_normal[j], info.impulse_tangent[j]
            p_scale = total_mass * v_scale
            gn_a, gn_e = wn @ u, wn @ u_new
            gt_a, gt_e = wt @ u, wt @ u_new
            balance += 0.5 * (pn * (gn_a + gn_e) + pt * (gt_a + gt_e))
            assert pn >= -1e-9 * p_scale
            assert gn_e + c.restitution * gn_a >= -tol_v
            assert pn * (gn_e + c.restitution * gn_a) <= tol_v * p_scale  # complementarity
            assert abs(pt) <= c.friction * pn + 1e-9 * p_scale
            assert pt * gt_e <= tol_v * p_scale  # friction never drives the slip
            if abs(gt_e) > tol_v and c.friction > 0:
                assert pt == pytest.approx(-np.sign(gt_e) * c.friction * pn, abs=1e-6 * p_scale)
        scale = total_mass * v_scale**2
        assert e_gain == pytest.approx(balance, abs=1e-7 * scale)
        assert e_gain <= gain_bound + 1e-7 * scale
        q, u = q_new, u_new


class _RecordingPGS(PGS):
    """PGS that records the warm start the stepper hands it."""

    def __init__(self, **options):
        super().__init__(**options)
        self.starts = []

    def solve_contact(self, problem, impulse0=None):
        self.starts.append(None if impulse0 is None else np.array(impulse0))
        return super().solve_contact(problem, impulse0=impulse0)


def test_the_last_steps_impulses_are_the_warm_start():
    """Each contact solve starts from the previous step's impulses (0 where a contact was inactive)."""
    scene = load_model("sliding_block").build()
    solver = _RecordingPGS()
    stepper = nsdyn.MoreauMidpoint(scene, 1e-3, solver=solver)
    q, u = scene.q0.copy(), scene.u0.copy()
    last_n, last_t = np.zeros(1), np.zeros(1)
    for k in range(300):
        n_before = len(solver.starts)
        q, u = stepper.step(k * 1e-3, q, u)
        info = stepper.info
        if len(solver.starts) > n_before:
            a = np.nonzero(info.active)[0]
            np.testing.assert_array_equal(solver.starts[n_before], np.concatenate([last_n[a], last_t[a]]))
        last_n, last_t = info.impulse_normal.copy(), info.impulse_tangent.copy()
    assert len(solver.starts) == 300  # the block rests on the floor: a solve every step
    # sliding at constant friction, then stuck: from the last step's answer one sweep suffices
    assert stepper.stats.solver_iterations <= 1.05 * stepper.stats.contact_solves
