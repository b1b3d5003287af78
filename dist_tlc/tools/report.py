"""Report on finished (or running) training runs: the paper's Table 1, learning speed, Figures 3-5.

    make_report(["runs/a3c-camera-...", "runs/apex-camera-..."], "report/", last_k=10)

writes to the output folder:
- `table1.md`, `table1.csv`: (mean, std) of queue, delay and reward over each run's last K
  evaluated epochs (n = epochs; a value per epoch is the mean over that epoch's evaluation
  episodes) and over the evaluation episodes of each baseline (n = episodes), with percentage
  reductions (baseline - agent) / baseline * 100 against fixed-time and against SNN runs.
- `learning.md`: wall-clock minutes and training steps until the greedy policy's epoch-mean
  waiting time is first below each baseline; best epoch; totals.
- `reward.png`, `delay.png`, `queue.png` (x = epoch, baselines as horizontal lines: the paper's
  Figures 3-5) and `delay_vs_time.png` (x = wall-clock minutes).
- `epochs.csv` (the per-epoch numbers every table and plot is made of), `report.md` (all of it,
  with the command, date and git commit), `baselines.json` (cache of baseline episodes).

"Delay" is our mean waiting time per vehicle (docs/design.md, Episode metrics), the quantity the
paper calls "cumulative delay". Baselines run on exactly the run's evaluation seeds with its
scenario and env settings; they are evaluated with vector observations, since no baseline looks
at the frames (tests/test_report.py checks that the metrics are identical).
"""
from __future__ import annotations

import csv
import dataclasses
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from ..config import Config, ConfigError, load_config
from ..events import read_events
from ..host import git_commit, read_csv
from .compare import episode_tail, finite_number as _num, gridlock_signs

DEFAULT_BASELINES = ("fixed-time", "actuated", "max-pressure", "random")
# report name -> eval.csv column
METRICS = {"queue": "mean_queue", "delay": "mean_waiting_time", "reward": "mean_reward"}
CACHE_FORMAT = "dist_tlc-baselines-1"
# env fields that change what a baseline's episode measures (observation and camera ones do not)
ENV_FIELDS = ("delta_t", "yellow_time", "min_green", "time_to_teleport", "reward", "reward_scale")
BASELINE_PARTS = ("scenario", *(f"env.{k}" for k in ENV_FIELDS))  # what a baseline episode depends on
ALGO_NAMES = {"a3c": "A3C", "apex": "Ape-X"}
OBSERVATION_NAMES = {"vector": "SNN"}  # vector observations feed the paper's shallow network (SNN)

Evaluate = Callable[[Config, str, int, int], list[dict]]  # evaluate(cfg, spec, episodes, first seed)


class ReportError(ValueError):
    """A run directory or baseline file the report cannot use; the message names it."""


# ------------------------------------------------------------------------------ runs
@dataclass
class Epoch:
    epoch: int
    episodes: int  # evaluation episodes averaged
    queue: float
    delay: float
    reward: float
    train_steps: float | None
    time_s: float | None  # wall-clock seconds of the run at this epoch's evaluation

    @property
    def minutes(self) -> float | None:
        return None if self.time_s is None else self.time_s / 60.0


@dataclass
class Run:
    path: Path
    cfg: Config
    name: str
    epochs: list[Epoch]
    time_source: str
    total_s: float | None
    total_steps: float | None
    notes: list[str] = field(default_factory=list)
    rows: list[dict] = field(default_factory=list)  # eval.csv, one row per evaluation episode

    @property
    def snn(self) -> bool:
        return OBSERVATION_NAMES.get(self.cfg.env.observation) == "SNN"

    @property
    def seeds(self) -> list[int]:
        t = self.cfg.train
        return [t.eval_seed + j for j in range(t.eval_episodes)]


def run_label(cfg: Config) -> str:
    """'A3C camera', 'Ape-X camera', 'A3C SNN' (vector observations are the paper's SNN)."""
    algo = ALGO_NAMES.get(cfg.train.algo, cfg.train.algo)
    return f"{algo} {OBSERVATION_NAMES.get(cfg.env.observation, cfg.env.observation)}"


def load_run(path: str | Path) -> Run:
    """Read one run directory (config.toml, eval.csv, and metrics.csv for times)."""
    p = Path(path)
    if not p.is_dir():
        raise ReportError(f"{p}: {'not a directory' if p.exists() else 'no such directory'}")
    for name in ("config.toml", "eval.csv"):
        if not (p / name).is_file():
            raise ReportError(f"{p}: no {name} (not a dist_tlc run directory, or no evaluation has finished yet)")
    try:
        cfg = load_config(p / "config.toml")
    except ConfigError as e:
        raise ReportError(f"{p}: config.toml: {e}") from None
    rows = read_csv(p / "eval.csv")
    if not rows:
        raise ReportError(f"{p}: eval.csv has no rows yet")
    missing = [c for c in ("epoch", *METRICS.values()) if c not in rows[0]]
    if missing:
        raise ReportError(f"{p}: eval.csv lacks the column(s) {', '.join(missing)}")
    notes: list[str] = []
    times, source = epoch_times(p, rows, notes)
    epochs = epoch_means(rows, times)
    short = [e.epoch for e in epochs if e.episodes != cfg.train.eval_episodes]
    if short:
        notes.append(f"epochs {_ranges(short)} have a number of evaluation episodes other than "
                     f"train.eval_episodes = {cfg.train.eval_episodes}")
    notes += evaluation_gaps(cfg, [e.epoch for e in epochs])
    bad = gridlock_signs(rows)
    if bad:
        where = sorted({int(e) for e in (_num(r.get("epoch")) for r in bad) if e is not None})
        notes.append(f"gridlock signs in {len(bad)} of {len(rows)} evaluation episodes of the whole run (more than "
                     f"one vehicle never inserted, or a teleport), epochs {_ranges(where)}")
    total_s, total_steps = _totals(p, epochs)
    return Run(p, cfg, run_label(cfg), epochs, source, total_s, total_steps, notes, rows)


