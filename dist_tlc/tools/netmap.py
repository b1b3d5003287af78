"""Map pictures of a SUMO network: the roads, and each traffic light coloured by a value.

    draw_network_map(Path("grid.net.xml"), {"max-pressure": {"J00": 3.1, ...}, "a3c": {...}},
                     Path("queue_map.png"), label="mean queue (vehicles)")
    draw_network(Path("grid.net.xml"), Path("grid.png"), title="grid", controlled=["J00", "J11"])
    tls_positions(Path("grid.net.xml"))  # {"J00": (150.0, 150.0), ...}

The .net.xml is read with xml.etree's iterparse (no sumolib objects), so a city net or a
100-signal grid is read in well under a second. Coordinates are SUMO's network coordinates
(the ones the lane shapes, traci and sumo-gui use: the input coordinates shifted by the
`<location netOffset>`).

Which junctions a traffic light controls: a tlLogic id is the `tl` attribute of the
`<connection>` elements it switches; each such connection's `from` edge ends at the controlled
junction (`<edge id=... to=JUNCTION>`). Where that edge is not known, the junction is taken from
the connection's `via` lane (an internal lane ":JUNCTION_k_l"). A tlLogic with no connection at
all falls back to the junction with its own id. A plain signal thus sits at its junction, and a
joined signal (netconvert --tls.join, city nets: one id such as "joinedS_J00_J01" over several
junctions) gets ONE marker at the mean position of its junctions, with faint dotted spokes from
the marker to each of them.

Colours: the colormap is "viridis" (perceptually ordered, readable in grey and by colour-blind
readers); all panels of a map share one scale (same vmin/vmax, one colorbar).

For the reader: every panel has a scale bar in metres (lower left; a round length of at most a
fifth of the net's width), ids and values have a white outline so they stay readable where they
cross a road, and where some markers are hollow a key below the panels says what hollow means.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, overload

CMAP = "viridis"
DPI = 120
MAX_LABELLED = 25  # signals per panel up to which each marker is annotated with its id and value
LANE_COLOR = "#9a9a9a"
HOLLOW_COLOR = "#8c8c8c"
CONTROLLED_COLOR = "#d62728"
FILLED_SIZE = 150.0  # marker area, points^2 (about 12 pt across), up to MAX_LABELLED signals;
HOLLOW_SIZE = 45.0  # beyond, both shrink as 1/sqrt(signals) so dense city nets stay readable
PANEL_INCHES = 4.8  # width of one panel
MAX_COLS = 3
MAX_LABEL_CHARS = 18  # longer tls ids are shortened on the map (_short)

# panel name -> tls id -> (column, row) of the marker's centre in the PNG, in pixels (row 0 = top)
MapLayout = dict[str, dict[str, tuple[float, float]]]


# ------------------------------------------------------------------------------ reading the net
@dataclass
class _Net:
    lanes: list[list[tuple[float, float]]] = field(default_factory=list)  # non-internal lane shapes
    junctions: dict[str, tuple[float, float]] = field(default_factory=dict)  # non-internal junctions
    tls_junctions: dict[str, list[str]] = field(default_factory=dict)  # tls id -> junction ids (sorted)

    def tls_position(self, tls: str) -> tuple[float, float]:
        pts = [self.junctions[j] for j in self.tls_junctions[tls]]
        return (sum(p[0] for p in pts) / len(pts), sum(p[1] for p in pts) / len(pts))

    def bounds(self) -> tuple[float, float, float, float]:
        xs = [x for shape in self.lanes for x, _ in shape] + [x for x, _ in self.junctions.values()]
        ys = [y for shape in self.lanes for _, y in shape] + [y for _, y in self.junctions.values()]
        if not xs:
            return (0.0, 0.0, 1.0, 1.0)
        return (min(xs), min(ys), max(xs), max(ys))


def _shape(text: str) -> list[tuple[float, float]]:
    pts = []
    for point in text.split():
        x, y = point.split(",")[:2]
        pts.append((float(x), float(y)))
    return pts


def _via_junction(via: str) -> str:
    """The junction of an internal lane id ":J00_12_0" (-> "J00"); junction ids may contain '_'."""
    return via[1:].rsplit("_", 2)[0] if via.startswith(":") and via.count("_") >= 2 else ""


def _read_net(net_file: Path) -> _Net:
    net = _Net()
    edge_to: dict[str, str] = {}  # non-internal edge id -> its `to` junction
    tl_links: list[tuple[str, str, str]] = []  # (tls id, from edge, via lane)
    tls_ids: list[str] = []
    edge_function = ""
    context = ET.iterparse(str(net_file), events=("start", "end"))
    _, root = next(context)
    for event, elem in context:
        tag = elem.tag
        if event == "start":
            if tag == "edge":
                edge_function = elem.get("function", "")
            continue
        if tag == "lane":
            if edge_function != "internal" and elem.get("shape"):
                net.lanes.append(_shape(elem.get("shape", "")))
            continue
        if tag == "edge":
            if edge_function != "internal" and elem.get("to"):
                edge_to[elem.get("id", "")] = elem.get("to", "")
        elif tag == "junction":
            if elem.get("type") != "internal":
                net.junctions[elem.get("id", "")] = (float(elem.get("x", 0.0)), float(elem.get("y", 0.0)))
        elif tag == "connection":
            if elem.get("tl"):
                tl_links.append((elem.get("tl", ""), elem.get("from", ""), elem.get("via", "")))
        elif tag == "tlLogic":
            if elem.get("id") not in tls_ids:
                tls_ids.append(elem.get("id", ""))
        else:
            continue
        root.clear()  # a finished top-level element: drop it (city nets are big)
    members: dict[str, set[str]] = {t: set() for t in tls_ids}
    for tls, from_edge, via in tl_links:
        junction = edge_to.get(from_edge) or _via_junction(via)
        if junction in net.junctions:
            members.setdefault(tls, set()).add(junction)
    for tls, js in members.items():
        if not js and tls in net.junctions:
            js.add(tls)
        if js:
            net.tls_junctions[tls] = sorted(js)
    return net


def tls_positions(net_file: Path) -> dict[str, tuple[float, float]]:
    """tls id -> (x, y) in network coordinates: its junction's position, or for a joined signal
    (one tlLogic over several junctions) the mean position of its junctions (rule: module doc).
    A tlLogic that controls no junction of the net is left out."""
    net = _read_net(Path(net_file))
    return {tls: net.tls_position(tls) for tls in net.tls_junctions}


# ------------------------------------------------------------------------------ drawing
def _matplotlib() -> tuple[Any, Any, Any]:
    """(Figure, FigureCanvasAgg, matplotlib) without touching pyplot's global state."""
    try:
        import matplotlib
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise RuntimeError("the map needs matplotlib: pip install matplotlib") from None
    return Figure, FigureCanvasAgg, matplotlib


