"""Small signalised networks written as plain XML and built with netconvert, for the network tests.

`grid(tmp, nx, ny)` is an nx x ny grid of signals (J{i}{j}, 150 m apart) with an entry/exit road
on every fringe side, so every signal has four approaches; `drop` removes the fringe roads of the
named sides of a junction, which turns it into a three-arm signal with fewer greens.
"""
from __future__ import annotations

from pathlib import Path

from dist_tlc.scenario.netconvert import run_netconvert

SPACING = 150.0
ARM = 150.0


def grid(tmp: Path, nx: int = 2, ny: int = 2, lanes: int = 1, drop: dict[str, str] | None = None,
         join: bool = False, incoming: tuple[str, ...] = (), name: str = "g") -> Path:
    """Write and build the grid; returns the .net.xml. drop: junction id -> sides ('N','S','E','W')
    whose fringe road is left out. join: netconvert's --tls.join (nearby signals become one).
    incoming: junctions whose program gives each approach its own green (tlLayout 'incoming': 4
    greens at a four-arm signal, 3 at a T) instead of netconvert's 2 opposing pairs."""
    drop = drop or {}
    nodes, edges = [], []
    for i in range(nx):
        for j in range(ny):
            layout = ' tlLayout="incoming"' if f"J{i}{j}" in incoming else ""
            nodes.append(f'<node id="J{i}{j}" x="{i * SPACING}" y="{j * SPACING}" type="traffic_light"{layout}/>')
    def road(a: str, b: str) -> None:
        for u, v in ((a, b), (b, a)):
            edges.append(f'<edge id="{u}_{v}" from="{u}" to="{v}" numLanes="{lanes}" speed="13.89"/>')
    for i in range(nx):
        for j in range(ny):
            if i + 1 < nx:
                road(f"J{i}{j}", f"J{i + 1}{j}")
            if j + 1 < ny:
                road(f"J{i}{j}", f"J{i}{j + 1}")
    for i in range(nx):
        for j in range(ny):
            jid = f"J{i}{j}"
            sides = []
            if i == 0:
                sides.append(("W", -ARM, 0.0))
            if i == nx - 1:
                sides.append(("E", ARM, 0.0))
            if j == 0:
                sides.append(("S", 0.0, -ARM))
            if j == ny - 1:
                sides.append(("N", 0.0, ARM))
            for side, dx, dy in sides:
                if side in drop.get(jid, ""):
                    continue
                fid = f"F{side}{i}{j}"
                nodes.append(f'<node id="{fid}" x="{i * SPACING + dx}" y="{j * SPACING + dy}" type="priority"/>')
                road(fid, jid)
    (tmp / f"{name}.nod.xml").write_text("<nodes>\n  " + "\n  ".join(nodes) + "\n</nodes>\n")
    (tmp / f"{name}.edg.xml").write_text("<edges>\n  " + "\n  ".join(edges) + "\n</edges>\n")
    out = tmp / f"{name}.net.xml"
    args = ["-n", str(tmp / f"{name}.nod.xml"), "-e", str(tmp / f"{name}.edg.xml"), "-o", str(out),
            "--no-turnarounds", "true", "--xml-validation", "never", "--tls.default-type", "static"]
    if join:
        args += ["--tls.join", "true", "--tls.join-dist", str(SPACING + 1)]
    run_netconvert(args)
    return out


def fringe_edges(net: Path) -> tuple[list[str], list[str]]:
    """(entry edges, exit edges) of a grid(): the roads from and to its fringe nodes."""
    import xml.etree.ElementTree as ET
    ids = [e.get("id") for e in ET.parse(net).getroot().iter("edge") if e.get("function") != "internal"]
    return sorted(i for i in ids if i.startswith("F")), sorted(i for i in ids if i.split("_")[1].startswith("F"))


def flows(path: Path, pairs: list[tuple[str, str]], probability: float, begin: float = 0.0,
          end: float = 3600.0) -> Path:
    """<flow from= to=> for each (entry, exit) pair with a per-second insertion probability."""
    rows = [f'  <flow id="f{k}" from="{a}" to="{b}" begin="{begin:g}" end="{end:g}" probability="{probability}" '
            f'departLane="best" departSpeed="max"/>' for k, (a, b) in enumerate(pairs)]
    path.write_text('<routes>\n  <vType id="DEFAULT_VEHTYPE" length="5" width="1.8" minGap="2.5" sigma="0.5"/>\n'
                    + "\n".join(rows) + "\n</routes>\n")
    return path


def config(tmp: Path, net: Path, routes: Path, **extra: str) -> Path:
    """A TOML config over these files controlling every signal (vector observations: fast);
    extra: "section.key" = TOML literal, overriding those."""
    sections: dict[str, dict[str, str]] = {
        "scenario": {"kind": '"files"', "net_file": f'"{net}"', "route_file": f'"{routes}"', "tls_ids": '"all"',
                     "episode_seconds": "300"},
        "env": {"observation": '"vector"'}, "train": {"eval_every_episodes": "0"}}
    for key, value in extra.items():
        section, _, name = key.partition(".")
        sections.setdefault(section, {})[name] = value
    text = "".join(f"[{s}]\n" + "".join(f"{k} = {v}\n" for k, v in kv.items()) for s, kv in sections.items())
    out = tmp / "net.toml"
    out.write_text(text)
    return out


def city_like(tmp: Path, junctions: int = 14, seconds: int = 300, period: float = 0.5, seed: int = 7) -> Path:
    """An irregular street network with OSM-like geometry (netgenerate --rand: junctions of 3-5 arms
    at uneven angles and distances, 2 lanes, every junction signalised) and randomTrips.py <trip>
    demand that SUMO routes at insertion; returns a config (every signal an agent, vector
    observations) ending at `seconds`."""
    from dist_tlc.scenario.netconvert import run_sumo, sumo_binary, sumo_tool
    net = tmp / "city.net.xml"
    run_sumo([sumo_binary("netgenerate"), "--rand", "--rand.iterations", str(junctions), "--rand.bidi-probability", "1",
              "--rand.min-distance", "100", "--rand.max-distance", "250", "--rand.min-angle", "40", "-L", "2",
              "--default-junction-type", "traffic_light", "--seed", str(seed), "--no-turnarounds", "true",
              "-o", str(net)])
    run_sumo([str(sumo_tool("randomTrips.py")), "-n", str(net), "-o", str(tmp / "city.trips.xml"), "-b", "0",
              "-e", str(seconds), "-p", str(period), "--fringe-factor", "10", "--seed", "1", "--validate"],
             cwd=tmp)  # --validate writes its duarouter output (routes.rou.xml) into the working folder
    (tmp / "city.sumocfg").write_text('<configuration><input><net-file value="city.net.xml"/>'
                                      '<route-files value="city.trips.xml"/></input></configuration>\n')
    cfg = tmp / "city.toml"
    cfg.write_text(f'[scenario]\nkind = "files"\nsumocfg = "city.sumocfg"\ntls_ids = "all"\nend = {seconds}\n\n'
                   '[env]\nobservation = "vector"\n')
    return cfg
