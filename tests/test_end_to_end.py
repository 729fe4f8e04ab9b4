"""Slow end-to-end runs: every shipped scene, the drive scenes, a success-rate check.

Kept out of the default run (``-m 'not slow'``); CI runs them with ``pytest -m slow``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

import rvp_pymunk as rvp
from rvp_pymunk import dataset
from rvp_pymunk.cli import main

SCENES = Path(__file__).parent.parent / "scenes"
PLAN_SCENES = sorted(p for p in SCENES.glob("*.toml") if not p.stem.startswith("drive_"))
DRIVE_SCENES = sorted(SCENES.glob("drive_*.toml"))

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("scene", PLAN_SCENES, ids=[p.stem for p in PLAN_SCENES])
def test_every_scene_runs_and_animates(scene: Path, tmp_path: Path) -> None:
    code = main(["run", str(scene), "--out", str(tmp_path / "run")])
    r = json.loads((tmp_path / "run" / "result.json").read_text())
    assert code == (0 if r["safe"] else 1)
    assert r["safe"], f"{scene.name}: {r['status']}"
    code = main(["animate", str(scene), "--out", str(tmp_path / "anim"), "--every", "25"])
    assert code == 0
    assert (tmp_path / "anim" / "animation.gif").stat().st_size > 1000


@pytest.mark.parametrize("scene", DRIVE_SCENES, ids=[p.stem for p in DRIVE_SCENES])
def test_drive_scenes_reach_the_goal_without_collision(scene: Path, tmp_path: Path) -> None:
    # every scene, the person's too: the vehicle predicts where the person goes (without
    # that, tests/test_tracking.py, the person comes inside the margin)
    assert main(["drive", str(scene), "--out", str(tmp_path)]) == 0
    d = json.loads((tmp_path / "drive.json").read_text())
    assert d["reached_goal"] and not d["collision"]
    assert d["min_clearance"] >= d["safety_margin"]
    for m in d["moving"]:
        assert m["collision"] == (m["closest_approach"] < d["safety_margin"])
        assert not m["contact"]


def test_figures(tmp_path: Path) -> None:
    assert main(["figures", "--out", str(tmp_path)]) == 0
    assert len(list(tmp_path.glob("*.png"))) >= 5


@pytest.mark.parametrize("res", [0.1, 0.25])
def test_success_rate_on_feasible_random_scenarios(res: float) -> None:
    cfg = dataset.ScenarioConfig(resolution=res, map_size=(20.0, 20.0))
    ok = feasible = false_safe = 0
    for i in range(40):
        sc = dataset.scenario(i, 99, cfg)
        r = rvp.plan(sc.global_path, sc.grid, rvp.Params(safety_margin=sc.safety_margin))
        p = np.asarray(r.path)
        dense = np.concatenate([a + np.linspace(0, 1, 40)[:, None] * (b - a)
                                for a, b in zip(p[:-1], p[1:], strict=True)])
        clear = cKDTree(sc.grid.points).query(dense)[0].min() >= sc.safety_margin
        feasible += sc.feasible
        ok += clear and sc.feasible
        false_safe += r.safe and not clear
    assert false_safe == 0
    assert ok >= 0.95 * feasible
