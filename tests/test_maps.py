"""Map readers: real ROS and Moving AI maps against an independent decoding, synthetic images
for every map_io mode, the write/read round trip, point clouds and every bad input."""

from __future__ import annotations

import logging
import math
import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from rvp_pymunk.environment import OccupancyGrid
from rvp_pymunk.errors import InputError
from rvp_pymunk.maps import (
    load_grid,
    read_image,
    read_movingai,
    read_point_cloud,
    read_ros_yaml,
    write_ros_yaml,
)

MAPS = Path(__file__).resolve().parent.parent / "scenes" / "maps"
NAV2 = ["tb3_sandbox", "depot"]
MOVINGAI = ["arena", "random-64-64-20", "Berlin_1_256", "lak503d"]


# -- independent decoders (no code of the package) -------------------------------------------
def read_p5(path: Path) -> np.ndarray:
    """A binary PGM (P5, maxval 255) in file order: row 0 is the top of the image."""
    data = path.read_bytes()
    assert data[:2] == b"P5"
    pos, fields = 2, list[int]()
    while len(fields) < 3:
        c = data[pos : pos + 1]
        if c.isspace():
            pos += 1
        elif c == b"#":
            pos = data.index(b"\n", pos) + 1
        else:
            end = pos
            while not data[end : end + 1].isspace():
                end += 1
            fields.append(int(data[pos:end]))
            pos = end
    width, height, maxval = fields
    assert maxval == 255
    pos += 1  # exactly one whitespace byte before the raster
    assert len(data) - pos == width * height
    return np.frombuffer(data, dtype=np.uint8, offset=pos).reshape(height, width)


def read_flat_yaml(path: Path) -> dict[str, str]:
    out = {}
    for line in path.read_text().splitlines():
        key, _, value = line.partition(":")
        out[key.strip()] = value.strip()
    return out


def yaml_list(text: str) -> list[float]:
    return [float(v) for v in text.strip("[]").split(",")]


def write_pgm(path: Path, rows: list[list[int]]) -> Path:
    """Write a P5 PGM by hand; ``rows[0]`` is the top of the image."""
    h, w = len(rows), len(rows[0])
    path.write_bytes(f"P5\n{w} {h}\n255\n".encode() + bytes(v for row in rows for v in row))
    return path


def write_yaml(path: Path, image: str, **keys: object) -> Path:
    """A map_server YAML; a key given as None is left out."""
    fields: dict[str, object] = {
        "image": image,
        "resolution": 0.5,
        "origin": "[0.0, 0.0, 0.0]",
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.25,
    }
    fields.update(keys)
    path.write_text("".join(f"{k}: {v}\n" for k, v in fields.items() if v is not None))
    return path


def one_row_map(tmp_path: Path, pixels: list[int], **keys: object) -> Path:
    write_pgm(tmp_path / "m.pgm", [pixels])
    image = keys.pop("image", "m.pgm")
    return write_yaml(tmp_path / "m.yaml", image, **keys)  # type: ignore[arg-type]


# -- real ROS maps -----------------------------------------------------------------------------
@pytest.mark.parametrize("name", NAV2)
def test_nav2_map_matches_independent_decoding(name: str) -> None:
    meta = read_flat_yaml(MAPS / "nav2" / f"{name}.yaml")
    pix = read_p5(MAPS / "nav2" / meta["image"])
    occ_t, free_t = float(meta["occupied_thresh"]), float(meta["free_thresh"])
    p = (255.0 - pix) / 255.0
    occupied, free = p > occ_t, p < free_t
    unknown = ~occupied & ~free
    assert occupied.sum() > 100 and free.sum() > 1000

    g = read_ros_yaml(MAPS / "nav2" / f"{name}.yaml", unknown="free")
    assert g.shape == pix.shape
    assert g.resolution == float(meta["resolution"])
    assert g.origin.tolist() == yaml_list(meta["origin"])[:2]
    np.testing.assert_array_equal(g.values, occupied[::-1].astype(float))

    default = read_ros_yaml(MAPS / "nav2" / f"{name}.yaml")
    assert default.values.sum() == occupied.sum() + unknown.sum()
    half = read_ros_yaml(MAPS / "nav2" / f"{name}.yaml", unknown=0.5)
    assert half.values.sum() == occupied.sum() + 0.5 * unknown.sum()


def test_nav2_known_counts() -> None:
    # tb3_sandbox: 205 grey is p = 50/255 = 0.19608 > free_thresh 0.196, so it is unknown
    tb3 = read_ros_yaml(MAPS / "nav2" / "tb3_sandbox.yaml", unknown="free")
    assert int(tb3.values.sum()) == 870
    assert int(read_ros_yaml(MAPS / "nav2" / "tb3_sandbox.yaml").values.sum()) == 870 + 138683
    # depot: free_thresh 0.25, so its 205 grey is free
    depot = read_ros_yaml(MAPS / "nav2" / "depot.yaml")
    assert depot.shape == (307, 604) and int(depot.values.sum()) == 5947


