from __future__ import annotations

import math

import numpy as np
import pytest

from rvp_pymunk import Params
from rvp_pymunk.string import String, link_forces


def _wavy(n: int) -> np.ndarray:
    t = np.linspace(0, 1, n)
    return np.column_stack((10 * t, 1.5 * np.sin(2 * np.pi * t) + 0.3 * t**2))


@pytest.mark.parametrize("tau", [0.0, 0.3, 0.8])
def test_anchors_make_the_initial_configuration_an_equilibrium(tau: float) -> None:
    p = Params(pretension=tau).resolve(0.2)
    x0 = _wavy(30)
    s = String(x0, p)
    net = link_forces(x0, s.rest, p.k_p)[1:-1] + p.k_a * (s.anchors - x0[1:-1])
    assert np.abs(net).max() < 1e-12
    # and pymunk agrees: from rest, a step with no obstacle force moves nothing
    for _ in range(20):
        s.step_batch(lambda q: np.zeros_like(q), 0.1)
    x, v = s.state()
    assert np.abs(x - x0[1:-1]).max() < 1e-9
    assert np.abs(v).max() < 1e-9


def test_pretension_gives_lateral_stiffness() -> None:
    # a straight chain: a sideways pull deflects it less with pretension than without
    x0 = np.column_stack((np.linspace(0, 10, 21), np.zeros(21)))
    deflection = {}
    for tau in (0.0, 0.6):
        p = Params(pretension=tau, anchor_ratio=0.05).resolve(0.2)
        s = String(x0, p)

        def pull(q: np.ndarray) -> np.ndarray:
            f = np.zeros_like(q)
            f[9, 1] = 0.5
            return f

        for _ in range(3000):
            s.step_batch(pull, 0.1)
        deflection[tau] = s.state()[0][9, 1]
    assert 0 < deflection[0.6] < 0.7 * deflection[0.0]


def test_endpoints_are_static_and_damping_is_exact() -> None:
    p = Params().resolve(0.2)
    x0 = _wavy(12)
    s = String(x0, p)
    assert s.space.damping == pytest.approx(math.exp(-p.damping / p.mass))
    s.set_positions(x0[1:-1] + 0.3)
    for _ in range(50):
        s.step_batch(lambda q: np.zeros_like(q), 0.05)
    full = s.positions()
    assert np.array_equal(full[0], x0[0]) and np.array_equal(full[-1], x0[-1])


def test_batch_and_callback_injection_give_identical_trajectories() -> None:
    p = Params().resolve(0.2)
    x0 = _wavy(25)

    def field(q: np.ndarray) -> np.ndarray:
        return np.column_stack((np.sin(q[:, 1]), np.cos(3 * q[:, 0]) * 0.5))

    a, b = String(x0, p), String(x0, p)
    b.install_callback(field)
    for _ in range(200):
        a.step_batch(field, 0.07)
        b.step_callback(0.07)
        xa, va = a.state()
        xb, vb = b.state()
        assert np.array_equal(xa, xb) and np.array_equal(va, vb)


@pytest.mark.parametrize("anchors", [True, False])
def test_a_reset_string_is_exactly_a_new_one(anchors: bool) -> None:
    p = Params(anchors=anchors).resolve(0.2)
    x0, x1 = _wavy(25), _wavy(25)[::-1] + np.array([0.3, -0.2])

    def field(q: np.ndarray) -> np.ndarray:
        return np.column_stack((np.sin(q[:, 1]), np.cos(3 * q[:, 0]) * 0.5))

    fresh = String(x1, p)
    reused = String(x0, p)
    for _ in range(30):
        reused.step_batch(field, 0.07)  # some history to forget
    reused.reset(x1)
    assert np.array_equal(reused.anchors, fresh.anchors)
    for _ in range(100):
        fresh.step_batch(field, 0.07)
        reused.step_batch(field, 0.07)
    assert np.array_equal(fresh.state()[0], reused.state()[0])
    assert np.array_equal(fresh.state()[1], reused.state()[1])
