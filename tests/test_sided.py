"""The sided field (rvp_pymunk.core.sided): one obstacle, one side of the string."""

from __future__ import annotations

import dataclasses
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage
from scipy.spatial import cKDTree

import rvp_pymunk as rvp
from rvp_pymunk.core.field import ObstacleField
from rvp_pymunk.core.planner import reshape
from rvp_pymunk.core.sided import OUTER_CELLS, SidedField, SidedForce
from rvp_pymunk.core.string import String

KW = {"a1": 0.55, "a3": 0.3, "n": 1.0, "cutoff": 1.5}


def _random_grid(seed: int, res: float) -> rvp.OccupancyGrid:
    rng = np.random.default_rng(seed)
    v = np.zeros((30, 40))
    for _ in range(int(rng.integers(1, 6))):
        i, j = int(rng.integers(0, 30)), int(rng.integers(0, 40))
        v[i:i + int(rng.integers(1, 6)), j:j + int(rng.integers(1, 8))] = 1.0
    return rvp.OccupancyGrid(v, resolution=res, origin=(-1.0, 2.0))


# the bar scene of tools/figure_sided.py: a 4 m x 0.6 m bar that the global path runs along
_SPEC = importlib.util.spec_from_file_location(
    "figure_sided", Path(__file__).resolve().parents[1] / "tools" / "figure_sided.py")
assert _SPEC is not None and _SPEC.loader is not None
_figure = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(_figure)
_bar, _across_bar = _figure.bar, _figure.across_bar
GLOBAL = _figure.GLOBAL.tolist()


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), res=st.sampled_from([0.05, 0.1, 0.25]),
       n=st.sampled_from([5, 48, 49, 300]))
def test_sided_field_weight_label_and_push(seed: int, res: float, n: int) -> None:
    # the weight is 1 - d / OUTER_CELLS at every node (d its distance to the nearest occupied
    # centre, in cells); any point of nonzero weight, inside the grid or not, has a zone;
    # the push is the field's own, bit for bit, however many points
    grid = _random_grid(seed, res)
    kw = {k: v * (res / 0.1) if k != "n" else v for k, v in KW.items()}
    fld = ObstacleField.compute(grid, **kw)
    sf = SidedField.of(fld, grid)
    pad = int(round((grid.origin[0] - fld.origin[0]) / res))
    d = ndimage.distance_transform_edt(np.pad(grid.values, pad) <= 0)
    np.testing.assert_allclose(sf.weight, np.clip(1.0 - d / OUTER_CELLS, 0.0, 1.0), atol=1e-12)
    assert np.all(sf.weight[np.pad(grid.values, pad) > 0] == 1.0)
    rng = np.random.default_rng(seed)
    x0, x1, y0, y1 = grid.extent
    pts = rng.uniform((x0 - 1.0, y0 - 1.0), (x1 + 1.0, y1 + 1.0), size=(n, 2))
    f, w, coords = sf.sample(pts, 1.3)
    assert np.array_equal(f, fld.sample(pts, 1.3))
    assert np.all((w >= 0.0) & (w <= 1.0))
    assert np.all(sf.zone_of(coords)[w > 0] > 0)
    many = rng.uniform((x0 - 1.0, y0 - 1.0), (x1 + 1.0, y1 + 1.0), size=(4000, 2))
    w, zone = sf.at(many)
    assert np.all(zone[w > 0] > 0)
    # nothing beyond OUTER_CELLS of an occupied centre, plus the reach of a bilinear node
    # (a cell's diagonal), in or out of the grid; 1 at each centre
    centres = grid.cell_points
    d_many = cKDTree(centres).query(many)[0]
    assert np.all(w[d_many >= (OUTER_CELLS + math.sqrt(2.0)) * res] == 0.0)
    np.testing.assert_allclose(sf.at(centres)[0], 1.0, atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.sampled_from([1, 7, 48, 49, 200]))
