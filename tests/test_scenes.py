from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import rvp_pymunk as rvp
from rvp_pymunk.scenes import load_scene

SCENES = sorted((Path(__file__).parent.parent / "scenes").glob("*.toml"))


def test_the_project_ships_the_papers_situations() -> None:
    names = {p.stem for p in SCENES}
    for want in ("free_space", "one_obstacle", "several_obstacles", "odd_shape",
                 "several_iterations", "random_clutter", "depot", "berlin", "tb3_sandbox"):
        assert want in names


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_every_shipped_scene_loads_and_validates(path: Path) -> None:
    s = load_scene(path)
    assert s.global_path.shape[1] == 2 and len(s.global_path) >= 2
    assert isinstance(s.params, rvp.Params)
    assert s.grid.values.ndim == 2 and s.grid.resolution > 0
    # start and goal of every shipped scene are valid (clear of obstacles)
    clr = s.grid.clearance(s.global_path[[0, -1]])
    assert np.all(clr >= s.params.safety_margin)


def _write(tmp_path: Path, text: str, name: str = "x.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


GOOD_ENV = '[environment]\nkind = "shapes"\nextent = [0, 10, 0, 10]\nresolution = 0.2\n'
GOOD_PATH = "[path]\npoints = [[1, 1], [9, 9]]\n"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("this is = = not toml", "not valid TOML"),
        (GOOD_ENV, r"\[path\]: missing"),
        (GOOD_PATH, r"\[environment\]: missing"),
        (GOOD_ENV + "[path]\npoints = [[1, 1]]\n", r"\[path\].points: need at least 2 points"),
        (GOOD_ENV + "[path]\npoints = [[1, nan], [2, 2]]\n", r"\[path\].points: .*NaN"),
        (GOOD_ENV + "[path]\npionts = [[1, 1], [2, 2]]\n", "did you mean 'points'"),
        (GOOD_ENV + GOOD_PATH + "[params]\nsafety_marign = 0.3\n", "did you mean 'safety_margin'"),
        (GOOD_ENV + GOOD_PATH + "[params]\nsafety_margin = -1\n",
         r"\[params\].safety_margin: must be > 0"),
        (GOOD_ENV.replace('"shapes"', '"shape"') + GOOD_PATH, "did you mean 'shapes'"),
        ('[environment]\nkind = "ros_yaml"\nfile = "missing.yaml"\n' + GOOD_PATH,
         r"\[environment\].file: no such file: missing.yaml"),
        (GOOD_ENV.replace("resolution = 0.2", "resolution = 0") + GOOD_PATH,
         r"\[environment\].resolution: must be > 0"),
        (GOOD_ENV + '[[environment.shapes]]\ntype = "circle"\ncenter = [5, 5]\n' + GOOD_PATH,
         r"shapes\[0\].radius: missing"),
        (GOOD_ENV + '[[environment.shapes]]\ntype = "circel"\n' + GOOD_PATH, "did you mean 'circle'"),
        (GOOD_ENV + "[path]\nfile = 'nope.csv'\n", r"\[path\].file: no such file"),
        # a review: a NUL in a file name was a ValueError traceback from Path.resolve()
        ('[environment]\nkind = "ros_yaml"\nfile = "a\\u0000b.yaml"\n' + GOOD_PATH,
         r"\[environment\].file: expected a file name, got 'a\\x00b.yaml'"),
        ("colour = 1\n" + GOOD_ENV + GOOD_PATH, "colour: unknown key"),
        (GOOD_ENV.replace("[0, 10, 0, 10]", "[0, 1e300, 0, 10]") + GOOD_PATH,
         r"\[environment\].extent: a grid of .* is too large"),
    ],
)
def test_bad_scenes_name_the_file_and_the_key(tmp_path: Path, text: str, message: str) -> None:
    p = _write(tmp_path, text)
    with pytest.raises(rvp.InputError, match=message) as info:
        load_scene(p)
    assert str(p) in str(info.value)


def test_path_from_csv_and_added_shapes_keep_the_stale_map(tmp_path: Path) -> None:
    (tmp_path / "p.csv").write_text("x,y\n1,1\n5,5\n9,9\n")
    p = _write(tmp_path, GOOD_ENV + '[[environment.shapes]]\ntype = "circle"\n'
               'center = [5, 5]\nradius = 1\n[path]\nfile = "p.csv"\n')
    s = load_scene(p)
    np.testing.assert_array_equal(s.global_path, [[1, 1], [5, 5], [9, 9]])
    assert s.stale_grid is not None and s.stale_grid.values.sum() == 0
    assert s.grid.values.sum() > 0


def test_missing_scene_file_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(rvp.InputError, match="cannot read scene file"):
        load_scene(tmp_path / "none.toml")
