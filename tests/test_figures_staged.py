"""``rvp figures`` writes all its figures or none (a review: Ctrl-C left 4 of 5 PNGs, or was
swallowed by a finaliser and the run went on to exit 0)."""

from __future__ import annotations

import signal
from pathlib import Path

import pytest

from rvp_pymunk import cli
from rvp_pymunk.viz import plots

NAMES = ("a.png", "b.png", "c.png")


def _makers(fail_at: str | None = None, swallow_at: str | None = None
            ) -> tuple[tuple[str, object], ...]:
    def make(name: str) -> object:
        def draw(p: Path) -> Path:
            if name == fail_at:
                raise RuntimeError("the figure failed")
            if name == swallow_at:  # as a KeyboardInterrupt inside a weakref callback
                try:
                    signal.raise_signal(signal.SIGINT)
                except KeyboardInterrupt:
                    pass
            p.write_bytes(b"new " + name.encode())
            return p
        return draw
    return tuple((n, make(n)) for n in NAMES)


def _old(folder: Path) -> dict[str, bytes]:
    folder.mkdir(exist_ok=True)
    for n in NAMES:
        (folder / n).write_bytes(b"old " + n.encode())
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def test_a_failing_figure_leaves_the_earlier_set_and_no_partial_one(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    before = _old(tmp_path)
    monkeypatch.setattr(plots, "FIGURES", _makers(fail_at="c.png"))
    with pytest.raises(RuntimeError, match="the figure failed"):
        plots.make_figures(tmp_path)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before  # no staging left
    fresh = tmp_path / "fresh"
    with pytest.raises(RuntimeError):
        plots.make_figures(fresh)
    assert not fresh.exists()  # the folder it made goes with the figures


def test_an_interrupt_python_swallowed_still_stops_the_figures(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    before = _old(tmp_path)
    monkeypatch.setattr(plots, "FIGURES", _makers(swallow_at="b.png"))
    with pytest.raises(KeyboardInterrupt):
        plots.make_figures(tmp_path)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


def test_figures_all_move_in_together(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    _old(tmp_path)
    monkeypatch.setattr(plots, "FIGURES", _makers())
    assert cli.main(["figures", "--out", str(tmp_path)]) == 0
    assert capsys.readouterr().out.split() == [str(tmp_path / n) for n in NAMES]
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == {
        n: b"new " + n.encode() for n in NAMES}


def test_cli_figures_refuses_a_folder_in_the_way_before_drawing(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(plots, "FIGURES", _makers(fail_at="a.png"))  # never drawn
    (tmp_path / "b.png").mkdir()
    assert cli.main(["figures", "--out", str(tmp_path)]) == 2
