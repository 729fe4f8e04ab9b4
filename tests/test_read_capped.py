"""``_shared.files.read_capped``: the one bounded read behind scene files and maps."""

from __future__ import annotations

from pathlib import Path

import pytest

from rvp_pymunk._shared.files import read_capped
from rvp_pymunk.errors import InputError
from rvp_pymunk.io import mapfile, scenes


@pytest.mark.parametrize(("size", "cap"), [(0, 0), (0, 5), (5, 5), (6, 5), (1000, 999)])
def test_the_bytes_iff_the_file_fits(tmp_path: Path, size: int, cap: int) -> None:
    f = tmp_path / "f.bin"
    data = bytes(range(256)) * (size // 256 + 1)
    f.write_bytes(data[:size])
    got = read_capped(f, cap)
    assert got == (data[:size] if size <= cap else None)


def test_both_callers_name_the_file_and_their_limit(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    f = tmp_path / "big.toml"
    f.write_bytes(b"#" * 101)
    monkeypatch.setattr(scenes, "MAX_SCENE_BYTES", 100)
    with pytest.raises(InputError, match=r"big\.toml: scene file larger than 100 bytes"):
        scenes.load_scene(f)
    with pytest.raises(InputError, match=r"big\.toml.*larger than 100 bytes"):
        mapfile.read_bytes(f, "map", limit=100)
    with pytest.raises(InputError, match=r"nowhere\.toml: cannot read scene file"):
        scenes.load_scene(tmp_path / "nowhere.toml")