def distinct_names(runs: list[Run]) -> list[Run]:
    """Runs of one algorithm and observation ("Ape-X camera" twice) named apart by their directory
    ("Ape-X camera (apex_grid4x4_30min)"), further up its path where two directories share a name:
    every table, curve and tail keys on the name, so two runs under one name would merge."""
    def label(run: Run, depth: int) -> str:
        return f"{run.name} ({'/'.join(run.path.resolve().parts[-depth:])})"
    base = [r.name for r in runs]
    out = []
    for run in runs:
        if base.count(run.name) == 1:
            out.append(run)
            continue
        twins = [r for r in runs if r.name == run.name]
        depth = 1
        while depth < len(run.path.resolve().parts) and len({label(r, depth) for r in twins}) < len(twins):
            depth += 1
        out.append(dataclasses.replace(run, name=label(run, depth)))
    return out


def evaluation_gaps(cfg: Config, evaluated: Iterable[int]) -> list[str]:
    """Notes on the epochs up to the last evaluated one that have no rows in eval.csv. Only
    multiples of train.eval_every_epochs were requested; a gap among them is an epoch skipped
    because every evaluator was busy when a newer one ended (events.jsonl: eval_skipped). The
    epochs in between were never requested, by design, and are no gap in the learning curve."""
    done = set(evaluated)
    if not done:
        return []
    every = cfg.train.eval_every_epochs
    requested = range(every, max(done) + 1, every)
    skipped = [e for e in requested if e not in done]
    notes = []
    if every > 1:
        notes.append(f"only epochs {every}, {2 * every}, ... were requested (train.eval_every_epochs = {every}); "
                     f"the {max(done) - len(requested)} epochs in between are not evaluated, by design")
    if skipped:
        notes.append(f"{len(skipped)} requested epoch(s) never evaluated (skipped: every evaluator was busy when a "
                     f"newer epoch ended, train.evaluators = {cfg.train.evaluators}): {_ranges(skipped)}")
    return notes


def epoch_means(rows: list[dict], times: dict[int, float]) -> list[Epoch]:
    """One Epoch per evaluated epoch: the mean over its evaluation episodes."""
    by_epoch: dict[int, list[dict]] = {}
    for r in rows:
        e = _num(r.get("epoch"))
        if e is not None:
            by_epoch.setdefault(int(e), []).append(r)
    out = []
    for epoch in sorted(by_epoch):
        group = by_epoch[epoch]
        means = {}
        for key, col in METRICS.items():
            values = [v for v in (_num(r.get(col)) for r in group) if v is not None]
            means[key] = sum(values) / len(values) if values else math.nan
        steps = [v for v in (_num(r.get("train_steps")) for r in group) if v is not None]
        out.append(Epoch(epoch, len(group), means["queue"], means["delay"], means["reward"],
                         max(steps) if steps else None, times.get(epoch)))
    return out


def epoch_times(path: Path, rows: list[dict], notes: list[str]) -> tuple[dict[int, float], str]:
    """epoch -> wall-clock seconds of the run, and where it came from.

    1. eval.csv `time_s` (the run's time when the epoch's parameters were published);
    2. events.jsonl: the "eval" event's `time_s`;
    3. metrics.csv: `time_s` of the first row whose `eval/epoch` >= K (late by up to
       train.log_every_seconds).
    """
    if rows and "time_s" in rows[0]:
        times = {}
        for r in rows:
            e, t = _num(r.get("epoch")), _num(r.get("time_s"))
            if e is not None and t is not None:
                times[int(e)] = max(t, times.get(int(e), t))
        if times:
            return times, "eval.csv time_s"
    times = {int(e["epoch"]): float(e["time_s"]) for e in read_events(path, ["eval"])
             if _num(e.get("epoch")) is not None and _num(e.get("time_s")) is not None}
    if times:
        return times, "events.jsonl eval time_s (eval.csv has no time_s)"
    metrics = read_csv(path / "metrics.csv")
    marks = [(e, t) for e, t in ((_num(r.get("eval/epoch")), _num(r.get("time_s"))) for r in metrics)
             if e is not None and t is not None]
    if marks:
        times = {}
        for r in rows:
            e = _num(r.get("epoch"))
            if e is None:
                continue
            later = [t for me, t in marks if me >= e]
            if later:
                times[int(e)] = min(later)
        return times, "metrics.csv eval/epoch + time_s (eval.csv has no time_s; late by up to log_every_seconds)"
    notes.append("no wall-clock time per epoch (no time_s in eval.csv, no eval events, no eval/epoch in metrics.csv)")
    return {}, "none"


def _totals(path: Path, epochs: list[Epoch]) -> tuple[float | None, float | None]:
    metrics = read_csv(path / "metrics.csv")
    for r in reversed(metrics):
        t, s = _num(r.get("time_s")), _num(r.get("train/steps"))
        if t is not None:
            return t, s
    last = epochs[-1]
    return last.time_s, last.train_steps


# ------------------------------------------------------------------------------ baselines
def fingerprint(cfg: Config) -> dict[str, Any]:
    """What a baseline episode depends on: the scenario and the env's timing and reward (for people
    reading baselines.json; the cache key is `baseline_key`)."""
    return {part: cfg.value(part) for part in BASELINE_PARTS}


def baseline_key(cfg: Config, seeds: Sequence[int]) -> str:
    # "engine": the baselines run on the isolated engine (baseline_cfg): rows cached from libsumo
    # episodes (before it existed) are not reused
    return cfg.fingerprint(BASELINE_PARTS, extra={"seeds": list(seeds), "engine": "isolated"})


def controller_name(spec: str, cfg: Config) -> str:
    """The name a spec's rows carry in their 'controller' column ('fixed-time:30' -> 'fixed-time')."""
    from ..episodes import make_controller

    try:
        return make_controller(spec, cfg).name
    except (ValueError, NotImplementedError, ConfigError) as e:
        raise ReportError(f"--baselines: {e}") from None