def test_row_flip_puts_top_of_image_at_high_y() -> None:
    pix = read_p5(MAPS / "nav2" / "depot.pgm")
    top = (255.0 - pix[0]) / 255.0 > 0.65
    col = int(np.argmax(top))
    assert top[col]
    g = read_ros_yaml(MAPS / "nav2" / "depot.yaml")
    h = g.shape[0]
    np.testing.assert_array_equal(g.values[h - 1] == 1.0, top)
    expected = g.origin + np.array([col + 0.5, h - 0.5]) * g.resolution
    assert np.min(np.hypot(*(g.points - expected).T)) < 1e-9


def test_row_flip_synthetic(tmp_path: Path) -> None:
    write_pgm(tmp_path / "m.pgm", [[0, 254, 254], [254, 254, 254]])  # black pixel top left
    g = read_ros_yaml(write_yaml(tmp_path / "m.yaml", "m.pgm", origin="[1.0, 2.0, 0.0]"))
    assert g.values.tolist() == [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]
    assert g.points.tolist() == [[1.25, 2.75]]


# -- map_io modes on synthetic images ----------------------------------------------------------
def test_trinary_thresholds_are_strict(tmp_path: Path) -> None:
    # p = 1 is not > occupied_thresh 1, p = 0 is not < free_thresh 0: both unknown (map_io)
    path = one_row_map(tmp_path, [0, 255], occupied_thresh=1.0, free_thresh=0.0)
    assert read_ros_yaml(path, unknown=0.5).values.tolist() == [[0.5, 0.5]]
    loose = one_row_map(tmp_path, [0, 255], occupied_thresh=0.99, free_thresh=0.01)
    assert read_ros_yaml(loose, unknown=0.5).values.tolist() == [[1.0, 0.0]]


@pytest.mark.parametrize("negate", ["1", "true", "True"])
def test_negate(tmp_path: Path, negate: str) -> None:
    # p = v / 255: 0 free, 254 and 205 (p = 0.80) occupied, 100 (p = 0.39) unknown
    path = one_row_map(tmp_path, [0, 254, 205, 100], negate=negate)
    assert read_ros_yaml(path, unknown=0.5).values.tolist() == [[0.0, 1.0, 1.0, 0.5]]
    plain = one_row_map(tmp_path, [0, 254, 205, 100], negate="false")
    assert read_ros_yaml(plain, unknown=0.5).values.tolist() == [[1.0, 0.0, 0.0, 0.5]]


def test_scale_mode(tmp_path: Path) -> None:
    # p = (255 - v)/255; between 0.25 and 0.65 the weight is rint(100 (p - 0.25) / 0.4) / 100:
    # v = 128: p = 0.49804 -> 62; v = 150: p = 0.41176 -> 40; v = 159: p = 0.37647 -> 32
    path = one_row_map(tmp_path, [0, 254, 128, 150, 159], mode="scale")
    assert read_ros_yaml(path).values.tolist() == [[1.0, 0.0, 0.62, 0.40, 0.32]]


def test_scale_mode_transparent_is_unknown(tmp_path: Path) -> None:
    rgba = np.array([[[128, 128, 128, 255], [128, 128, 128, 200], [0, 0, 0, 0]]], np.uint8)
    Image.fromarray(rgba, mode="RGBA").save(tmp_path / "a.png")
    path = write_yaml(tmp_path / "a.yaml", "a.png", mode="scale")
    assert read_ros_yaml(path, unknown=0.3).values.tolist() == [[0.62, 0.3, 0.3]]
    assert read_ros_yaml(path, unknown="free").values.tolist() == [[0.62, 0.0, 0.0]]


def test_transparent_value_of_a_16_bit_grey_png_is_transparent(tmp_path: Path) -> None:
    """A review: a 16-bit grey PNG's tRNS entry (GraphicsMagick: matte) was ignored, so its
    transparent white read as free; 8-bit grey PNGs were right."""
    Image.fromarray(np.array([[0, 65535, 32896]], np.uint16)).save(
        tmp_path / "g.png", transparency=65535
    )
    path = write_yaml(tmp_path / "g.yaml", "g.png", mode="scale")
    assert read_ros_yaml(path, unknown=0.3).values.tolist() == [[1.0, 0.3, 0.62]]
    # trinary averages the alpha in: transparent white is p = 0.25, not below free_thresh 0.25
    trinary = write_yaml(tmp_path / "t.yaml", "g.png")
    assert read_ros_yaml(trinary, unknown=0.3).values.tolist() == [[1.0, 0.3, 0.3]]
    Image.fromarray(np.array([[0, 255, 128]], np.uint8)).save(tmp_path / "g.png", transparency=255)
    assert read_ros_yaml(path, unknown=0.3).values.tolist() == [[1.0, 0.3, 0.62]]


def test_raw_mode(tmp_path: Path) -> None:
    # the value itself: 0..100 is the weight v/100, above is unknown; negate is ignored
    path = one_row_map(tmp_path, [0, 50, 100, 101, 255], mode="raw", negate=1)
    assert read_ros_yaml(path, unknown=0.9).values.tolist() == [[0.0, 0.5, 1.0, 0.9, 0.9]]
    assert read_ros_yaml(path, unknown="free").values.tolist() == [[0.0, 0.5, 1.0, 0.0, 0.0]]


