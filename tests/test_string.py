from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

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


def _field(q: np.ndarray) -> np.ndarray:
    return np.column_stack((np.sin(q[:, 1]), np.cos(3 * q[:, 0]) * 0.5))


def _path(n: int, shift: float) -> np.ndarray:
    return _wavy(n) + np.array([shift, -0.5 * shift])


def _assert_move_alike(a: String, b: String, steps: int) -> None:
    """Step both strings under :func:`_field`; their positions and velocities agree, bit
    for bit."""
    for _ in range(steps):
        a.step_batch(_field, 0.07)
        b.step_batch(_field, 0.07)
    assert np.array_equal(a.state()[0], b.state()[0])
    assert np.array_equal(a.state()[1], b.state()[1])


@pytest.mark.parametrize("anchors", [True, False])
def test_a_reset_string_is_exactly_a_new_one(anchors: bool) -> None:
    p = Params(anchors=anchors).resolve(0.2)
    x0, x1 = _wavy(25), _wavy(25)[::-1] + np.array([0.3, -0.2])
    fresh = String(x1, p)
    reused = String(x0, p)
    for _ in range(30):
        reused.step_batch(_field, 0.07)  # some history to forget
    reused.reset(x1)
    assert np.array_equal(reused.anchors, fresh.anchors)
    _assert_move_alike(fresh, reused, 100)


@settings(max_examples=25, deadline=None)
@given(sizes=st.lists(st.integers(3, 60), min_size=1, max_size=6), anchors=st.booleans())
def test_a_resized_string_is_exactly_a_new_one(sizes: list[int], anchors: bool) -> None:
    # one string reset to every size in turn (growing, shrinking, back) moves, step by step,
    # exactly as a string built new for that size
    p = Params(anchors=anchors).resolve(0.2)
    reused = String(_path(20, 0.0), p)
    for _ in range(10):
        reused.step_batch(_field, 0.07)  # some history to forget
    for k, n in enumerate(sizes):
        x = _path(n, 0.1 * k)
        reused.reset(x)
        fresh = String(x, p)
        assert reused.n == fresh.n == n and len(reused.movable) == n - 2
        assert np.array_equal(reused.anchors, fresh.anchors)
        _assert_move_alike(fresh, reused, 40)
        assert len(reused.space.bodies) == n - 2
        assert len(reused.space.constraints) == (n - 1) + (n - 2 if anchors else 0)


def test_the_order_of_the_springs_in_the_space_does_not_change_the_physics() -> None:
    # the oracle: the same string built with pymunk directly, every link first, every tether
    # after them (the layout before the strings were resizable)
    import pymunk

    p = Params().resolve(0.2)
    x0 = _wavy(30)
    s = String(x0, p)
    space = pymunk.Space()
    space.iterations = 2
    space.damping = math.exp(-p.damping / p.mass)
    bodies = []
    for q in x0[1:-1]:
        b = pymunk.Body(p.mass, math.inf)
        b.position = (float(q[0]), float(q[1]))
        bodies.append(b)
    space.add(*bodies)
    fixed = space.static_body
    chain = [fixed, *bodies, fixed]
    ends = [tuple(map(float, x0[0]))] + [(0.0, 0.0)] * len(bodies) + [tuple(map(float, x0[-1]))]
    b_link = p.link_damping if p.link_damping is not None else p.damping
    links = [pymunk.DampedSpring(chain[i], chain[i + 1], ends[i], ends[i + 1], float(s.rest[i]),
                                 p.k_p, b_link) for i in range(len(x0) - 1)]
    tethers = [pymunk.DampedSpring(b, fixed, (0.0, 0.0), (float(a[0]), float(a[1])), 0.0,
                                   p.k_a, 0.0) for b, a in zip(bodies, s.anchors, strict=True)]
    space.add(*links, *tethers)
    for _ in range(300):
        f = _field(s.state()[0] + s.state()[1] * 0.07)
        s.step_batch(_field, 0.07)
        for b, fi in zip(bodies, f, strict=True):
            b.force = (float(fi[0]), float(fi[1]))
        space.step(0.07)
    x = np.array([tuple(b.position) for b in bodies])
    v = np.array([tuple(b.velocity) for b in bodies])
    assert np.array_equal(s.state()[0], x) and np.array_equal(s.state()[1], v)


def test_the_problem_pools_one_resizable_string_per_time_step() -> None:
    from rvp_pymunk import OccupancyGrid
    from rvp_pymunk.core.problem import Problem

    prob = Problem(np.array([[0.0, 0.0], [10.0, 0.0]]), OccupancyGrid(np.zeros((10, 60)), 0.2),
                   Params())
    pp = prob.params
    a = prob.string(_path(40, 0.0), pp)
    b = prob.string(_path(25, 0.0), pp)
    c = prob.string(_path(60, 0.0), pp)
    assert a is b is c and c.n == 60
    assert prob.string(_path(30, 0.0), pp, pooled=False) is not c
    # even a big shrink resizes (cheaper than freeing a space, whose springs come off the
    # static body oldest first), and growing back builds nothing new
    d = prob.string(_path(3, 0.0), pp)
    bodies = len(d._pool)
    e = prob.string(_path(60, 0.0), pp)
    assert d is e is c and e.n == 60 and len(e._pool) == bodies


def test_a_reset_string_forgets_a_velocity_callback() -> None:
    # a callback pass, then a reset: the next batch pass moves as a new string's
    p = Params().resolve(0.2)
    x = _path(30, 0.0)
    s = String(x, p)
    s.install_callback(lambda q: 5.0 * _field(q))
    for _ in range(20):
        s.step_callback(0.07)
    s.reset(x)
    _assert_move_alike(s, String(x, p), 50)


def test_a_refused_reset_changes_nothing() -> None:
    p = Params().resolve(0.2)
    s = String(_path(30, 0.0), p)
    before = (s.n, s.state()[0].copy(), s.anchors.copy())
    with pytest.raises(ValueError, match="anchor_path"):
        s.reset(_path(40, 0.0), anchor_path=_path(39, 0.0))
    assert s.n == before[0] and np.array_equal(s.state()[0], before[1])
    assert np.array_equal(s.anchors, before[2])