def baseline_cfg(cfg: Config) -> Config:
    """The run's config observing vectors (baselines ignore observations, and frames are slow to
    draw), without the agent's safety limits (max_green, max_red): a baseline runs by its own rules,
    as `dist-tlc evaluate` runs it (episodes.baseline_env), and on the isolated engine, as
    `dist-tlc evaluate` does by default, so the report's rows are evaluate's."""
    from ..episodes import baseline_env
    return dataclasses.replace(cfg, env=dataclasses.replace(baseline_env(cfg.env), observation="vector",
                                                            engine="isolated"))


def _default_evaluate(cfg: Config, spec: str, episodes: int, seed: int) -> list[dict]:
    from ..episodes import evaluate

    def progress(row: dict, k: int, n: int) -> None:
        print(f"baseline {row['controller']}: episode {k}/{n} seed {row['seed']}: waiting "
              f"{row['mean_waiting_time']:.2f} s", file=sys.stderr, flush=True)
    return evaluate(cfg, spec, episodes, seed, progress)


def read_given_baselines(path: Path) -> tuple[dict, list[dict]]:
    """--baseline-json: a baselines.json cache ({"entries": ...}) or a list of rows
    (`dist-tlc evaluate --json`). Returns (cache entries, rows)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ReportError(f"--baseline-json {path}: {e}") from None
    if isinstance(data, dict) and isinstance(data.get("entries"), dict):
        return data["entries"], []
    if isinstance(data, list) and all(isinstance(r, dict) and "controller" in r and "seed" in r for r in data):
        return {}, data
    raise ReportError(f"--baseline-json {path}: expected a baselines.json cache or a list of rows "
                      "with 'controller' and 'seed' (dist-tlc evaluate --json)")


@dataclass
class Baselines:
    """rows[key][spec] = episode rows; source[(key, spec)] = where they came from."""
    rows: dict[str, dict[str, list[dict]]] = field(default_factory=dict)
    source: dict[tuple[str, str], str] = field(default_factory=dict)


def get_baselines(runs: list[Run], specs: Sequence[str], cache_path: Path, given: Path | None = None,
                  evaluate_fn: Evaluate | None = None) -> Baselines:
    """Baseline rows for every run's (fingerprint, seeds): from the given file, the cache, or evaluated now
    (then written to the cache)."""
    evaluate_fn = evaluate_fn or _default_evaluate
    given_entries, given_rows = read_given_baselines(given) if given else ({}, [])
    cache = {"format": CACHE_FORMAT, "entries": {}}
    if cache_path.is_file():
        try:
            loaded = json.loads(cache_path.read_text())
            if loaded.get("format") == CACHE_FORMAT:
                cache = loaded
        except (OSError, json.JSONDecodeError, AttributeError):
            print(f"warning: {cache_path} is unreadable; baselines are evaluated again", file=sys.stderr)
    out = Baselines()
    for run in runs:
        key = baseline_key(run.cfg, run.seeds)
        if key in out.rows:
            continue
        out.rows[key] = {}
        for spec in specs:
            name = controller_name(spec, run.cfg)
            rows = given_entries.get(key, {}).get("rows", {}).get(spec)
            src = f"given file {given}"
            if rows is None and given_rows:
                picked = {int(r["seed"]): r for r in given_rows if r["controller"] in (spec, name)
                          and int(r["seed"]) in run.seeds}
                if len(picked) == len(run.seeds):
                    rows = [picked[s] for s in run.seeds]
                    src = f"given file {given} (rows matched by controller and seed; its config is not checked)"
            if rows is None:
                rows = cache["entries"].get(key, {}).get("rows", {}).get(spec)
                src = f"cache {cache_path}"
            if rows is None:
                t0 = time.perf_counter()
                rows = evaluate_fn(baseline_cfg(run.cfg), spec, len(run.seeds), run.seeds[0])
                src = f"evaluated now ({time.perf_counter() - t0:.0f} s, vector observations)"
                entry = cache["entries"].setdefault(key, {"fingerprint": fingerprint(run.cfg),
                                                          "seeds": run.seeds, "rows": {}})
                entry["rows"][spec] = rows
                cache_path.parent.mkdir(parents=True, exist_ok=True)
                cache_path.write_text(json.dumps(cache, indent=1, default=float))
            out.rows[key][spec] = rows
            out.source[(key, spec)] = src
    return out


# ------------------------------------------------------------------------------ numbers
def mean_std(values: Iterable[float]) -> tuple[float, float]:
    """Mean and sample standard deviation (0 for one value), as dist_tlc.evaluate.summarize."""
    v = [float(x) for x in values]
    if not v:
        return math.nan, math.nan
    m = sum(v) / len(v)
    return m, (math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1)) if len(v) > 1 else 0.0)


def reduction(baseline: float, agent: float) -> float:
    """Percentage reduction as the paper states them: (baseline - agent) / baseline * 100."""
    if not baseline or math.isnan(baseline) or math.isnan(agent):
        return math.nan
    return (baseline - agent) / baseline * 100.0


def cut_at(run: Run, minutes: float) -> Run:
    """The run as it stood after `minutes` of wall-clock: runs of different lengths compared at one budget."""
    if any(e.time_s is None for e in run.epochs):
        raise ReportError(f"{run.path}: no wall-clock time per epoch ({run.time_source}), so --until-minutes "
                          "cannot cut it")
    kept = [e for e in run.epochs if e.time_s <= minutes * 60.0]
    if not kept:
        raise ReportError(f"{run.path}: no epoch was evaluated within the first {minutes:g} minutes")
    note = (f"cut at {minutes:g} min (--until-minutes): epochs up to {kept[-1].epoch} of {run.epochs[-1].epoch}"
            if len(kept) < len(run.epochs) else f"--until-minutes {minutes:g}: the whole run is within it")
    total_s = None if run.total_s is None else min(run.total_s, minutes * 60.0)
    total_steps = kept[-1].train_steps if len(kept) < len(run.epochs) else run.total_steps
    return dataclasses.replace(run, epochs=kept, total_s=total_s, total_steps=total_steps, notes=[*run.notes, note])


def last_k(run: Run, k: int) -> list[Epoch]:
    return run.epochs[-k:] if k > 0 else list(run.epochs)


@dataclass
class Method:
    """One column of Table 1: a run (over its last K epochs) or a baseline (over its episodes)."""
    name: str
    kind: str  # "agent" | "baseline"
    n: int
    stats: dict[str, tuple[float, float]]  # queue / delay / reward -> (mean, std)
    key: str  # baseline key of the run (or the baseline's own)
    run: Run | None = None
    spec: str = ""
    epochs: str = ""  # which epochs (agents)
    reductions: dict[str, float] = field(default_factory=dict)  # "queue_vs_fixed-time" -> %


def baseline_name(spec: str, key: str, runs: list[Run], baselines: Baselines) -> str:
    """The spec, or with several scenarios "spec @ run" (the first run with that config and seeds)."""
    if len(baselines.rows) == 1:
        return spec
    return f"{spec} @ {next(r for r in runs if baseline_key(r.cfg, r.seeds) == key).path.name}"


def methods(runs: list[Run], baselines: Baselines, specs: Sequence[str], k: int) -> list[Method]:
    out: list[Method] = []
    for run in runs:  # names are distinct (distinct_names)
        used = last_k(run, k)
        out.append(Method(run.name, "agent", len(used), {m: mean_std(getattr(e, m) for e in used) for m in METRICS},
                          baseline_key(run.cfg, run.seeds), run=run, epochs=_ranges([e.epoch for e in used])))
    for key, by_spec in baselines.rows.items():
        for spec in specs:
            rows = by_spec.get(spec, [])
            stats = {m: mean_std(float(r[col]) for r in rows if _num(r.get(col)) is not None)
                     for m, col in METRICS.items()}
            name = baseline_name(spec, key, runs, baselines)
            out.append(Method(name, "baseline", len(rows), stats, key, spec=spec))
    fixed = {m.key: m for m in out if m.kind == "baseline" and m.spec in ("fixed-time", "fixed-time:30")}
    snns = [m for m in out if m.kind == "agent" and m.run.snn]
    for m in out:
        refs = ([("fixed-time", fixed[m.key])] if m.key in fixed else []) + \
               [(s.name if len(snns) > 1 else "SNN", s) for s in snns]
        for label, ref in refs:
            if ref is m:
                continue
            for metric in ("queue", "delay"):
                m.reductions[f"{metric}_vs_{label}"] = reduction(ref.stats[metric][0], m.stats[metric][0])
    return out


@dataclass
class Crossing:
    baseline: str
    level: float  # the baseline's mean waiting time (s)
    first: Epoch | None  # first epoch whose mean waiting time is below the level
    stays: Epoch | None  # first epoch from which every later one is below


def crossings(run: Run, baselines: Baselines, specs: Sequence[str]) -> list[Crossing]:
    rows = baselines.rows.get(baseline_key(run.cfg, run.seeds), {})
    out = []
    for spec in specs:
        level = mean_std(float(r["mean_waiting_time"]) for r in rows.get(spec, []))[0]
        first = next((e for e in run.epochs if e.delay < level), None)
        stays = None
        for e in reversed(run.epochs):
            if not e.delay < level:
                break
            stays = e
        out.append(Crossing(spec, level, first, stays))
    return out


# ------------------------------------------------------------------------------ writing
def _f(x: float | None, nd: int = 2) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{nd}f}"


def _v(x: float) -> str:
    """2 decimals, or 3 significant digits for small values (scaled rewards are ~0.05); float
    noise (a converged greedy policy repeats its epochs exactly: std ~1e-15) is shown as 0."""
    if abs(x) < 1e-9:
        return "0"
    return f"{x:.2f}" if abs(x) >= 0.995 else f"{x:.3g}"


def _ranges(values: Sequence[int]) -> str:
    values = sorted(values)
    parts, start = [], None
    for i, v in enumerate(values):
        if start is None:
            start = v
        if i + 1 == len(values) or values[i + 1] != v + 1:
            parts.append(str(start) if start == v else f"{start}-{v}")
            start = None
    return ",".join(parts)


def _md_table(header: list[str], body: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" if i == 0 else "---:" for i in range(len(header))) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return "\n".join(lines)


def reward_label(cfg: Config) -> str:
    return f"{cfg.env.reward} x {cfg.env.reward_scale:g}"


def table1_csv(ms: list[Method], path: Path) -> list[dict]:
    red_cols = []
    for m in ms:
        for c in m.reductions:
            if c not in red_cols:
                red_cols.append(c)
    rows = []
    for m in ms:
        row = {"method": m.name, "kind": m.kind, "run_dir": str(m.run.path) if m.run else "",
               "n": m.n, "n_of": "epochs" if m.kind == "agent" else "episodes", "epochs": m.epochs}
        for metric in METRICS:
            row[f"{metric}_mean"], row[f"{metric}_std"] = m.stats[metric]
        for c in red_cols:
            row[f"{c}_pct"] = m.reductions.get(c, "")
        rows.append(row)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        for row in rows:
            w.writerow({k: (f"{v:.10g}" if isinstance(v, float) else v) for k, v in row.items()})
    return rows


def table1_md(ms: list[Method], k: int) -> str:
    pair = lambda s: "-" if math.isnan(s[0]) else f"({_v(s[0])}, {_v(s[1])})"  # noqa: E731
    header = ["Evaluation metric (μ, σ)", *(f"{m.name} (n = {m.n})" for m in ms)]
    body = [["Queue (vehicles)", *(pair(m.stats["queue"]) for m in ms)],
            ["Cumulative delay = mean waiting time per vehicle (s)", *(pair(m.stats["delay"]) for m in ms)],
            ["Reward (mean per decision)", *(pair(m.stats["reward"]) for m in ms)]]
    agents = [m for m in ms if m.kind == "agent"]
    rewards = sorted({reward_label(m.run.cfg) for m in agents})
    text = [f"## Table 1: performance over the last {k} evaluated epochs",
            "",
            _md_table(header, body),
            "",
            f"Runs: mean and sample std over the last K = {k} evaluated epochs (n = epochs used; one value per epoch "
            "= the mean over its evaluation episodes, the paper's protocol). Baselines: over their evaluation "
            "episodes (n = episodes) on exactly the runs' evaluation seeds. Delay is our mean waiting time per "
            "vehicle, the paper's \"cumulative delay\". Reward is the mean reward per decision of the run's reward "
            f"function ({', '.join(rewards)}), so it is comparable within this table, not with the paper's numbers.",
            ""]
    for m in agents:
        text.append(f"- {m.name}: `{m.run.path}`, epochs {m.epochs}")
    cols = []
    for m in ms:
        cols += [c for c in m.reductions if c not in cols]
    if cols:
        def head(c: str) -> str:
            metric, _, ref = c.partition("_vs_")
            return f"{metric} vs {ref}"
        body = [[m.name, *(_f(m.reductions.get(c), 1) + ("%" if c in m.reductions else "") for c in cols)]
                for m in ms]
        text += ["", "### Reductions", "", _md_table(["method", *map(head, cols)], body), "",
                 "Reduction = (reference - method) / reference * 100, on the means above; positive = the method "
                 "has less queue / delay. (The paper's text quotes its Table 1 reductions with delay and queue "
                 "swapped: from its numbers, (41.40 - 11.25) / 41.40 = 72.8% less delay and (5.55 - 1.79) / 5.55 = "
                 "67.7% less queue for the policy-gradient agent against the SNN.)"]
    return "\n".join(text) + "\n"


def learning_md(runs: list[Run], baselines: Baselines, specs: Sequence[str]) -> str:
    text = ["## Learning speed", "",
            "Time and training steps until the greedy policy's epoch-mean waiting time (over that epoch's "
            "evaluation episodes) is first below each baseline's mean waiting time on the same seeds; "
            "\"stays below from\" is the first epoch after which every evaluated epoch is below.", ""]
    for run in runs:
        text += [f"### {run.name}: `{run.path}`", ""]
        body = []
        for c in crossings(run, baselines, specs):
            body.append([c.baseline, _f(c.level),
                         *(_when(c.first) if c.first else ["not reached", "-", "-"]),
                         *(_when(c.stays) if c.stays else ["not at the end", "-", "-"])])
        text.append(_md_table(["baseline", "its waiting time (s)", "first below: epoch", "minutes", "train steps",
                               "stays below from: epoch", "minutes", "train steps"], body) if body
                    else "(no baselines requested)")
        best = min(run.epochs, key=lambda e: e.delay)
        text += ["",
                 f"- best epoch-mean waiting time: {best.delay:.2f} s at epoch {best.epoch} "
                 f"({_f(best.minutes)} min, {_steps(best.train_steps)} train steps)",
                 f"- total: {_f(None if run.total_s is None else run.total_s / 60)} min wall-clock, "
                 f"{_steps(run.total_steps)} train steps, {len(run.epochs)} epochs evaluated "
                 f"(last {run.epochs[-1].epoch})",
                 f"- wall-clock per epoch from: {run.time_source}"]
        text += [f"- note: {n}" for n in run.notes]
        text.append("")
    for key, by_spec in baselines.rows.items():
        for spec, rows in by_spec.items():
            bad = gridlock_signs(rows)
            if spec in specs and bad:
                text.append(f"- baseline {baseline_name(spec, key, runs, baselines)}: gridlock signs in {len(bad)} of {len(rows)} episodes (more than "
                            f"one vehicle never inserted, or a teleport), seeds {', '.join(str(r.get('seed')) for r in bad)}")
    return "\n".join(text)


def _when(e: Epoch) -> list[str]:
    return [str(e.epoch), _f(e.minutes), _steps(e.train_steps)]


def _steps(s: float | None) -> str:
    return "-" if s is None else f"{int(s)}"


def write_epochs_csv(runs: list[Run], methods_: list[Method], path: Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["method", "run_dir", "epoch", "episodes", "time_s", "train_steps",
                    "mean_queue", "mean_waiting_time", "mean_reward"])
        for m in methods_:
            if m.kind != "agent":
                continue
            for e in m.run.epochs:
                w.writerow([m.name, str(m.run.path), e.epoch, e.episodes, "" if e.time_s is None else f"{e.time_s:g}",
                            _steps(e.train_steps) if e.train_steps is not None else "",
                            f"{e.queue:.6g}", f"{e.delay:.6g}", f"{e.reward:.6g}"])


# metric -> (file, y axis label with its unit, title, unit of the baselines' levels in the legend)
PLOTS = {"reward": ("reward.png", "mean reward per decision", "Average reward during evaluation (paper Fig. 3)", ""),
         "delay": ("delay.png", "mean waiting time per vehicle (s)",
                   "Delay per vehicle (mean waiting time) during evaluation (paper Fig. 4)", "s"),
         "queue": ("queue.png", "mean queue (vehicles)", "Average queue length during evaluation (paper Fig. 5)", "veh")}
BASELINE_STYLES = [("black", "--"), ("tab:brown", ":"), ("tab:purple", "-."), ("tab:gray", (0, (5, 2, 1, 2))),
                   ("tab:olive", (0, (1, 1))), ("tab:cyan", (0, (3, 1, 1, 1, 1, 1)))]
EPOCH_AXIS = "evaluation epoch"
TIME_AXIS = "training wall-clock time (minutes)"
FIGSIZE = (8.6, 4.4)  # the legend sits right of the axes, outside the data
MARKERS_UP_TO = 30  # curves of at most this many points mark each point (a run of one epoch is a dot, not nothing)


def _reward_axis(agents: list[Method]) -> str:
    """The reward axis' label: which reward (and scale) the runs were trained on, where they share one."""
    labels = sorted({reward_label(m.run.cfg) for m in agents if m.run is not None})
    if len(labels) == 1:
        return f"{PLOTS['reward'][1]} (reward {labels[0]})"
    return f"{PLOTS['reward'][1]} (rewards differ: see the runs' list)" if labels else PLOTS["reward"][1]


