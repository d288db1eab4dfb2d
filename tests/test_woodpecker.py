"""The woodpecker toy: the checks of its specification that need no reference data."""

from __future__ import annotations

import numpy as np
import pytest

import nsdyn
from nsdyn.modelfile import load_model


@pytest.fixture(scope="module")
def scene():
    return load_model("woodpecker").build()


def test_mass_matrix(scene):
    expected = [[4.8e-3, 4.5e-5, 6.75e-5], [4.5e-5, 4.55e-7, 6.75e-7], [6.75e-5, 6.75e-7, 1.7125e-6]]
    assert np.allclose(scene.mass_matrix, expected, rtol=1e-12)
    assert np.all(np.linalg.eigvalsh(scene.mass_matrix) > 0)


def test_forces(scene):
    zero = np.zeros(3)
    h0 = scene.h(zero, zero, 0.0)
    assert np.allclose(h0, [-0.047088, -4.4145e-4, -6.62175e-4], rtol=1e-12)
    q = np.array([0.3, 0.02, -0.05])
    c_phi = 0.0056
    d = q[1] - q[2]
    assert np.allclose(scene.h(q, zero, 0.0) - h0, [0.0, -c_phi * d, c_phi * d], rtol=1e-12, atol=1e-18)


def test_unloaded_spring_falls_freely(scene):
    q = np.array([0.0, 0.05, 0.05])
    acc = scene.inverse_mass @ scene.h(q, np.zeros(3), 0.0)
    assert np.allclose(acc, [-9.81, 0.0, 0.0], atol=1e-9)


def test_gaps_directions_and_thresholds(scene):
    q0 = scene.q0
    gaps = [c.gap.value(q0) for c in scene.contacts]
    assert gaps == pytest.approx([7.976e-3, -8.8e-7, 1.2009e-3], abs=2e-7)
    assert [c.name for c in scene.contacts] == ["beak", "lower edge", "upper edge"]
    wn = np.column_stack([c.gap.w0 for c in scene.contacts])
    wt = np.column_stack([c.gap.tangent_w0 for c in scene.contacts])
    assert np.allclose(wn, [[0, 0, 0], [0, 0.0058, -0.0058], [-0.02, 0, 0]])
    assert np.allclose(wt, [[1, 1, 1], [0.010, 0.0031, 0.0031], [-0.0051, 0, 0]])
    beak = scene.contacts[0].gap
    assert beak.value(np.array([0.0, 0.0, 0.12])) == pytest.approx(0.0, abs=1e-15)


def test_contact_two_active_from_the_first_step_and_never_with_three(scene):
    stepper = nsdyn.MoreauMidpoint(scene, 1e-4, solver="enum")
    run = stepper.run(3000, record_impulses=True)
    assert run.active[0].tolist() == [False, True, False]
    assert not np.any(run.active[:, 1] & run.active[:, 2])
    # the toy works its way down the pole
    assert run.coordinate("y")[-1] < -0.02
    assert run.stats.failures == 0