def test_zone_and_weight_are_those_of_the_nearest_node_and_the_interpolation(
        seed: int, n: int) -> None:
    # sample's weight is the bilinear interpolation of the weight channel (map_coordinates,
    # zero outside), and zone_of the label of the node nearest each point, in the grid or
    # out of it: against a brute-force search over every node's position
    grid = _random_grid(seed, 0.1)
    fld = ObstacleField.compute(grid, **KW)
    sf = SidedField.of(fld, grid)
    rng = np.random.default_rng(seed)
    x0, x1, y0, y1 = grid.extent
    pts = rng.uniform((x0 - 2.0, y0 - 2.0), (x1 + 2.0, y1 + 2.0), size=(n, 2))
    _, w, coords = sf.sample(pts, 1.0)
    h, wd = sf.label.shape
    rows, cols = np.mgrid[0:h, 0:wd]
    node_xy = np.column_stack((fld.origin[0] + (cols.ravel() + 0.5) * fld.res,
                               fld.origin[1] + (rows.ravel() + 0.5) * fld.res))
    nearest = np.argmin(((pts[:, None, :] - node_xy[None]) ** 2).sum(axis=2), axis=1)
    assert np.array_equal(sf.zone_of(coords), sf.label.ravel()[nearest])
    # every node its own "zone": the node itself, not only its label, is the nearest one
    numbered = dataclasses.replace(sf, label=np.arange(h * wd).reshape(h, wd))
    assert np.array_equal(numbered.zone_of(coords), nearest)
    rc = np.vstack(((pts[:, 1] - fld.origin[1]) / fld.res - 0.5,
                    (pts[:, 0] - fld.origin[0]) / fld.res - 0.5))
    want = ndimage.map_coordinates(sf.weight, rc, order=1, mode="constant", cval=0.0,
                                   prefilter=False)
    np.testing.assert_allclose(w, want, rtol=0.0, atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), res=st.sampled_from([0.05, 0.1, 0.25]))
def test_sided_force_is_the_papers_field_beyond_the_zones_and_sided_within(
        seed: int, res: float) -> None:
    grid = _random_grid(seed, res)
    kw = {k: v * (res / 0.1) if k != "n" else v for k, v in KW.items()}
    fld = ObstacleField.compute(grid, **kw)
    sf = SidedField.of(fld, grid)
    rng = np.random.default_rng(seed)
    x0, x1, y0, y1 = grid.extent
    # a wavy string across the grid
    t = np.linspace(0.0, 1.0, 60)
    start = np.column_stack((x0 + (x1 - x0) * t,
                             0.5 * (y0 + y1) + 0.3 * (y1 - y0) * np.sin(6.0 * t + seed)))
    force = SidedForce(sf, 1.7, start)
    pts = start[1:-1] + rng.normal(scale=2 * res, size=(58, 2))
    f = force(pts)
    paper = fld.sample(pts, 1.7)
    w, zone = sf.at(pts)
    far = w == 0.0
    assert np.array_equal(f[far], paper[far])  # the same bits beyond the zones
    n = force.normals
    assert np.allclose(np.hypot(n[:, 0], n[:, 1]), 1.0)
    for k in np.flatnonzero(w > 0.0):
        s = force.sides[int(zone[k])]
        expect = (1.0 - w[k]) * paper[k] + w[k] * s * math.hypot(*paper[k]) * n[k]
        np.testing.assert_allclose(f[k], expect, rtol=1e-12, atol=1e-12)
    # the push keeps the paper's magnitude where the weight is 1
    full = w == 1.0
    np.testing.assert_allclose(np.hypot(*f[full].T), np.hypot(*paper[full].T), rtol=1e-12,
                               atol=1e-300)


def test_a_zone_keeps_the_side_it_was_first_given() -> None:
    grid = _bar()
    fld = ObstacleField.compute(grid, **KW)
    z = SidedField.of(fld, grid)
    start = np.column_stack((np.linspace(2.0, 18.0, 161), np.full(161, 5.0)))
    force = SidedForce(z, 1.0, start)
    inner = start[1:-1]
    f1 = force(inner)
    w, zone = z.at(inner)
    inside = w > 0.5  # where the sided push outweighs the paper's
    assert inside.sum() > 20 and len(set(zone[inside].tolist())) == 1
    side = force.sides[int(zone[inside][0])]
    # every mass deep in the bar is pushed to the same side, though the paper's field
    # pushes the bar's two ends to opposite sides
    paper = fld.sample(inner, 1.0)
    assert len(set(np.sign(paper[inside, 1][np.abs(paper[inside, 1]) > 1e-9]).tolist())) == 2
    assert np.all(np.sign(f1[inside, 1]) == side)
    # the masses move to where the paper's field pushes the other way on balance (a
    # force new to them would choose the other side): the side stays
    for shift in np.arange(0.05, 0.6, 0.05):
        moved = inner.copy()
        moved[inside] -= side * np.array([0.0, shift])
        fresh = SidedForce(z, 1.0, start)
        fresh(moved)
        if fresh.sides[int(zone[inside][0])] != side:
            break
    else:
        raise AssertionError("no shift turns the paper's balance")
    f2 = force(moved)
    w2, _ = z.at(moved)
    assert force.sides == {int(zone[inside][0]): side}
    assert np.all(np.sign(f2[w2 > 0.5, 1]) == side)