def _curve(ax: Any, xs: Sequence[float], ys: Sequence[float], i: int, label: str) -> None:
    ax.plot(xs, ys, color=f"C{i % 10}", lw=1.3, label=label,
            **({"marker": "o", "ms": 3} if len(xs) <= MARKERS_UP_TO else {}))


def plot_all(ms: list[Method], out: Path) -> list[str]:
    try:
        import matplotlib
    except ImportError:
        raise ReportError("the report's plots need matplotlib: pip install matplotlib") from None

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    agents = [m for m in ms if m.kind == "agent"]
    bases = [m for m in ms if m.kind == "baseline"]
    files = []
    for metric, (fname, ylabel, title, unit) in PLOTS.items():
        fig, ax = plt.subplots(figsize=FIGSIZE, dpi=110, layout="constrained")
        for i, m in enumerate(agents):
            _curve(ax, [e.epoch for e in m.run.epochs], [getattr(e, metric) for e in m.run.epochs], i, m.name)
        _baseline_lines(ax, bases, metric, unit)
        _finish(ax, EPOCH_AXIS, _reward_axis(agents) if metric == "reward" else ylabel, title, metric)
        fig.savefig(out / fname)
        plt.close(fig)
        files.append(fname)
    fig, ax = plt.subplots(figsize=FIGSIZE, dpi=110, layout="constrained")
    for i, m in enumerate(agents):
        pts = [(e.minutes, e.delay) for e in m.run.epochs if e.minutes is not None]
        if pts:
            _curve(ax, *zip(*pts), i, m.name)
    _baseline_lines(ax, bases, "delay", "s")
    _finish(ax, TIME_AXIS, PLOTS["delay"][1], "Delay per vehicle (mean waiting time) against training time", "delay")
    fig.savefig(out / "delay_vs_time.png")
    plt.close(fig)
    return files + ["delay_vs_time.png"]


