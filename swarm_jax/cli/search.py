"""``swarm-search``: tune gains for escape success and formation error, report on held-out seeds.

    swarm-search                                   # Sobol over (c1, c2), the u_trap_c1c2 study
    swarm-search search=es budget=256
    swarm-search search_study=link_gains search=optax

Outputs in the Hydra run dir: ``evaluations.parquet`` (every point on the training scenarios),
``pareto.csv`` / ``pareto.parquet`` / ``pareto.png`` (escape rate against formation error),
``convergence.csv`` / ``convergence.png`` (best objective against evaluations), ``heldout.csv``
(the best point, the front's best points and the base gains on the held-out scenarios and the
paper cases), ``summary.json``, and ``gains/best.yaml`` in the format of the packaged
``swarm_jax/conf/gains/`` so that ``swarm-sim 'hydra.searchpath=[file://RUN_DIR]' gains=best``
(and ``swarm-sweep``) load it.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np
import pandas as pd
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from swarm_jax import files, names
from swarm_jax.cli import command, hydra_app, log
from swarm_jax.params import flat_params
from swarm_jax.search import config as SC

SC.register_search_configs()


def write_gains_yaml(path: Path, gains: dict, name: str, comment: str) -> None:
    """A gains config in the format of ``swarm_jax/conf/gains/paper.yaml`` (``name``, then
    every gain)."""
    from swarm_jax.params import Gains

    lines = [f"# {line}" for line in comment.splitlines()] + [f"name: {name}"]
    for f in dataclasses.fields(Gains):
        lines.append(f"{f.name}: {float(gains[f.name])!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    files.write_text(path, "\n".join(lines) + "\n")


def _gains_of(problem, row) -> dict:
    """The gains of the point ``row`` (its searched parameters on top of the base), by name."""
    from swarm_jax.params import replace_flat

    point = replace_flat(problem.base, **{n: float(row[n]) for n in problem.names})
    return {names.leaf(k): float(v) for k, v in flat_params(point).items()
            if names.group(k) == "gains"}


def _json(v):
    if isinstance(v, float | np.floating):
        return None if not math.isfinite(float(v)) else float(v)
    if isinstance(v, np.integer | np.bool_):
        return v.item()
    return v


def run(cfg: DictConfig, out_dir: Path) -> dict:
    from swarm_jax import scenarios as S
    from swarm_jax.cli.terminal import stage
    from swarm_jax.search.objectives import pareto_front
    from swarm_jax.search.problem import check_memory, make_variant_evaluator, masked_objectives
    from swarm_jax.search.strategies import check_budget, run_search

    strat = SC.strategy(cfg.search)
    check_budget(strat, len(cfg.space.axes), cfg.budget)  # before building any scenario
    if cfg.front_top < 0:
        raise SC.SearchError(f"front_top must be >= 0, got {cfg.front_top}")
    built = SC.build(cfg)
    problem = built.problem
    limit = None if cfg.memory_limit_gb is None else int(cfg.memory_limit_gb * 2**30)
    # the report: held-out scenarios, the paper cases, and the training set, in one batch
    sets = [("heldout", built.heldout), *built.report.items(), ("train", problem.scenarios)]
    sizes = [S.batch_size(b) for _, b in sets]
    report = dataclasses.replace(problem, scenarios=S.stack([b for _, b in sets]))
    n_report = cfg.front_top + 2
    check_memory(report, n_report, limit, key="front_top")  # before any compute
    log.info("study %s: %d axes %s, %d training scenarios, %d held-out, strategy %s, budget %d"
             " evaluations of %d steps each; the evaluator and the report compile once each",
             cfg.study, problem.dim, list(problem.names), problem.n_scenarios, sizes[0],
             strat.name, cfg.budget, problem.sim.n_steps)
    t0 = time.perf_counter()
    hist = run_search(problem, strat, int(cfg.budget), limit, log=log.info,
                      progress=cfg.progress)
    wall = time.perf_counter() - t0
    out_dir.mkdir(parents=True, exist_ok=True)
    df = hist.frame()
    files.write_table(df, out_dir / "evaluations.parquet")
    valid = df["feasible"].to_numpy() & (df["diverged"].to_numpy() == 0)
    front = pareto_front(df["escape_rate"], df["formation_error"], valid)
    pareto = df[front].sort_values("formation_error")
    files.write_table(pareto, out_dir / "pareto.csv")
    files.write_table(pareto, out_dir / "pareto.parquet")
    conv = hist.convergence()
    files.write_table(conv, out_dir / "convergence.csv")
    best = hist.best()

    # the best point, the front's best by objective, and the base gains, on every set
    base = flat_params(problem.base)
    base_x = np.array([[float(base[n]) for n in problem.names]])
    cand = [("best", best[list(problem.names)].to_numpy(float)[None])]
    top = pareto.sort_values("objective").head(cfg.front_top)
    cand += [(f"front_{i}", r[list(problem.names)].to_numpy(float)[None])
             for i, (_, r) in enumerate(top.iterrows())]
    cand.append(("base", base_x))
    xs = np.concatenate([x for _, x in cand])
    with stage(log.info, f"the report: {len(xs)} points (best, front, base) on "
                         f"{S.batch_size(report.scenarios)} scenarios (held-out, paper cases, "
                         "training)"):
        m, ok = make_variant_evaluator(report, n_report)(xs)
    rows, lo = [], 0
    for (set_name, _), size in zip(sets, sizes, strict=True):
        obj = masked_objectives({k: v[:, lo:lo + size] for k, v in m.items()}, ok,
                                problem.weights)
        lo += size
        for i, (label, _) in enumerate(cand):
            if set_name == "train" and label != "base":
                continue  # the search already scored these on the training set
            rows.append({"set": set_name, "point": label,
                         **{n: xs[i, j] for j, n in enumerate(problem.names)},
                         **{k: float(np.asarray(v)[i]) for k, v in obj.items()}})
    rep = pd.DataFrame(rows)
    files.write_table(rep, out_dir / "heldout.csv")

    gains = _gains_of(problem, best)
    write_gains_yaml(out_dir / "gains" / "best.yaml", gains, "best",
                     f"swarm-search study={cfg.study} strategy={strat.name} budget={cfg.budget}\n"
                     f"train objective {best['objective']:.4g}, escape rate "
                     f"{best['escape_rate']:.3g}, formation error {best['formation_error']:.4g}\n"
                     f"use: swarm-sim 'hydra.searchpath=[file://{out_dir.resolve()}]' gains=best")
    summary = {
        "study": cfg.study, "strategy": strat.name, "budget": int(cfg.budget),
        "evaluations": hist.evaluations, "rejected": hist.infeasible,
        "diverged_points": int((df["diverged"] > 0).sum()), "wall_seconds": wall,
        "evaluations_per_second": hist.evaluations / wall if wall else None,
        "best": {k: _json(v) for k, v in best.items()},
        "pareto": [{k: _json(v) for k, v in r.items()} for _, r in pareto.iterrows()],
        "heldout": [{k: _json(v) for k, v in r.items()} for _, r in rep.iterrows()],
        "train_scenarios": sorted({f"{n}:{f}:{s}" for n, f, s in built.train_labels}),
        "heldout_scenarios": sorted({f"{n}:{f}:{s}" for n, f, s in built.heldout_labels}),
        "config": OmegaConf.to_container(cfg, resolve=True),
    }
    files.write_text(out_dir / "summary.json", json.dumps(summary, indent=2, default=_json) + "\n")
    if cfg.plots:
        from swarm_jax.search import plots

        hb = rep[(rep["set"] == "train") & (rep["point"] == "base")].iloc[0]
        ref = {"label": "base gains " + ", ".join(f"{n.split('.', 1)[1]}={base_x[0, j]:g}"
                                                 for j, n in enumerate(problem.names)),
               "escape_rate": hb["escape_rate"], "formation_error": hb["formation_error"]}
        title = f"{cfg.study}: {strat.name}, {hist.evaluations} evaluations (training scenarios)"
        files.write_figure(plots.plot_pareto(df, front, ref, title), out_dir / "pareto.png",
                           bbox_inches="tight")
        files.write_figure(plots.plot_convergence(conv, title), out_dir / "convergence.png",
                           bbox_inches="tight")
    return summary


def _print(summary: dict, out_dir: Path) -> None:
    """The search's outcome for people: 4 significant digits (the files keep every one)."""
    from swarm_jax.cli.terminal import significant

    def num(v) -> str:
        return "nan" if v is None else significant(float(v), 4)

    b = summary["best"]
    print(f"\n{summary['study']} / {summary['strategy']}: {summary['evaluations']} evaluations "
          f"({summary['rejected']} infeasible rejected, {summary['diverged_points']} diverged) "
          f"in {summary['wall_seconds']:.1f} s")
    params = [k for k in b if names.is_param(k)]
    print("best (training): " + ", ".join(f"{k}={num(b[k])}" for k in params)
          + f"  objective={num(b['objective'])} escape={num(b['escape_rate'])} "
          f"formation_error={num(b['formation_error'])}")
    print("held-out and paper cases:")
    for r in summary["heldout"]:
        if r["point"] in ("best", "base"):
            print(f"  {r['set']:<14} {r['point']:<6} escape={num(r['escape_rate'])} "
                  f"formation_error={num(r['formation_error'])} objective={num(r['objective'])}")
    print(f"outputs in {out_dir}; best gains: {out_dir / 'gains' / 'best.yaml'}")


@hydra_app("swarm_search", prog="swarm-search")
def main(cfg: DictConfig) -> float:
    from swarm_jax.compilation_cache import use_default

    use_default()
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    summary = run(cfg, out_dir)
    _print(summary, out_dir)
    return float(summary["best"]["objective"])


#: The ``swarm-search`` console script: ``main``, then the process ends (cli.end_process).
script = command(main)

if __name__ == "__main__":
    script()