def _sig2(v: float) -> str:
    """2 significant digits, without an exponent for everyday magnitudes: 123 -> 120, 0.0123 -> 0.012."""
    return f"{float(f'{v:.2g}'):g}"


def _short(tls: str) -> str:
    """A marker's label: the tls id, cut to its first 15 characters and an ellipsis where longer than
    18 (OSM city nets name joined signals "cluster_<id>_<id>_..." over hundreds of characters, which
    would push the map out of its figure)."""
    return tls if len(tls) <= MAX_LABEL_CHARS else tls[: MAX_LABEL_CHARS - 3] + "\u2026"


def _halo() -> list[Any]:
    """A white outline behind a label, so an id or value printed across a road stays readable."""
    from matplotlib import patheffects
    return [patheffects.withStroke(linewidth=2.2, foreground="white")]


def round_length(limit: float) -> float:
    """The longest round length (1, 2 or 5 x 10^k) up to `limit` (a scale bar's, here and in tools/video.py)."""
    limit = max(limit, 1e-9)
    k = 10.0 ** math.floor(math.log10(limit))
    return max(m * k for m in (1, 2, 5, 10) if m * k <= limit * (1 + 1e-9))


def scale_bar_m(span_m: float) -> float:
    """The map's scale bar: a round length of at most a fifth of the map's width (metres)."""
    return round_length(span_m / 5.0)


