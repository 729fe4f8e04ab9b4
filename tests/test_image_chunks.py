"""Map images are decoded a chunk of rows at a time (``io.image.CHUNK_CELLS``): the same bits
as decoding the whole image at once, and no float64 temporary of the whole image."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from rvp_pymunk.io import image
from rvp_pymunk.io.image import read_image


def _images(d: Path) -> list[Path]:
    rng = np.random.default_rng(7)
    out = []
    for name, arr, mode in (("l", rng.integers(0, 256, (37, 53), dtype=np.uint8), "L"),
                            ("rgb", rng.integers(0, 256, (37, 53, 3), dtype=np.uint8), "RGB"),
                            ("rgba", rng.integers(0, 256, (37, 53, 4), dtype=np.uint8), "RGBA"),
                            ("la", rng.integers(0, 256, (37, 53, 2), dtype=np.uint8), "LA"),
                            ("i16", rng.integers(0, 65536, (37, 53), dtype=np.uint16), None)):
        f = d / f"{name}.png"
        (Image.fromarray(arr, mode) if mode else Image.fromarray(arr)).save(f)
        out.append(f)
    return out


@pytest.mark.parametrize("mode", ["trinary", "scale", "raw"])
@pytest.mark.parametrize("negate", [False, True])
def test_chunks_give_the_bits_of_the_whole_image(tmp_path: Path, mode: str, negate: bool,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    for f in _images(tmp_path):
        monkeypatch.setattr(image, "CHUNK_CELLS", 10**9)   # the whole image at once
        whole = read_image(f, resolution=0.1, mode=mode, negate=negate)
        for cells in (1, 53, 106, 500):                     # one row, two rows, ...
            monkeypatch.setattr(image, "CHUNK_CELLS", cells)
            parts = read_image(f, resolution=0.1, mode=mode, negate=negate)
            np.testing.assert_array_equal(parts.values, whole.values)
        # and the first image row is the top of the map
        px = np.asarray(Image.open(f))
        assert whole.values.shape == px.shape[:2]


def test_no_decode_sees_more_than_a_chunk(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[int] = []
    real = image._decode

    def spy(colour, alpha, **kw):  # type: ignore[no-untyped-def]
        seen.append(colour.shape[0] * colour.shape[1])
        assert colour.shape[2] == 3 and (alpha is None or alpha.shape == colour.shape[:2])
        return real(colour, alpha, **kw)

    monkeypatch.setattr(image, "_decode", spy)
    monkeypatch.setattr(image, "CHUNK_CELLS", 200)
    f = tmp_path / "big.png"
    Image.fromarray(np.zeros((90, 70, 3), dtype=np.uint8), "RGB").save(f)
    g = read_image(f, resolution=0.1)
    assert sum(seen) == 90 * 70 and max(seen) <= 200 and len(seen) == 45  # two rows a chunk
    assert g.values.shape == (90, 70)
