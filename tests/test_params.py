from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import rvp_pymunk as rvp
from rvp_pymunk import Params, ParamsError


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("safety_margin", 0.0, "safety_margin: must be > 0"),
        ("safety_margin", float("nan"), "safety_margin: must be finite"),
        ("pretension", 1.0, "pretension: must be < 1"),
        ("zeta", -0.1, "zeta: must be >= 0"),
        ("max_steps", 10.5, "max_steps: expected an integer"),
        ("max_iters", 0, "max_iters: must be > 0"),
        ("spacing", "big", "spacing: expected a number"),
        ("rescue", 1, "rescue: expected true or false"),
        ("obstacle_gain", float("inf"), "obstacle_gain: must be finite"),
    ],
)
def test_invalid_field_names_field_and_reason(field: str, value: object, message: str) -> None:
    with pytest.raises(ParamsError, match=message):
        Params(**{field: value})


def test_params_are_frozen_and_keyword_only() -> None:
    p = Params()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.safety_margin = 1.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        Params(0.3)  # type: ignore[misc]


def test_replace_rejects_unknown_names() -> None:
    with pytest.raises(ParamsError, match="unknown field 'omgea'"):
        Params().replace(omgea=2.0)


@pytest.mark.parametrize("res", [0.05, 0.1, 0.2, 0.5])
def test_resolve_fills_every_derived_field(res: float) -> None:
    r = Params(safety_margin=0.3).resolve(res)
    for name in ("spacing", "obstacle_radius", "obstacle_decay", "field_cutoff",
                 "link_damping", "accel_tol", "out_spacing"):
        assert getattr(r, name) is not None and getattr(r, name) > 0
    assert r.spacing >= res  # masses no closer than a cell
    assert r.field_cutoff > r.obstacle_radius
    # derived constants follow the design: k_p = m w^2, k_a = c k_p, b = 2 m zeta w
    assert r.k_a == pytest.approx(r.anchor_ratio * r.mass * r.omega**2)
    assert r.damping == pytest.approx(2 * r.mass * r.zeta * r.omega)


def test_every_field_documents_unit_or_symbol() -> None:
    for name, doc in Params.describe():
        assert doc, name


def test_a_derived_field_out_of_range_names_the_fields_it_comes_from() -> None:
    """A user review: Params(mass=1e308) failed on link_damping, a field never set."""
    with pytest.raises(rvp.ParamsError, match=r"link_damping.*derived from mass, zeta and omega"):
        rvp.Params(mass=1e308).resolve(0.2)
    with pytest.raises(rvp.ParamsError, match=r"accel_tol.*derived from anchor_ratio, omega"):
        rvp.Params(omega=1e-300).resolve(0.2)
    # a field the caller set is named as it is, with nothing added
    with pytest.raises(rvp.ParamsError) as err:
        rvp.Params(link_damping=math.inf).resolve(0.2)
    assert "derived" not in str(err.value)


def test_complex_grid_values_are_refused() -> None:
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning on the way
        with pytest.raises(rvp.InputError, match="complex"):
            rvp.OccupancyGrid(np.zeros((3, 3)) + 1j, resolution=0.2)


def test_an_overflowing_stiffness_and_ragged_grid_values_are_clear_errors() -> None:
    """A review: Params(omega=1e200) raised OverflowError; ragged values a raw ValueError."""
    with pytest.raises(rvp.ParamsError, match="omega"):
        rvp.Params(omega=1e200).resolve(0.1)
    with pytest.raises(rvp.InputError, match="not an array of numbers"):
        rvp.OccupancyGrid([[0, 1], [0]], resolution=0.1)


def test_a_grid_beyond_max_coord_is_refused_and_world_coordinates_are_not() -> None:
    """A review: origin [1e300, 0] was accepted (and overflowed in the plot)."""
    with pytest.raises(rvp.InputError, match="beyond 1e\\+09 m"):
        rvp.OccupancyGrid(np.zeros((2, 2)), resolution=0.1, origin=(1e300, 0.0))
    utm = rvp.OccupancyGrid(np.zeros((2, 2)), resolution=0.1, origin=(5e5, 5.4e6))
    assert utm.origin.tolist() == [5e5, 5.4e6]
