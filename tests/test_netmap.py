"""dist_tlc.tools.netmap: signal positions (plain and joined), the coloured map's pixels, no matplotlib."""
from __future__ import annotations

import builtins
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import netfixtures as nf
import numpy as np
import pytest

from dist_tlc.tools.netmap import CMAP, draw_network, draw_network_map, tls_positions

pytestmark = pytest.mark.sumo

GRID_IDS = ["J00", "J01", "J10", "J11"]


@pytest.fixture(scope="module")
def grid_net(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return nf.grid(tmp_path_factory.mktemp("grid"))


@pytest.fixture(scope="module")
def joined_net(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return nf.grid(tmp_path_factory.mktemp("joined"), join=True)


def net_offset(net: Path) -> tuple[float, float]:
    """netconvert shifts the input coordinates by <location netOffset>; positions are network coordinates."""
    loc = ET.parse(net).getroot().find("location")
    assert loc is not None
    ox, oy = loc.get("netOffset", "0,0").split(",")
    return float(ox), float(oy)


def test_positions_plain_grid(grid_net: Path) -> None:
    ox, oy = net_offset(grid_net)
    pos = tls_positions(grid_net)
    assert sorted(pos) == GRID_IDS
    for i in range(2):
        for j in range(2):
            assert pos[f"J{i}{j}"] == pytest.approx((nf.SPACING * i + ox, nf.SPACING * j + oy))


def test_positions_joined_grid_is_mean_of_its_junctions(joined_net: Path) -> None:
    ox, oy = net_offset(joined_net)
    pos = tls_positions(joined_net)
    assert len(pos) == 1
    (tls, xy), = pos.items()
    assert tls.startswith("joined")
    assert xy == pytest.approx((nf.SPACING / 2 + ox, nf.SPACING / 2 + oy))


def _rgb(img: np.ndarray, pixel: tuple[float, float]) -> np.ndarray:
    col, row = pixel
    return img[round(row), round(col), :3]


def test_map_colours_markers_on_one_shared_scale(grid_net: Path, tmp_path: Path) -> None:
    import matplotlib
    import matplotlib.image as mpimg

    # both panels span the same range, so each panel's max / min hits the scale's top / bottom
    panels = {"max-pressure": {"J00": 0.0, "J01": 5.0, "J10": 10.0},  # J11 missing
              "a3c": {"J00": 10.0, "J01": 3.0, "J11": 0.0, "J10": float("nan")}}  # NaN = no value
    out, layout = draw_network_map(grid_net, panels, tmp_path / "sub" / "map.png", title="t", return_layout=True)
    assert out == tmp_path / "sub" / "map.png" and out.stat().st_size > 0
    img = mpimg.imread(out)
    assert set(layout) == set(panels) and all(sorted(v) == GRID_IDS for v in layout.values())
    cmap = matplotlib.colormaps[CMAP]
    top, bottom = np.array(cmap(1.0)[:3]), np.array(cmap(0.0)[:3])
    for name, vals in panels.items():
        known = {t: v for t, v in vals.items() if not math.isnan(v)}
        hi, lo = max(known, key=known.get), min(known, key=known.get)
        assert np.abs(_rgb(img, layout[name][hi]) - top).max() < 0.03, name
        assert np.abs(_rgb(img, layout[name][lo]) - bottom).max() < 0.03, name
        mid = next(t for t in known if t not in (hi, lo))
        expected = np.array(cmap(known[mid] / 10.0)[:3])
        assert np.abs(_rgb(img, layout[name][mid]) - expected).max() < 0.03, name
    # signals without a value: a hollow marker, its centre left uncoloured (the white background)
    for name, tls in (("max-pressure", "J11"), ("a3c", "J10")):
        assert np.abs(_rgb(img, layout[name][tls]) - 1.0).max() < 0.05, (name, tls)
    # the same junction sits at the same place within each panel: panels are the same map
    dx = layout["a3c"]["J00"][0] - layout["max-pressure"]["J00"][0]
    for tls in GRID_IDS:
        assert layout["a3c"][tls][0] - layout["max-pressure"][tls][0] == pytest.approx(dx, abs=1)
        assert layout["a3c"][tls][1] == pytest.approx(layout["max-pressure"][tls][1], abs=1)


def test_map_rejects_unknown_signal(grid_net: Path, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="J99"):
        draw_network_map(grid_net, {"x": {"J99": 1.0}}, tmp_path / "m.png")


def test_draw_network_plain_and_joined(grid_net: Path, joined_net: Path, tmp_path: Path) -> None:
    import matplotlib.image as mpimg

    out = draw_network(grid_net, tmp_path / "g.png", title="grid", controlled=["J00", "J11"])
    assert mpimg.imread(out).ndim == 3
    assert draw_network(joined_net, tmp_path / "j.png").stat().st_size > 0
    path, layout = draw_network_map(joined_net, {"a": {next(iter(tls_positions(joined_net))): 2.0}},
                                    tmp_path / "jm.png", return_layout=True)
    assert path.exists() and len(layout["a"]) == 1


def test_missing_matplotlib_is_a_clear_error(grid_net: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real_import = builtins.__import__

    def no_matplotlib(name: str, *args, **kwargs):
        if name == "matplotlib" or name.startswith("matplotlib."):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_matplotlib)
    with pytest.raises(RuntimeError, match=r"^the map needs matplotlib: pip install matplotlib$"):
        draw_network_map(grid_net, {"a": {"J00": 1.0}}, tmp_path / "m.png")
    with pytest.raises(RuntimeError, match="the map needs matplotlib"):
        draw_network(grid_net, tmp_path / "n.png")
    assert not (tmp_path / "m.png").exists()


def _saved_figures(monkeypatch: pytest.MonkeyPatch) -> list:
    from dist_tlc.tools import netmap
    figs: list = []
    real = netmap._save

    def keep(fig, canvas, out):
        figs.append(fig)
        return real(fig, canvas, out)
    monkeypatch.setattr(netmap, "_save", keep)
    return figs


def longest_run(row: np.ndarray) -> int:
    edges = np.flatnonzero(np.diff(np.r_[0, row.astype(int), 0]))  # starts, ends, starts, ends...
    return int((edges[1::2] - edges[0::2]).max(initial=0))


def test_map_has_a_scale_bar_in_metres(grid_net: Path, tmp_path: Path) -> None:
    """The bar's pixels span its label's metres: markers SPACING m apart give the pixels per metre."""
    import matplotlib.image as mpimg

    from dist_tlc.tools.netmap import _read_net, scale_bar_m

    assert [scale_bar_m(w) for w in (1000.0, 450.0, 300.0, 99.0, 12000.0)] == [200, 50, 50, 10, 2000]
    out, layout = draw_network_map(grid_net, {"a": {t: 1.0 for t in GRID_IDS}}, tmp_path / "m.png",
                                   return_layout=True)
    px_per_m = (layout["a"]["J10"][0] - layout["a"]["J00"][0]) / nf.SPACING
    x0, _, x1, _ = _read_net(grid_net).bounds()  # lanes included: the net spans more than its junctions
    metres = scale_bar_m(x1 - x0)
    img = mpimg.imread(out)[..., :3]
    # the bar: the one long dark horizontal run below and left of every marker and its label
    below = round(max(row for _, row in layout["a"].values())) + 40
    left = round(min(col for col, _ in layout["a"].values()))
    dark = (img[below:, :left] < 0.25).all(axis=-1)
    longest = max((longest_run(r) for r in dark), default=0)
    assert longest > 10, "no scale bar below the markers"
    assert abs(longest - metres * px_per_m) <= 3, (longest, metres, px_per_m)


def test_labels_stay_readable_over_roads_and_hollow_markers_are_explained(grid_net: Path, tmp_path: Path,
                                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    figs = _saved_figures(monkeypatch)
    draw_network(grid_net, tmp_path / "all.png")  # every signal controlled: nothing hollow, no key
    draw_network(grid_net, tmp_path / "two.png", controlled=["J00", "J11"])
    draw_network_map(grid_net, {"a": {"J00": 1.0, "J01": 2.0}}, tmp_path / "m.png")
    draw_network_map(grid_net, {"a": {t: 1.0 for t in GRID_IDS}}, tmp_path / "m2.png")
    every, two, partial, full = figs
    assert not every.legends and not full.legends
    assert [t.get_text() for t in two.legends[0].get_texts()] == ["controlled signal (an agent)",
                                                                 "signal left to its own program"]
    assert [t.get_text() for t in partial.legends[0].get_texts()] == ["signal, coloured by its value",
                                                                     "signal without a value"]
    assert partial.axes[0].get_title() == "a  (values at 2 of 4 signals)"
    assert full.axes[0].get_title() == "a  (all 4 signals)"
    labels = [t for t in partial.axes[0].texts if t.get_text() in GRID_IDS + ["1", "2"]]
    assert len(labels) == 6 and all(t.get_path_effects() for t in labels), "ids and values need their white outline"