def _level(v: float, unit: str) -> str:
    """A baseline's level in the legend: 3 significant digits (a reward of -0.0612 is not "-0.06") and its unit."""
    text = f"{float(f'{v:.3g}'):g}"
    return f"{text} {unit}" if unit else text


def _baseline_lines(ax: Any, bases: list[Method], metric: str, unit: str = "") -> None:
    for j, b in enumerate(bases):
        level = b.stats[metric][0]
        if not math.isnan(level):
            color, ls = BASELINE_STYLES[j % len(BASELINE_STYLES)]
            ax.axhline(level, color=color, ls=ls, lw=1.1, label=f"{b.name}: {_level(level, unit)}")


def _finish(ax: Any, xlabel: str, ylabel: str, title: str, metric: str) -> None:
    """Labels, grid, log scale where the curves span more than 20x, whole-number epochs, and the legend
    outside the axes (a baseline is a line across the whole width: inside, a legend always hides one)."""
    from matplotlib.ticker import MaxNLocator

    ys = [y for line in ax.get_lines() for y in line.get_ydata() if y == y]
    if metric != "reward" and ys and min(ys) > 0 and max(ys) / min(ys) > 20:
        ax.set_yscale("log")
        ylabel = ylabel[:-1] + ", log scale)" if ylabel.endswith(")") else ylabel + " (log scale)"
    if xlabel == EPOCH_AXIS:
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, frameon=False)