def test_colour_channels_are_averaged(tmp_path: Path) -> None:
    # (255, 255, 0): mean 170, p = 0.333 -> unknown (luminance 226 would say free)
    # (0, 0, 255): mean 85, p = 0.667 -> occupied
    rgb = np.array([[[255, 255, 0], [0, 0, 255], [255, 255, 255]]], np.uint8)
    Image.fromarray(rgb, mode="RGB").save(tmp_path / "c.png")
    path = write_yaml(tmp_path / "c.yaml", "c.png")
    assert read_ros_yaml(path, unknown=0.5).values.tolist() == [[0.5, 1.0, 0.0]]


def test_trinary_averages_alpha_in(tmp_path: Path) -> None:
    # transparent white: (255 * 3 + 0) / 4 = 191.25, p = 0.25 -> not < free_thresh 0.2
    rgba = np.array([[[255, 255, 255, 0], [255, 255, 255, 255]]], np.uint8)
    Image.fromarray(rgba, mode="RGBA").save(tmp_path / "t.png")
    path = write_yaml(tmp_path / "t.yaml", "t.png", free_thresh=0.2)
    assert read_ros_yaml(path, unknown=0.5).values.tolist() == [[0.5, 0.0]]


@pytest.mark.parametrize(("policy", "weight"), [("occupied", 1.0), ("free", 0.0), (0.25, 0.25)])
def test_unknown_policy(tmp_path: Path, policy: str | float, weight: float) -> None:
    path = one_row_map(tmp_path, [0, 205, 254], free_thresh=0.196)
    assert read_ros_yaml(path, unknown=policy).values.tolist() == [[1.0, weight, 0.0]]


@pytest.mark.parametrize("policy", ["maybe", 1.5, -0.1, math.nan, True])
def test_bad_unknown_policy(tmp_path: Path, policy: object) -> None:
    path = one_row_map(tmp_path, [0])
    with pytest.raises(InputError, match="unknown") as err:
        read_ros_yaml(path, unknown=policy)  # type: ignore[arg-type]
    assert str(path) in str(err.value)