def test_papers_field_splits_the_string_across_a_bar_and_the_sided_restart_does_not() -> None:
    grid = _bar()
    p = rvp.Params(safety_margin=0.3, rescue=False)
    one = reshape(GLOBAL, grid, p)
    assert not one.safe and one.min_clearance < grid.resolution
    split = _across_bar(one.history[0].masses)
    assert split.min() < -0.3 and split.max() > 0.3  # bulges on both sides of the bar
    r = rvp.plan(GLOBAL, grid, p)
    assert r.safe and r.min_clearance >= 0.3 and not r.rescued
    beside = _across_bar(r.path)
    assert np.all(beside > 0.3) or np.all(beside < -0.3)  # one side of the bar
    # the restart: the pass after the paper's first began from the global path
    second = r.history[1].masses
    assert np.allclose(second[[0, -1]], GLOBAL)


@pytest.mark.parametrize("angle", [10.0, 20.0])
def test_callback_injection_gives_the_same_sided_plan(angle: float) -> None:
    grid = _bar(angle)
    p = rvp.Params(safety_margin=0.3, rescue=False)
    a = rvp.plan(GLOBAL, grid, p)
    b = rvp.plan(GLOBAL, grid, p, injection="callback")
    assert a.iterations >= 2 and a.safe
    assert np.array_equal(a.path, b.path) and a.steps == b.steps


def test_a_whole_string_force_sees_every_mass_once_a_step() -> None:
    x0 = np.column_stack((np.linspace(0.0, 4.0, 9), np.zeros(9)))
    seen: list[np.ndarray] = []

    def pull(q: np.ndarray) -> np.ndarray:
        seen.append(q.copy())
        return np.column_stack((np.zeros(len(q)), 0.1 * np.arange(len(q))))

    pull.whole_string = True  # type: ignore[attr-defined]
    a = String(x0, rvp.Params().resolve(0.1))
    b = String(x0, rvp.Params().resolve(0.1))
    a.install_callback(pull)
    for _ in range(5):
        a.step_callback(0.05)
    assert len(seen) == 5 and all(s.shape == (7, 2) for s in seen)
    for _ in range(5):
        b.step_batch(pull, 0.05)
    # the batch step predicts the positions the callbacks saw, and moves the same
    assert all(np.array_equal(s, t) for s, t in zip(seen[:5], seen[5:], strict=True))
    assert np.array_equal(a.positions(), b.positions())


def test_a_mass_that_leaves_one_zone_and_enters_another_gets_the_new_zones_side() -> None:
    # two boxes, two zones: a mass pushed up out of one, then down into the other, gets the
    # second zone's own side (its push chose it), not the first zone's remembered one
    v = np.zeros((40, 80))
    v[18:22, 10:20] = 1.0
    v[18:22, 50:60] = 1.0
    g = rvp.OccupancyGrid(v, resolution=0.1)
    fld = ObstacleField.compute(g, **KW)
    sf = SidedField.of(fld, g)
    start = np.column_stack((np.linspace(0.0, 8.0, 81), np.full(81, 2.0)))
    force = SidedForce(sf, 1.0, start)
    q = start[1:-1].copy()
    q[:, 1] = 3.5  # every mass clear of both zones
    a = q.copy()
    a[14] = (1.5, 2.02)  # above the first box's centre line: pushed up
    force(a)
    assert list(force.sides.values()) == [1.0]
    assert not np.any(sf.at(q)[0])  # no mass in a zone
    assert np.array_equal(force(q), fld.sample(q, 1.0))
    b = q.copy()
    b[14] = (5.5, 1.98)  # below the second box's centre line: pushed down
    fb = force(b)
    assert sorted(force.sides.values()) == [-1.0, 1.0]
    assert fb[14, 1] < 0.0
    # the same as a force that never saw the first zone
    fresh = SidedForce(sf, 1.0, start)
    assert np.array_equal(fresh(b), fb)


def test_a_sided_force_must_see_the_whole_string() -> None:
    grid = _bar()
    fld = ObstacleField.compute(grid, **KW)
    start = np.column_stack((np.linspace(2.0, 18.0, 41), np.full(41, 5.0)))
    force = SidedForce(SidedField.of(fld, grid), 1.0, start)
    with pytest.raises(ValueError, match="39 movable masses"):
        force(start[1:2])