def _metres(m: float) -> str:
    return f"{m / 1000:g} km" if m >= 1000 else f"{m:g} m"


def _draw_scale_bar(ax: Any, net: _Net) -> None:
    """A bar of a round length in the lower left corner, labelled in metres (SUMO coordinates are metres)."""
    from matplotlib.transforms import blended_transform_factory

    x0, _, x1, _ = net.bounds()
    length = scale_bar_m(max(x1 - x0, 1.0))
    left, right = ax.get_xlim()
    start = left + 0.04 * (right - left)
    along = blended_transform_factory(ax.transData, ax.transAxes)  # x in metres, y in the axes' fraction
    ax.plot([start, start + length], [0.035, 0.035], transform=along, color="#222222", lw=2.0,
            solid_capstyle="butt", zorder=5, gid="scale_bar")
    ax.text(start + length / 2, 0.05, _metres(length), transform=along, ha="center", va="bottom", fontsize=7,
            color="#222222", zorder=5, gid="scale_bar_label", path_effects=_halo())


def _draw_lanes(ax: Any, net: _Net) -> None:
    from matplotlib.collections import LineCollection

    ax.add_collection(LineCollection(net.lanes, colors=LANE_COLOR, linewidths=0.6, zorder=1))
    x0, y0, x1, y1 = net.bounds()
    pad = 0.06 * max(x1 - x0, y1 - y0, 1.0)
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(y0 - pad, y1 + pad)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    for spine in ax.spines.values():
        spine.set_color("#dddddd")
    _draw_scale_bar(ax, net)


def _draw_signals(ax: Any, net: _Net, filled: Mapping[str, Any], cmap: Any = None, norm: Any = None,
                  values: Mapping[str, float] | None = None) -> None:
    """Markers for every signal of the net: those in `filled` (tls id -> colour value or colour)
    filled, the others small and hollow grey; annotations (id, and value when given) on small nets."""
    from matplotlib.collections import LineCollection

    spokes = []
    for tls, js in net.tls_junctions.items():
        if len(js) > 1:
            centre = net.tls_position(tls)
            spokes += [[centre, net.junctions[j]] for j in js]
    if spokes:
        ax.add_collection(LineCollection(spokes, colors="#b0b0b0", linewidths=0.7, linestyles=":", zorder=1.5))
    shrink = min(1.0, math.sqrt(MAX_LABELLED / max(len(net.tls_junctions), 1)))
    hollow = [net.tls_position(t) for t in net.tls_junctions if t not in filled]
    if hollow:
        ax.scatter([p[0] for p in hollow], [p[1] for p in hollow], s=max(HOLLOW_SIZE * shrink, 8.0),
                   facecolors="none", edgecolors=HOLLOW_COLOR, linewidths=1.0, zorder=2)
    full = [t for t in net.tls_junctions if t in filled]
    if full:
        pts = [net.tls_position(t) for t in full]
        colours = [filled[t] for t in full]
        kwargs = {"c": colours, "cmap": cmap, "norm": norm} if cmap is not None else {"color": colours}
        ax.scatter([p[0] for p in pts], [p[1] for p in pts], s=max(FILLED_SIZE * shrink, 20.0),
                   edgecolors="black", linewidths=0.6, zorder=3, **kwargs)
    if len(net.tls_junctions) <= MAX_LABELLED:
        radius = math.sqrt(FILLED_SIZE) / 2
        for tls in net.tls_junctions:
            xy = net.tls_position(tls)
            ax.annotate(_short(tls), xy, xytext=(0, -radius - 1.5), textcoords="offset points", ha="center",
                        va="top", fontsize=6.5, color="#333333", zorder=4, path_effects=_halo())
            if values is not None and tls in values:
                ax.annotate(_sig2(values[tls]), xy, xytext=(0, radius + 1.5), textcoords="offset points",
                            ha="center", va="bottom", fontsize=8, fontweight="bold", zorder=4, path_effects=_halo())