def test_yaw_rotates_occupied_cells(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    res, yaw, x0, y0 = 0.5, math.pi / 6, 1.0, -2.0
    rows = [[254] * 30 for _ in range(20)]
    cells = [(2, 3), (10, 25), (17, 8), (5, 14)]  # (image row, column), spread out
    for r, c in cells:
        rows[r][c] = 0
    for r in range(12, 16):  # a 4 x 6 block
        for c in range(18, 24):
            rows[r][c] = 0
    write_pgm(tmp_path / "m.pgm", rows)
    path = write_yaml(tmp_path / "m.yaml", "m.pgm", resolution=res, origin=f"[{x0}, {y0}, {yaw}]")
    with caplog.at_level(logging.WARNING, logger="rvp_pymunk.maps"):
        g = read_ros_yaml(path)
    assert any("yaw" in rec.getMessage() for rec in caplog.records)
    assert abs(int(g.values.sum()) - (len(cells) + 24)) <= 3
    # an isolated cell lands where the rotation about the origin puts its centre
    for r, c in cells:
        i = 20 - 1 - r  # grid row (row 0 at the origin)
        u, v = (c + 0.5) * res, (i + 0.5) * res
        world = np.array(
            [x0 + math.cos(yaw) * u - math.sin(yaw) * v, y0 + math.sin(yaw) * u + math.cos(yaw) * v]
        )
        jj, ii = np.floor((world - g.origin) / res).astype(int)
        assert g.values[ii, jj] == 1.0
        assert np.min(np.hypot(*(g.points - world).T)) <= res / math.sqrt(2) + 1e-12
    # the grid covers the rotated map
    corners = [(0, 0), (30 * res, 0), (0, 20 * res), (30 * res, 20 * res)]
    xs = [x0 + math.cos(yaw) * a - math.sin(yaw) * b for a, b in corners]
    xmin, xmax, _, _ = g.extent
    assert xmin == pytest.approx(min(xs)) and xmax >= max(xs) - 1e-9


def test_yaw_zero_is_exact_and_silent(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    path = one_row_map(tmp_path, [0, 254, 0], origin="[3.0, 4.0, 0.0]")
    with caplog.at_level(logging.WARNING, logger="rvp_pymunk.maps"):
        g = read_ros_yaml(path)
    assert not caplog.records
    assert g.values.tolist() == [[1.0, 0.0, 1.0]] and g.origin.tolist() == [3.0, 4.0]


# -- write / read round trip -------------------------------------------------------------------
def test_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    values = np.where(rng.random((23, 31)) < 0.3, rng.uniform(0.1, 2.0, (23, 31)), 0.0)
    grid = OccupancyGrid(values, resolution=0.037, origin=(-1.234567891, 5.5))
    write_ros_yaml(grid, tmp_path / "out.yaml")
    assert sorted(os.listdir(tmp_path)) == ["out.pgm", "out.yaml"]  # no temporary files left
    back = read_ros_yaml(tmp_path / "out.yaml")
    np.testing.assert_array_equal(back.values, (values > 0).astype(float))
    assert back.resolution == grid.resolution
    assert back.origin.tolist() == grid.origin.tolist()
    pix = read_p5(tmp_path / "out.pgm")  # first image row = top grid row, occupied 0, free 254
    np.testing.assert_array_equal(pix, np.where(values[::-1] > 0, 0, 254))
    meta = read_flat_yaml(tmp_path / "out.yaml")
    assert meta["mode"] == "trinary" and meta["negate"] == "0"
    assert yaml_list(meta["origin"])[2] == 0.0


def test_round_trip_png_and_overwrite(tmp_path: Path) -> None:
    first = OccupancyGrid([[1, 0], [0, 0]], resolution=0.1)
    second = OccupancyGrid([[0, 0], [0, 1]], resolution=0.1, origin=(2.0, 3.0))
    write_ros_yaml(first, tmp_path / "m.yaml", image="first.png")
    write_ros_yaml(second, tmp_path / "m.yaml", image="m.png")
    back = read_ros_yaml(tmp_path / "m.yaml")
    assert back.values.tolist() == [[0.0, 0.0], [0.0, 1.0]]
    assert back.origin.tolist() == [2.0, 3.0]
    assert "image: m.png" in (tmp_path / "m.yaml").read_text()


@pytest.mark.parametrize(("yaml_name", "image"), [("nope/m.yaml", None), ("m.yaml", "nope/m.pgm")])
def test_write_into_missing_folder(tmp_path: Path, yaml_name: str, image: str | None) -> None:
    target = tmp_path / yaml_name
    with pytest.raises(InputError, match="does not exist") as err:
        write_ros_yaml(OccupancyGrid([[1]]), target, image=image)
    assert str(target) in str(err.value)
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("failing", [".pgm", ".yaml"])
@pytest.mark.parametrize("existed", [True, False])
def test_a_failed_write_leaves_the_old_pair(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                            failing: str, existed: bool) -> None:
    """The image was replaced before the YAML was written: a failure of the YAML's rename
    left a new image beside the old YAML (or beside none). The pair is now all or nothing:
    either rename failing leaves the old image and YAML as they were (or no file at all)."""
    target = tmp_path / "m.yaml"
    if existed:
        write_ros_yaml(OccupancyGrid([[1, 0]], resolution=0.1), target)
    before = {n: (tmp_path / n).read_bytes() for n in os.listdir(tmp_path)}
    real = os.replace

    def replace(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
        if os.fspath(dst).endswith(failing):
            raise OSError(28, "No space left on device")
        real(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(InputError, match=r"cannot write map \(No space left on device\)") as err:
        write_ros_yaml(OccupancyGrid([[0, 1], [1, 1]], resolution=0.2), target)
    assert str(target) in str(err.value) and "\n" not in str(err.value)
    assert {n: (tmp_path / n).read_bytes() for n in os.listdir(tmp_path)} == before


def test_a_rewritten_pair_replaces_a_linked_image_by_a_file(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A symbolic link where the image goes is replaced, the link only (as every atomic
    write does), and put back, the link, when the YAML cannot be written; the file it
    points to is never written."""
    (tmp_path / "elsewhere.pgm").write_bytes(b"theirs")
    (tmp_path / "m.pgm").symlink_to("elsewhere.pgm")
    real = os.replace

    def replace(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
        if os.fspath(dst).endswith(".yaml"):
            raise OSError(28, "No space left on device")
        real(src, dst)

    with monkeypatch.context() as m:
        m.setattr(os, "replace", replace)
        with pytest.raises(InputError, match="cannot write map"):
            write_ros_yaml(OccupancyGrid([[1, 0]], resolution=0.1), tmp_path / "m.yaml")
    assert os.readlink(tmp_path / "m.pgm") == "elsewhere.pgm"
    assert sorted(os.listdir(tmp_path)) == ["elsewhere.pgm", "m.pgm"]
    write_ros_yaml(OccupancyGrid([[1, 0]], resolution=0.1), tmp_path / "m.yaml")
    assert not (tmp_path / "m.pgm").is_symlink()
    assert (tmp_path / "elsewhere.pgm").read_bytes() == b"theirs"
    assert sorted(os.listdir(tmp_path)) == ["elsewhere.pgm", "m.pgm", "m.yaml"]


# -- Moving AI ---------------------------------------------------------------------------------
@pytest.mark.parametrize("name", MOVINGAI)
def test_movingai_matches_text(name: str, caplog: pytest.LogCaptureFixture) -> None:
    path = MAPS / "movingai" / f"{name}.map"
    lines = path.read_text().splitlines()
    start = lines.index("map") + 1
    header = dict(line.split() for line in lines[: start - 1] if line.strip())
    h, w = int(header["height"]), int(header["width"])
    rows = lines[start : start + h]
    blocked = sum(row.count(c) for row in rows for c in "@OTW")
    assert blocked > 0

    with caplog.at_level(logging.WARNING, logger="rvp_pymunk.maps"):
        g = read_movingai(path, resolution=0.25, origin=(-1.0, 2.0))
    assert g.shape == (h, w)
    assert g.resolution == 0.25 and g.origin.tolist() == [-1.0, 2.0]
    assert int(g.values.sum()) == blocked and set(np.unique(g.values)) <= {0.0, 1.0}
    top = np.array([ch in "@OTW" for ch in rows[0]])
    bottom = np.array([ch in "@OTW" for ch in rows[-1]])
    np.testing.assert_array_equal(g.values[h - 1] == 1.0, top)
    np.testing.assert_array_equal(g.values[0] == 1.0, bottom)
    # this copy of lak503d.map has no "type octile" line: a known variant, read without a
    # warning (issue 12: it warned on every read)
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]


def test_movingai_terrain_characters(tmp_path: Path) -> None:
    path = tmp_path / "t.map"
    path.write_text("type octile\nheight 2\nwidth 7\nmap\n.GS@OTW\n@OTW.GS\r\n")
    g = read_movingai(path, resolution=1.0)
    assert g.values.tolist() == [[1, 1, 1, 1, 0, 0, 0], [0, 0, 0, 1, 1, 1, 1]]


# -- point clouds ------------------------------------------------------------------------------
def test_point_cloud_csv_with_header_and_weights(tmp_path: Path) -> None:
    path = tmp_path / "p.csv"
    path.write_text("x,y,weight\n0.05, 0.05, 0.5\n0.35,0.15,2\n# comment\n\n0.36,0.14,1\n")
    g = read_point_cloud(path, resolution=0.1)
    assert g.values.tolist() == [[0.5, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 2.0]]


def test_a_header_is_a_first_line_none_of_whose_fields_is_a_number(tmp_path: Path) -> None:
    # also headers that begin with a digit (a review: refused for a while)
    path = tmp_path / "p.txt"
    for header in ("lon lat", "X [m],Y [m]", "x_m,y_m,w", "1st_x,1st_y", "2d_x 2d_y",
                   "3D-X,3D-Y,w", "scan 3", "x,y,nan"):
        path.write_text(f"# scan\n{header}\n0.05 0.05\n")
        assert read_point_cloud(path, resolution=0.1).values.tolist() == [[1.0]]


def test_point_cloud_whitespace_fixed_frame(tmp_path: Path) -> None:
    path = tmp_path / "p.txt"
    path.write_text("1.0 1.0\n1.9\t0.1\n5.0 5.0\n")
    g = read_point_cloud(path, resolution=1.0, origin=(0.0, 0.0), shape=(2, 3))
    assert g.values.tolist() == [[0.0, 1.0, 0.0], [0.0, 1.0, 0.0]]


@pytest.mark.parametrize("cols", [2, 3])
def test_point_cloud_npy(tmp_path: Path, cols: int) -> None:
    pts = np.array([[0.05, 0.05, 0.25], [0.25, 0.15, 3.0]])[:, :cols]
    np.save(tmp_path / "p.npy", pts)
    g = load_grid(tmp_path / "p.npy", resolution=0.1, padding=0.1)
    assert g.origin.tolist() == pytest.approx([-0.1, -0.1])
    weights = sorted(g.values[g.values > 0].tolist())
    assert weights == ([0.25, 3.0] if cols == 3 else [1.0, 1.0])


# -- load_grid ---------------------------------------------------------------------------------
def test_load_grid_dispatch(tmp_path: Path) -> None:
    assert load_grid(MAPS / "nav2" / "depot.yaml").shape == (307, 604)
    assert load_grid(MAPS / "movingai" / "arena.map", resolution=1.0).shape == (49, 49)
    write_pgm(tmp_path / "plain.pgm", [[0, 205], [254, 254]])
    g = load_grid(tmp_path / "plain.pgm", resolution=0.2, origin=(1.0, 1.0), unknown="free")
    assert g.values.tolist() == [[0.0, 0.0], [1.0, 0.0]] and g.resolution == 0.2
    direct = read_image(tmp_path / "plain.pgm", resolution=0.2, free_thresh=0.1)
    assert direct.values.tolist() == [[0.0, 0.0], [1.0, 1.0]]


def test_yaml_syntax_variants(tmp_path: Path) -> None:
    write_pgm(tmp_path / "my map.pgm", [[0, 254]])
    path = tmp_path / "v.yml"
    path.write_text(
        "# a comment\n---\n"
        'image: "my map.pgm"  # trailing comment\n'
        "resolution: '0.25'\n"
        "origin:\n  - -1.5\n  - 2\n  - 0\n"
        "negate: no\nmode: TRINARY\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
        "extra: [1, 'a, b',\n   \"c#d\"]\n"
    )
    g = read_ros_yaml(path)
    assert g.values.tolist() == [[1.0, 0.0]]
    assert g.origin.tolist() == [-1.5, 2.0] and g.resolution == 0.25


def test_tabs_between_tokens_read_as_yaml_cpp_reads_them(tmp_path: Path) -> None:
    """A review: ``resolution:\t0.5``, a trailing tab or a tab before a comment made the file an
    error (PyYAML takes only spaces there), where YAML and yaml-cpp (nav2) read it."""
    write_pgm(tmp_path / "m.pgm", [[0, 254]])
    path = tmp_path / "t.yaml"
    path.write_text(
        "image:\tm.pgm\t\nresolution:\t0.25\t# m\norigin: [1.0,\t2.0,\n\t0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh:\t\t0.25\n"
    )
    g = read_ros_yaml(path)
    assert g.values.tolist() == [[1.0, 0.0]] and g.resolution == 0.25
    assert g.origin.tolist() == [1.0, 2.0]
    indented = tmp_path / "i.yaml"
    indented.write_text("image: m.pgm\n\tresolution: 0.25\n")  # a tab as indentation: no
    with pytest.raises(InputError, match="line 2") as err:
        read_ros_yaml(indented)
    assert str(indented) in str(err.value)


# -- bad input ---------------------------------------------------------------------------------
KEYS = ["image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh"]


@pytest.mark.parametrize("key", KEYS)
def test_missing_key(tmp_path: Path, key: str) -> None:
    path = one_row_map(tmp_path, [0], **{key: None})
    with pytest.raises(InputError) as err:
        read_ros_yaml(path)
    assert str(path) in str(err.value) and f"'{key}'" in str(err.value)


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("mode", "binary"),
        ("resolution", "abc"),
        ("resolution", "-0.05"),
        ("origin", "[1.0, 2.0]"),
        ("origin", "[1.0, x, 0.0]"),
        ("negate", "maybe"),
        ("occupied_thresh", "1.5"),
        ("free_thresh", "[0.2]"),
        ("image", '""'),
        ("image", '"m\\0.pgm"'),  # a review: a NUL went into the message as it is
    ],
)
def test_bad_yaml_value(tmp_path: Path, key: str, value: str) -> None:
    path = one_row_map(tmp_path, [0], **{key: value})
    with pytest.raises(InputError) as err:
        read_ros_yaml(path)
    assert str(path) in str(err.value) and key in str(err.value) and "\0" not in str(err.value)


@pytest.mark.parametrize(
    "text",
    [
        "image: m.pgm\nimage: n.pgm\n",  # duplicate key
        "image: m.pgm\norigin: [0, [1], 2]\n",  # nested list
        "image: m.pgm\norigin: [0, 1, 2\n",  # unterminated
        "image: 'm.pgm\n",  # unterminated quote
        "just text\n",
    ],
)
def test_bad_yaml_syntax(tmp_path: Path, text: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(InputError, match="line") as err:
        read_ros_yaml(path)
    assert str(path) in str(err.value)


def test_keys_map_server_does_not_read_are_ignored_even_nested(tmp_path: Path) -> None:
    """A review: an extra nested key (metadata of another tool) made the file an error, where
    nav2 reads the keys it knows and ignores the rest."""
    path = one_row_map(tmp_path, [0, 254])
    text = path.read_text()
    path.write_text(text + "meta:\n  tool: x\n  sizes: [[1, 2], [3, ~]]\nnotes: [1, ~]\n")
    assert read_ros_yaml(path).values.tolist() == [[1.0, 0.0]]
    nested = tmp_path / "nested.yaml"
    nested.write_text("map:\n  image: m.pgm\n")
    with pytest.raises(InputError, match="missing required key 'image'") as err:
        read_ros_yaml(nested)
    assert str(nested) in str(err.value)


@pytest.mark.parametrize("extra", ["meta: !tool 3\n", "? [a, b]\n: 1\n", "stamp: !!int x\n"])
def test_keys_map_server_does_not_read_are_ignored_whatever_their_yaml(
        tmp_path: Path, extra: str) -> None:
    """A review: an unread key with a tag PyYAML's safe loader lacks (yaml-cpp takes any
    tag), or a complex key, was still constructed and made the file an error."""
    path = one_row_map(tmp_path, [0, 254])
    path.write_text(path.read_text() + extra)
    assert read_ros_yaml(path).values.tolist() == [[1.0, 0.0]]


@pytest.mark.parametrize(("text", "line"), [
    ("image: m.pgm\x07\nresolution: 0.5\n", 1),
    ("image: m.pgm\nresolution: 0.5\x00\n", 2),
    ("# \x1b[31m red\nimage: m.pgm\n", 1),
])
def test_a_control_character_in_the_yaml_is_one_line_naming_it(
    tmp_path: Path, text: str, line: int
) -> None:
    """A review: PyYAML's reader refused a control character before the parse, outside the
    error handling: a traceback (exit 1) from ``rvp run``."""
    path = tmp_path / "c.yaml"
    path.write_bytes(text.encode())
    with pytest.raises(InputError, match=f"line {line}: .*character #x00") as err:
        read_ros_yaml(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_missing_yaml_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not found") as err:
        read_ros_yaml(tmp_path / "absent.yaml")
    assert str(tmp_path / "absent.yaml") in str(err.value)


def test_missing_image_file(tmp_path: Path) -> None:
    path = write_yaml(tmp_path / "m.yaml", "absent.pgm")
    with pytest.raises(InputError, match=r"absent\.pgm") as err:
        read_ros_yaml(path)
    assert str(path) in str(err.value)


def test_unreadable_image(tmp_path: Path) -> None:
    (tmp_path / "m.pgm").write_bytes(b"P5\n4 4\n255\n\x00\x01")  # truncated raster
    path = write_yaml(tmp_path / "m.yaml", "m.pgm")
    with pytest.raises(InputError, match="cannot read image") as err:
        read_ros_yaml(path)
    assert str(path) in str(err.value)


def test_not_an_image(tmp_path: Path) -> None:
    (tmp_path / "m.png").write_text("hello")
    with pytest.raises(InputError, match="cannot read image") as err:
        load_grid(tmp_path / "m.png", resolution=0.1)
    assert str(tmp_path / "m.png") in str(err.value)


@pytest.mark.parametrize(
    ("text", "line"),
    [
        ("type octile\nheight x\nwidth 3\nmap\n...\n", 2),  # bad height
        ("type octile\nwidth 3\nmap\n...\n", 3),  # no height
        ("type hex\nheight 1\nwidth 3\nmap\n...\n", 1),  # unknown type
        ("type octile\nheight 1\nwidth 3\nrows\n...\n", 4),  # no map line
        ("type octile\nheight 2\nwidth 3\nmap\n...\n..\n", 6),  # short row
        ("type octile\nheight 2\nwidth 3\nmap\n...\n.x.\n", 6),  # unknown character
        ("type octile\nheight 1\nwidth 3\nmap\n...\n...\n", 6),  # extra row
        ("type octile\nheight 2\nwidth 3\nmap\n\n...\n...\n", 5),  # a blank line: row 0
        ("type octile\nheight 3\nwidth 3\nmap\n...\n\n...\n...\n", 6),  # not 'extra data'
        ("type octile\nheight \u0662\nwidth 3\nmap\n...\n...\n", 2),  # a non-ASCII digit 2
    ],
)
def test_bad_movingai(tmp_path: Path, text: str, line: int) -> None:
    path = tmp_path / "bad.map"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        read_movingai(path, resolution=1.0)
    assert str(path) in str(err.value) and f"line {line}" in str(err.value)


def test_truncated_movingai(tmp_path: Path) -> None:
    path = tmp_path / "short.map"
    path.write_text("type octile\nheight 3\nwidth 2\nmap\n..\n@@\n")
    with pytest.raises(InputError, match="expected 3 map rows") as err:
        read_movingai(path, resolution=1.0)
    assert str(path) in str(err.value)


@pytest.mark.parametrize(
    ("text", "what"),
    [
        ("x,y\n1,2\nnan,3\n", "line 3: NaN"),
        ("1,2\n3,inf\n", "line 2: NaN"),
        ("1,2\n3,4,5,6\n", "line 2: expected 2 or 3"),
        ("1,2,1\n3,4\n", "line 2: expected 3 columns"),
        ("1,2\nx,y\n", "line 2: not a number"),
        ("1,2,-1\n", "line 1: negative weight"),
        ("x,y\n", "no x, y rows that parse"),
        # a review: a typo in the first row was taken as a header and the point dropped
        ("1.0,2.o\n3,4\n", "line 1: not a number in '1.0,2.o'"),
        # and a first row of broken numbers is no header either (a second review)
        ("1.o,2.o\n3,4\n", "line 1: not a number"),
        ("0x1,0x2\n3,4\n", "line 1: not a number"),
        ("1.0m,2.0m\n3,4\n", "line 1: not a number"),
        ("-.5,x\n3,4\n", "line 1: not a number"),
        ("x,y\n1.0,2.o\n", "line 2: not a number"),
        # and a ';' file was an empty cloud
        ("1.0;2.0\n3.0;4.0\n", "line 1: not a number in '1.0;2.0' .*not ';'"),
        ("x;y\n", "no x, y rows that parse"),
        # a review: float() reads "1_5" as 15, so a typo moved a point 13.5 m
        ("1_5,2\n3,4\n", "line 1: not a number in '1_5,2'"),
        ("x,y\n1,2\n3,4_0\n", "line 3: not a number"),
    ],
)
def test_bad_csv(tmp_path: Path, text: str, what: str) -> None:
    path = tmp_path / "p.csv"
    path.write_text(text)
    with pytest.raises(InputError, match=what) as err:
        read_point_cloud(path, resolution=0.1)
    assert str(path) in str(err.value)


@pytest.mark.parametrize(
    "array", [np.zeros((3, 4)), np.zeros(3), np.array([[0.0, np.nan]]), np.array([["a", "b"]])]
)
def test_bad_npy(tmp_path: Path, array: np.ndarray) -> None:
    path = tmp_path / "p.npy"
    np.save(path, array)
    with pytest.raises(InputError) as err:
        read_point_cloud(path, resolution=0.1)
    assert str(path) in str(err.value)


def test_corrupt_npy(tmp_path: Path) -> None:
    path = tmp_path / "p.npy"
    path.write_bytes(b"\x93NUMPY garbage")
    with pytest.raises(InputError, match="cannot read") as err:
        read_point_cloud(path, resolution=0.1)
    assert str(path) in str(err.value)


@pytest.mark.parametrize("origin", ["12", b"12", "123"])
def test_an_origin_of_text_is_no_pair_of_numbers(tmp_path: Path, origin: object) -> None:
    """A review: origin="12" read as (1, 2) and b"12" as (49, 50), character by character."""
    write_pgm(tmp_path / "m.pgm", [[0, 254]])
    (tmp_path / "m.map").write_text("type octile\nheight 1\nwidth 2\nmap\n@.\n")
    (tmp_path / "m.csv").write_text("0.5,0.5\n")
    for reader, name in ((read_image, "m.pgm"), (read_movingai, "m.map"),
                         (read_point_cloud, "m.csv")):
        with pytest.raises(InputError, match="origin") as err:
            reader(tmp_path / name, resolution=1.0, origin=origin)  # type: ignore[operator]
        assert str(tmp_path / name) in str(err.value)


@pytest.mark.parametrize(
    ("name", "kw", "what"),
    [
        ("m.txt", {}, "unsupported map file type"),
        ("m.map", {}, "resolution"),
        ("m.png", {}, "resolution"),
        ("m.yaml", {"resolution": 0.1}, "'resolution' is not one of"),
    ],
)
def test_load_grid_errors(tmp_path: Path, name: str, kw: dict[str, object], what: str) -> None:
    path = tmp_path / name
    path.write_text("x")
    with pytest.raises(InputError, match=what) as err:
        load_grid(path, **kw)
    assert str(path) in str(err.value)


@pytest.mark.parametrize(
    ("resolution", "negate", "expected_res", "expected"),
    [
        ("5e-1", "0", 0.5, [[1.0, 0.0]]),  # a string in YAML 1.1: read as the number it spells
        ("010", "n", 10.0, [[1.0, 0.0]]),  # octal 8 in YAML 1.1: read as decimal, as yaml-cpp
        ("'0.5'", "yes", 0.5, [[0.0, 1.0]]),
        ("0.5", "Off", 0.5, [[1.0, 0.0]]),
        ("0.5", "Y", 0.5, [[0.0, 1.0]]),
    ],
)
def test_yaml_numbers_and_booleans_read_as_nav2_reads_them(
    tmp_path: Path, resolution: str, negate: str, expected_res: float, expected: list[list[float]]
) -> None:
    path = one_row_map(tmp_path, [0, 254], resolution=resolution, negate=negate)
    g = read_ros_yaml(path, unknown=0.5)
    assert g.resolution == expected_res and g.values.tolist() == expected


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("resolution", "0_5"),  # Python's float() reads 5.0; yaml-cpp refuses it
        ("resolution", "1_0e-1"),
        ("occupied_thresh", "0_65"),
        ("origin", "[1_0, 0, 0]"),
    ],
)
def test_yaml_numbers_only_in_the_decimal_spelling_yaml_cpp_reads(
    tmp_path: Path, key: str, value: str
) -> None:
    """A review: ``resolution: 0_5`` loaded as a 5 m map (Python's float() takes digit
    separators), where nav2 refuses the file."""
    path = one_row_map(tmp_path, [0, 254], **{key: value})
    with pytest.raises(InputError, match=f"key '{key}': expected a number") as err:
        read_ros_yaml(path)
    assert str(path) in str(err.value)


def test_duplicate_yaml_key_names_both_lines(tmp_path: Path) -> None:
    path = tmp_path / "dup.yaml"
    path.write_text("image: m.pgm\nresolution: 0.1\nimage: n.pgm\n")
    with pytest.raises(InputError, match=r"line 3: duplicate key 'image' \(first on line 1\)"):
        read_ros_yaml(path)


def test_a_map_larger_than_max_cells_is_refused_before_it_is_decoded(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A review: a 7,500^2 PGM loaded (4.6 GB); a Moving AI header of any size was read, and
    an endless text file (/dev/zero) was read until memory ran out."""
    from rvp_pymunk.io import image, mapfile, movingai

    write_pgm(tmp_path / "m.pgm", [[254] * 10] * 10)
    yaml = write_yaml(tmp_path / "m.yaml", "m.pgm")
    assert read_ros_yaml(yaml).shape == (10, 10)
    decoded: list[int] = []
    monkeypatch.setattr(image.Image.Image, "load", lambda self: decoded.append(1))
    monkeypatch.setattr(image, "MAX_CELLS", 99)
    with pytest.raises(InputError, match=r"m\.pgm is 10 x 10 pixels, too large"):
        read_ros_yaml(yaml)
    assert decoded == []  # refused from the header, nothing decoded
    big = tmp_path / "big.map"
    big.write_text("type octile\nheight 10000\nwidth 10000\nmap\n")
    with pytest.raises(InputError, match=r"big\.map: header: 10000 x 10000 cells, too large"):
        read_movingai(big, resolution=1.0)
    monkeypatch.setattr(mapfile, "MAX_TEXT_BYTES", 1000)
    huge = tmp_path / "huge.map"
    huge.write_text("type octile\nheight 40\nwidth 40\nmap\n" + ("." * 40 + "\n") * 40)
    with pytest.raises(InputError, match="larger than 1,000 bytes"):
        read_movingai(huge, resolution=1.0)
    assert movingai.MAX_CELLS == 50_000_000



def test_a_map_past_pillows_bomb_limits_is_refused_in_one_message(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A review: a 10,000^2 PNG printed Pillow's DecompressionBombWarning (two more stderr
    lines) before the 'too large' error, and a 20,000^2 one a 'DOS attack' error."""
    import warnings

    from rvp_pymunk.io import image

    write_pgm(tmp_path / "m.pgm", [[254] * 10] * 10)
    monkeypatch.setattr(image, "MAX_CELLS", 99)
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 60)  # warns above 60, refuses above 120
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InputError, match=r"m\.pgm is 10 x 10 pixels, too large"):
            read_image(tmp_path / "m.pgm", resolution=1.0)
        monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 40)
        with pytest.raises(InputError, match=r"m\.pgm is over 80 pixels, too large"):
            read_image(tmp_path / "m.pgm", resolution=1.0)


def test_a_point_cloud_is_not_held_to_the_map_text_limit(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A review: the map-text limit refused a 78 MB point cloud (its size is points, not
    cells)."""
    from rvp_pymunk.io import mapfile

    cloud = tmp_path / "c.csv"
    cloud.write_text("".join(f"{500000 + 0.01 * k},{4000000 + 0.02 * k}\n" for k in range(200)))
    monkeypatch.setattr(mapfile, "MAX_TEXT_BYTES", 1000)  # far below the cloud's size
    g = read_point_cloud(cloud, resolution=1.0)
    assert len(g.points) == 200