# ------------------------------------------------------------------------------ networks
# Table 1 of a network run: the network-wide figures (docs/design.md, Episode metrics)
NET_METRICS = {"network delay (s)": "mean_delay", "mean waiting time (s)": "mean_waiting_time",
               "trip time (s)": "mean_trip_duration", "queue (vehicles)": "mean_queue",
               "throughput (vehicles/h)": "throughput_per_hour"}


def _per_signal(row: dict) -> list[dict]:
    """A row's per-signal figures (its "signals": a list, or the JSON text of one in a CSV)."""
    s = row.get("signals", [])
    if isinstance(s, str):
        try:
            s = json.loads(s) if s else []
        except json.JSONDecodeError:
            s = []
    return s if isinstance(s, list) else []


def is_network(run: Run) -> bool:
    return any(len(_per_signal(r)) > 1 for r in run.rows)


def _rows_of_epochs(run: Run, epochs: Sequence[Epoch]) -> list[dict]:
    wanted = {e.epoch for e in epochs}
    return [r for r in run.rows if _num(r.get("epoch")) is not None and int(float(r["epoch"])) in wanted]


def _epoch_series(run: Run, col: str) -> list[tuple[int, float | None, float]]:
    """(epoch, its wall-clock seconds, mean of `col` over its evaluation episodes) for every epoch."""
    out = []
    for e in run.epochs:
        values = [v for v in (_num(r.get(col)) for r in _rows_of_epochs(run, [e])) if v is not None]
        if values:
            out.append((e.epoch, e.time_s, sum(values) / len(values)))
    return out