def _marker_key(fig: Any, entries: Sequence[tuple[str, Any, Any, float]]) -> None:
    """A key of the marker kinds below the panels: (label, face colour, edge colour, area) each."""
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], ls="none", marker="o", markersize=math.sqrt(area), markerfacecolor=face,
                      markeredgecolor=edge, label=label) for label, face, edge, area in entries]
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=8, frameon=False)


def _figure(Figure: Any, net: _Net, n: int, colorbar: bool, key: bool = False) -> tuple[Any, list[Any]]:
    cols = min(n, MAX_COLS)
    rows = math.ceil(n / MAX_COLS)
    x0, y0, x1, y1 = net.bounds()
    aspect = min(max((y1 - y0) / max(x1 - x0, 1e-9), 0.35), 2.5)
    width = cols * PANEL_INCHES + (1.0 if colorbar else 0.0)
    height = rows * PANEL_INCHES * aspect + (1.0 if key else 0.7)  # the titles (and the marker key)
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    axes = [fig.add_subplot(rows, cols, k + 1) for k in range(n)]
    return fig, axes


def _wrap(text: str, inches: float, points: float) -> str:
    """Text broken into lines that fit `inches` at a font of `points` (a character is about 0.55 em wide)."""
    import textwrap
    return textwrap.fill(text, width=max(int(inches * 72 / (0.55 * points)), 20), break_on_hyphens=False)


def _save(fig: Any, FigureCanvasAgg: Any, out: Path) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(out, dpi=DPI, facecolor="white")  # no bbox_inches="tight": pixels stay where drawn
    return out


def _pixel(fig: Any, ax: Any, xy: tuple[float, float]) -> tuple[float, float]:
    """Data coordinates -> (column, row) in the saved PNG (row 0 at the top)."""
    px, py = ax.transData.transform(xy)
    return (float(px), float(fig.bbox.height - py))


@overload
def draw_network_map(net_file: Path, panels: Mapping[str, Mapping[str, float]], out: Path,
                     label: str = ..., title: str = ..., *, return_layout: Literal[False] = ...) -> Path: ...
@overload
def draw_network_map(net_file: Path, panels: Mapping[str, Mapping[str, float]], out: Path,
                     label: str = ..., title: str = ..., *,
                     return_layout: Literal[True]) -> tuple[Path, MapLayout]: ...
def draw_network_map(net_file: Path, panels: Mapping[str, Mapping[str, float]], out: Path,
                     label: str = "mean queue (vehicles)", title: str = "", *,
                     return_layout: bool = False) -> Path | tuple[Path, MapLayout]:
    """One map per panel (panel name, e.g. a controller -> {tls id -> value}), side by side (3 per
    row, then wrapping), every signal of the net a marker at its junction (joined signals: one
    marker at the mean of their junctions): filled with its value's colour on the "viridis"
    colormap, one scale and one colorbar (`label`) for all panels; signals without a value in a
    panel (absent or NaN) small, hollow and grey. On nets of at most 25 signals each marker shows
    its tls id and value (2 significant digits). Writes a PNG (120 dpi) to `out` and returns it;
    with return_layout=True returns (out, layout), layout[panel][tls] = the marker's (column, row)
    pixel in the PNG. A tls id the net does not have is a ValueError."""
    Figure, FigureCanvasAgg, matplotlib = _matplotlib()
    from matplotlib.colors import Normalize

    if not panels:
        raise ValueError("draw_network_map needs at least one panel")
    net = _read_net(Path(net_file))
    for name, vals in panels.items():
        unknown = sorted(set(vals) - set(net.tls_junctions))
        if unknown:
            raise ValueError(f"panel {name!r}: traffic lights not in {net_file}: {', '.join(unknown)}")
    clean = {name: {t: float(v) for t, v in vals.items() if v is not None and not math.isnan(float(v))}
             for name, vals in panels.items()}
    every = [v for vals in clean.values() for v in vals.values()]
    vmin, vmax = (min(every), max(every)) if every else (0.0, 1.0)
    if vmin == vmax:
        vmin, vmax = vmin - 0.5, vmax + 0.5
    norm = Normalize(vmin=vmin, vmax=vmax)
    cmap = matplotlib.colormaps[CMAP]
    every_signal = len(net.tls_junctions)
    partial = any(len(vals) < every_signal for vals in clean.values())
    fig, axes = _figure(Figure, net, len(clean), colorbar=True, key=partial)
    for ax, (name, vals) in zip(axes, clean.items()):
        _draw_lanes(ax, net)
        _draw_signals(ax, net, vals, cmap=cmap, norm=norm, values=vals)
        covered = (f"all {every_signal} signals" if len(vals) == every_signal
                   else f"values at {len(vals)} of {every_signal} signals")
        ax.set_title(f"{name}  ({covered})", fontsize=10)
    from matplotlib.cm import ScalarMappable

    width_in, height_in = fig.get_size_inches()
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=axes, shrink=0.85,
                 label=_wrap(label, 0.85 * (height_in - 0.7), 10))
    if partial:
        _marker_key(fig, [("signal, coloured by its value", cmap(0.5), "black", FILLED_SIZE),
                          ("signal without a value", "none", HOLLOW_COLOR, HOLLOW_SIZE)])
    if title:
        fig.suptitle(_wrap(title, width_in - 0.3, 12), fontsize=12)
    path = _save(fig, FigureCanvasAgg, out)
    if not return_layout:
        return path
    layout = {name: {t: _pixel(fig, ax, net.tls_position(t)) for t in net.tls_junctions}
              for ax, name in zip(axes, clean)}
    return path, layout


def draw_network(net_file: Path, out: Path, title: str = "", controlled: Sequence[str] | None = None) -> Path:
    """The network alone (the docs' picture of a scenario): lanes in grey, each traffic light a
    marker at its junction (joined signals: at the mean of their junctions), the `controlled` ones
    filled red and the others hollow grey (None: all of them controlled); ids shown on nets of at
    most 25 signals. Writes a PNG (120 dpi) to `out` and returns it. An unknown id is a ValueError."""
    Figure, FigureCanvasAgg, _ = _matplotlib()
    net = _read_net(Path(net_file))
    ids = list(net.tls_junctions) if controlled is None else list(controlled)
    unknown = sorted(set(ids) - set(net.tls_junctions))
    if unknown:
        raise ValueError(f"traffic lights not in {net_file}: {', '.join(unknown)}")
    fig, (ax,) = _figure(Figure, net, 1, colorbar=False, key=len(ids) < len(net.tls_junctions))
    _draw_lanes(ax, net)
    _draw_signals(ax, net, {t: CONTROLLED_COLOR for t in ids})
    if len(ids) < len(net.tls_junctions):
        _marker_key(fig, [("controlled signal (an agent)", CONTROLLED_COLOR, "black", FILLED_SIZE),
                          ("signal left to its own program", "none", HOLLOW_COLOR, HOLLOW_SIZE)])
    heading = f"{len(ids)}/{len(net.tls_junctions)} signals controlled"
    title = _wrap(title, fig.get_size_inches()[0] - 0.3, 10) if title else ""
    ax.set_title(f"{title}\n{heading}" if title else heading, fontsize=10)
    return _save(fig, FigureCanvasAgg, out)