def network_md(runs: list[Run], baselines: Baselines, specs: Sequence[str], k: int, out: Path) -> tuple[str, list[str]]:
    """The network section: Table 1 over network-wide figures, the per-episode tail, learning curves
    of network delay against every baseline, and the map of per-signal queues."""
    nets = [r for r in runs if is_network(r)]
    if not nets:
        return "", []
    cols: list[tuple[str, list[dict], bool]] = []  # (name, episode rows, is an agent over its last k epochs)
    tail_rows: list[dict] = []
    for run in nets:
        used = last_k(run, k)
        rows = _rows_of_epochs(run, used)
        cols.append((run.name, rows, True))
        tail_rows += [{**r, "controller": run.name, "seed": f"{int(float(r['epoch']))}:{r['seed']}"} for r in rows]
    key = baseline_key(nets[0].cfg, nets[0].seeds)
    for spec in specs:
        rows = baselines.rows.get(key, {}).get(spec, [])
        if rows:
            cols.append((spec, rows, False))
    body = []
    for label, col in NET_METRICS.items():
        cells = []
        for name, rows, agent in cols:
            if agent:  # one value per epoch (the mean over its episodes), then mean and std over epochs
                by_epoch: dict[str, list[float]] = {}
                for r in rows:
                    v = _num(r.get(col))
                    if v is not None:
                        by_epoch.setdefault(str(r["epoch"]), []).append(v)
                values = [sum(v) / len(v) for v in by_epoch.values()]
            else:
                values = [v for v in (_num(r.get(col)) for r in rows) if v is not None]
            m, s = mean_std(values)
            cells.append("-" if math.isnan(m) else f"{m:.2f} ± {s:.2f}")
        body.append([label, *cells])
    body.append(["episodes with gridlock signs", *(f"{len(gridlock_signs(rows))} / {len(rows)}" for _, rows, _ in cols)])
    header = ["metric (mean ± std)", *(f"{n} (n = {len({r['epoch'] for r in rows}) if a else len(rows)} "
                                       f"{'epochs' if a else 'episodes'})" for n, rows, a in cols)]
    from ..episodes import format_signal_table
    per_signal = format_signal_table({name: [{**r, "signals": _per_signal(r)} for r in rows] for name, rows, _ in cols})
    text = ["## Network results", "",
            f"Every controlled signal of {_shown_path(nets[0].cfg.scenario.sumocfg or nets[0].cfg.scenario.net_file) or 'the network'} "
            f"({len(_per_signal(nets[0].rows[0]))} signals). Agents: over their last {k} evaluated epochs (one value per "
            "epoch, the mean over its evaluation episodes); baselines: over their episodes on the same seeds, by "
            "their own rules (no max_red / max_green). Network delay = time loss + depart delay per trip, "
            "counting trips still running and vehicles never inserted (docs/design.md).", "",
            _md_table(header, body), ""]
    if per_signal:
        text += ["### Per signal", "",
                 "Mean over the same episodes: queue (halting vehicles on the signal's incoming lanes), delay per "
                 "vehicle (seconds halted there per vehicle that used them) with its level of service (HCM's "
                 "thresholds A <= 10 s, B <= 20, C <= 35, D <= 55, E <= 80, F above; from halted time, which is "
                 "below HCM's control delay: docs/design.md, Definitions), and the share of decisions on each green. "
                 "As CSV: [signals.csv](signals.csv).", "", per_signal, ""]
    base_means = {n: mean_std(float(r["mean_delay"]) for r in rows if _num(r.get("mean_delay")) is not None)[0]
                  for n, rows, a in cols if not a}
    files: list[str] = []
    if base_means:
        ref = min(base_means, key=base_means.get)
        ref_plain = next(rows for n, rows, a in cols if n == ref)
        # an agent's episodes (epoch, seed) against the reference on the same seed; baselines seed by seed
        # every run's epochs: two runs' last k epochs need not have the same numbers
        epochs = sorted({e.epoch for run in nets for e in last_k(run, k)})
        ref_rows = [{**r, "controller": ref, "seed": f"{epoch}:{r['seed']}"} for epoch in epochs for r in ref_plain]
        tail = [t for t in episode_tail(tail_rows + ref_rows, ref, "mean_delay") if t["controller"] != ref]
        tail += episode_tail([{**r, "controller": n} for n, rows, a in cols if not a for r in rows], ref, "mean_delay")
        text += [f"### The tail (network delay per episode, against {ref}, the best baseline)", "",
                 _md_table(["controller", "episodes", "median (s)", "worst (s)", f"episodes worse than {ref}",
                            "gridlock signs"],
                           [[t["controller"], str(t["episodes"]), _f(t["median"]), _f(t["worst"], 1),
                             f"{t['worse_than_ref']}/{t['shared_seeds']}", str(t["gridlock_signs"])] for t in tail]),
                 "", "(an agent's episodes are its last epochs' evaluation episodes; each is compared with the "
                 "reference on the same seed)", ""]
        files += _network_plots(nets, base_means, out)
        text += ["![network delay per epoch](network_delay.png)", "",
                 "![network delay against wall-clock](network_delay_vs_time.png)", ""]
    panels = {}
    for name, rows, _ in cols:
        per: dict[str, list[float]] = {}
        for r in rows:
            for s in _per_signal(r):
                per.setdefault(s["tls_id"], []).append(float(s["mean_queue"]))
        if per:
            panels[name] = {tls: sum(v) / len(v) for tls, v in per.items()}
    if panels:
        try:
            from .netmap import draw_network_map
            from ..scenario import load_scenario
            draw_network_map(load_scenario(nets[0].cfg.scenario).net_file, panels, out / "map.png",
                             label="mean queue (halted vehicles on the signal's incoming lanes)",
                             title=f"Mean queue per signal: agents over their last {k} evaluated epochs, baselines "
                                   "over their episodes on the same seeds")
            files.append("map.png")
            text += ["![mean queue per signal](map.png)", ""]
        except (RuntimeError, ValueError, OSError) as e:  # a map is a bonus: say why there is none
            text += [f"(no map: {e})", ""]
    return "\n".join(text), files


def write_signals_csv(runs: list[Run], baselines: Baselines, specs: Sequence[str], k: int, path: Path) -> None:
    """signals.csv: per controller (each run over its last k evaluated epochs' episodes, each baseline
    over its episodes on that run's seeds) and signal, the mean per-signal figures (episodes.SIGNAL_COLUMNS)."""
    from .outputs import write_signal_csv
    cols: dict[str, list[dict]] = {}
    for run in runs:
        cols[run.name] = [{**r, "signals": _per_signal(r)} for r in _rows_of_epochs(run, last_k(run, k))]
        key = baseline_key(run.cfg, run.seeds)
        for spec in specs:
            rows = baselines.rows.get(key, {}).get(spec, [])
            name = spec if spec not in cols else f"{spec} ({run.name})"
            if rows and name not in cols:
                cols[name] = [{**r, "signals": _per_signal(r)} for r in rows]
    write_signal_csv(path, cols)


def _network_plots(nets: list[Run], base_means: dict[str, float], out: Path) -> list[str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    files = []
    for fname, x_of, xlabel in (("network_delay.png", lambda p: p[0], EPOCH_AXIS),
                                ("network_delay_vs_time.png", lambda p: None if p[1] is None else p[1] / 60,
                                 TIME_AXIS)):
        fig, ax = plt.subplots(figsize=FIGSIZE, dpi=110, layout="constrained")
        for i, run in enumerate(nets):
            pts = [(x_of(p), p[2]) for p in _epoch_series(run, "mean_delay") if x_of(p) is not None]
            if pts:
                _curve(ax, *zip(*pts), i, run.name)
        for j, (name, level) in enumerate(base_means.items()):
            color, ls = BASELINE_STYLES[j % len(BASELINE_STYLES)]
            ax.axhline(level, color=color, ls=ls, lw=1.1, label=f"{name}: {_level(level, 's')}")
        _finish(ax, xlabel, "network delay per trip (s)", "Network delay per trip during evaluation", "delay")
        fig.savefig(out / fname)
        plt.close(fig)
        files.append(fname)
    return files


def make_report(run_dirs: Sequence[str | Path], out: str | Path, last_k: int = 10,
                baselines: Sequence[str] = DEFAULT_BASELINES, baseline_json: str | Path | None = None,
                command: str | None = None, evaluate_fn: Evaluate | None = None,
                until_minutes: float | None = None) -> dict[str, Any]:
    """Write the report for these runs into `out`; returns {"methods", "runs", "baselines", "files"}.

    until_minutes: use only the epochs evaluated within that much wall-clock of each run."""
    if last_k < 1:
        raise ReportError(f"--last-k must be >= 1, got {last_k}")
    if until_minutes is not None and not until_minutes > 0:
        raise ReportError(f"--until-minutes must be > 0, got {until_minutes}")
    if not run_dirs:
        raise ReportError("no run directory given")
    runs = distinct_names([load_run(p) for p in run_dirs])
    if until_minutes is not None:
        runs = [cut_at(r, until_minutes) for r in runs]
    specs = list(dict.fromkeys(s.strip() for s in baselines if s.strip()))
    for spec in specs:
        controller_name(spec, runs[0].cfg)  # a bad spec fails before anything is evaluated
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    from ..episodes import limits_set
    limits = sorted({lim for run in runs for lim in limits_set(run.cfg.env)})
    rule = (f"baselines run by their own rules, without the agents' safety limits ({', '.join(limits)}), as "
            "`dist-tlc evaluate` runs them" if limits and specs else "")
    if rule:
        print(f"note: {rule}", file=sys.stderr)
    bl = get_baselines(runs, specs, out / "baselines.json", Path(baseline_json) if baseline_json else None,
                       evaluate_fn)
    ms = methods(runs, bl, specs, last_k)
    table1_csv(ms, out / "table1.csv")
    t1 = table1_md(ms, last_k)
    (out / "table1.md").write_text(t1)
    learn = learning_md(runs, bl, specs)
    (out / "learning.md").write_text(learn)
    write_epochs_csv(runs, ms, out / "epochs.csv")
    images = plot_all(ms, out)
    net_text, net_files = network_md(runs, bl, specs, last_k, out)
    write_signals_csv(runs, bl, specs, last_k, out / "signals.csv")
    if net_text:
        (out / "network.md").write_text(net_text)
    command = command or f"dist_tlc.report.make_report({[str(p) for p in run_dirs]!r}, {str(out)!r}, last_k={last_k}, " \
                         f"baselines={specs!r}, baseline_json={baseline_json!r}, until_minutes={until_minutes!r})"
    sources = sorted({f"  - {spec}: {src}" for (_, spec), src in bl.source.items()})
    report = [f"# Training report: {', '.join(m.name for m in ms if m.kind == 'agent')}", "",
              f"- generated {time.strftime('%Y-%m-%d %H:%M:%S %Z')} at git commit `{git_commit().get('commit', 'unknown (not a git checkout)')}`",
              f"- command: `{command}`", "- runs:"]
    for run in runs:
        report.append(f"  - {run.name}: `{run.path}` (algo {run.cfg.train.algo}, observation "
                      f"{run.cfg.env.observation}, reward {reward_label(run.cfg)}, evaluation seeds "
                      f"{run.seeds[0]}..{run.seeds[-1]}, time per epoch from {run.time_source})")
    report += ["- baselines (evaluated with env.observation = \"vector\": no baseline looks at the frames, "
               f"and the metrics are the same as with camera observations{'; ' + rule if rule else ''}):", *sources, "",
               "\"Delay\" / \"cumulative delay\" (the paper's word) = our mean waiting time per vehicle (s), "
               "including vehicles still near the junction at the end (docs/design.md).", "",
               *( [net_text] if net_text else []), t1, learn, "## Figures", ""]
    captions = {"reward.png": "Average reward (paper Fig. 3)", "delay.png": "Average delay per vehicle (paper Fig. 4)",
                "queue.png": "Average queue length (paper Fig. 5)", "delay_vs_time.png": "Delay against wall-clock time"}
    report += [f"![{captions[f]}]({f})\n" for f in images]
    report += ["Per-epoch numbers: [epochs.csv](epochs.csv); Table 1 as CSV: [table1.csv](table1.csv); per signal "
               "(queue, delay per vehicle, level of service A-F, switches, green shares): [signals.csv](signals.csv).", ""]
    (out / "report.md").write_text("\n".join(report))
    return {"methods": ms, "runs": runs, "baselines": bl,
            "files": ["table1.md", "table1.csv", "learning.md", "epochs.csv", "signals.csv", *images, "report.md",
                      *(["network.md", *net_files] if net_text else [])]}


def _shown_path(path: str) -> str:
    """A scenario file as a report shows it: relative to the working directory when inside it
    (a report committed to a repository should not carry one machine's absolute paths)."""
    if not path:
        return ""
    p = Path(path)
    try:
        return str(p.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(p)
