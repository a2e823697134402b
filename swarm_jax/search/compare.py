"""Strategies side by side at equal budgets, with the Hydra Optuna sweeper (TPE) driving
``swarm-sim`` one trial per job on the same objective and training scenarios.

    python -m swarm_jax.search.compare --study u_trap_c1c2 --budget 128 --out DIR

Writes ``DIR/compare.csv`` and ``DIR/compare.md`` (best training objective, its held-out
objective and escape rate, wall time, evaluations per second), ``DIR/convergence.png`` (every
strategy and Optuna on one figure) and ``DIR/optuna/`` (the sweeper's multirun directory).
Wall times include compilation (Optuna's include starting the process: that is what a user
waits for). An Optuna trial on an infeasible point (``c1 >= c2``) is charged to its budget and
scores ``infeasible_value``; the in-graph strategies reject such points without charging them.

A strategy is a file of the ``search`` group, or ``LABEL=FILE`` to run one file twice with
different settings (``--strategy-override LABEL:KEY=VALUE``). With ``--seeds 0,1,2,3,4`` every
strategy runs once per seed (``search.seed``) instead, with no Optuna and no held-out report:

    python -m swarm_jax.search.compare --study u_trap_c1c2 --budget 128 --seeds 0,1,2,3,4 \
        --strategies es,cma_es=evosax,snes=evosax --strategy-override snes:search.algorithm=SNES

writes ``DIR/seeds.csv`` (one row per run), ``DIR/seeds_curves.csv`` (best objective so far
after each compiled call of each run), ``DIR/seeds.md`` (per strategy: median, min and max over
the seeds of the best objective after a quarter, half and all of the budget; median wall time)
and ``DIR/seeds_convergence.png`` (the median and the min-max band of the excess over the best
objective of all runs, against evaluations).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import yaml
from hydra.core.global_hydra import GlobalHydra

from swarm_jax.config import compose
from swarm_jax.params import flat_params
from swarm_jax.search import config as SC
from swarm_jax.search.problem import SearchError
from swarm_jax.search.strategies import STRATEGIES, check_budget, run_search


def _compose(name: str, overrides: list[str]):
    GlobalHydra.instance().clear()
    return compose(name, *overrides)


def run_optuna(study: str, budget: int, axes, out: Path, extra: list[str], seed: int = 0):
    """One ``swarm-sim`` multirun with the Optuna sweeper; returns (best value, params, wall,
    per-trial values in order)."""
    params = []
    for a in axes:
        iv = f"interval({a.low},{a.high})"
        params.append(f"{a.name}=" + (f"tag(log,{iv})" if a.log else iv))
    cmd = [sys.executable, "-m", "swarm_jax.cli.sim", "--config-name=search_trial",
           "--multirun", "hydra/sweeper=optuna", f"hydra.sweeper.n_trials={budget}",
           "hydra.sweeper.direction=minimize", f"hydra.sweeper.sampler.seed={seed}",
           f"search_study={study}", f"hydra.sweep.dir={out}", *params, *extra]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise RuntimeError(f"optuna sweep failed:\n{r.stderr[-3000:]}")
    res = yaml.safe_load((out / "optimization_results.yaml").read_text())
    trials = sorted((p for p in out.iterdir() if p.is_dir() and p.name.isdigit()),
                    key=lambda p: int(p.name))
    values = [json.loads((p / "trial.json").read_text())["value"] for p in trials]
    return float(res["best_value"]), res["best_params"], wall, values


def markdown(df: pd.DataFrame, floatfmt: str = ".4g") -> str:
    """A Markdown table (:func:`swarm_jax.results.markdown`), floats in ``floatfmt``."""
    from swarm_jax.results import markdown as table

    return table(df, floatfmt, missing="nan") + "\n"


def parse_strategies(text: str) -> list[tuple[str, str]]:
    """``"es,cma=evosax"`` -> ``[("es", "es"), ("cma", "evosax")]``: (label, search file)."""
    out = []
    for item in (s for s in text.split(",") if s):
        label, _, name = item.partition("=")
        out.append((label, name or label))
    labels = [lb for lb, _ in out]
    if len(set(labels)) != len(labels):
        raise SystemExit(f"error: --strategies: a label appears twice in {labels}")
    return out


def seed_study(problem, specs: list[tuple[str, object]], seeds: list[int], budget: int,
               log=print) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Every (label, :class:`Strategy`) once per seed at ``budget``; returns (one row per
    run, the best-so-far curves: strategy, seed, evaluations, best_objective, one row per
    compiled call: the points of one call are evaluated together, so no order among them)."""
    runs, curves = [], []
    for label, strat in specs:
        for seed in seeds:
            st = dataclasses.replace(strat, seed=int(seed))
            t0 = time.perf_counter()
            hist = run_search(problem, st, budget)
            wall = time.perf_counter() - t0
            c = hist.convergence()[["evaluations", "best_objective"]]
            best = float(c["best_objective"].iloc[-1])
            runs.append({"strategy": label, "seed": int(seed), "evaluations": hist.evaluations,
                         "rejected": hist.infeasible, "best_objective": best,
                         "wall_seconds": wall, "strategy_seconds": wall - hist.evaluate_seconds})
            curves.append(c.assign(strategy=label, seed=int(seed)))
            log(f"{label} seed {seed}: {hist.evaluations} evaluations, best {best:.6g}, "
                f"{wall:.1f} s")
    curves = pd.concat(curves, ignore_index=True)
    return pd.DataFrame(runs), curves[["strategy", "seed", "evaluations", "best_objective"]]


def best_after(curves: pd.DataFrame, evaluations: int) -> pd.Series:
    """Per (strategy, seed): the best objective after the last call that ends at or before
    ``evaluations`` (``inf`` if none does)."""
    c = curves[curves["evaluations"] <= evaluations]
    out = c.groupby(["strategy", "seed"], sort=False)["best_objective"].min()
    full = curves.groupby(["strategy", "seed"], sort=False)["best_objective"].min()
    return out.reindex(full.index, fill_value=np.inf)


def seed_summary(runs: pd.DataFrame, curves: pd.DataFrame, budget: int) -> pd.DataFrame:
    """Per strategy: median, min and max over the seeds of the best objective after a
    quarter, half and all of ``budget`` evaluations; evaluations spent; on how many seeds it
    ended lowest of all strategies (ties to the first listed); median wall time; median and
    largest time outside the evaluator (the strategy's own, with any compilation of it)."""
    rows = []
    at = {e: best_after(curves, e) for e in (budget // 4, budget // 2)}
    final = runs.pivot(index="seed", columns="strategy", values="best_objective")
    winner = final.idxmin(axis=1)  # per seed, the strategy with the lowest final objective
    for label, g in runs.groupby("strategy", sort=False):
        row = {"strategy": label, "seeds": len(g), "evaluations (min)": int(g["evaluations"].min()),
               "rejected (total)": int(g["rejected"].sum())}
        for e, b in at.items():
            row[f"J@{e} median"] = float(b[label].median())
        ends = g["best_objective"]
        row[f"J@{budget} median"] = float(ends.median())
        row[f"J@{budget} min"] = float(ends.min())
        row[f"J@{budget} max"] = float(ends.max())
        row["best of all (seeds)"] = int((winner == label).sum())
        row["wall s median"] = float(g["wall_seconds"].median())
        row["strategy s median"] = float(g["strategy_seconds"].median())
        row["strategy s max"] = float(g["strategy_seconds"].max())
        rows.append(row)
    return pd.DataFrame(rows)


def main(argv=None) -> pd.DataFrame:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default="u_trap_c1c2")
    ap.add_argument("--budget", type=int, default=128)
    ap.add_argument("--out", type=Path, default=Path("outputs/search_compare"))
    ap.add_argument("--strategies", default=",".join(STRATEGIES) + ",optuna")
    ap.add_argument("--override", action="append", default=[],
                    help="extra override for every run, e.g. sim.n_steps=4000")
    ap.add_argument("--strategy-override", action="append", default=[],
                    help="LABEL:KEY=VALUE for one strategy, e.g. grid:search.grid_num=4")
    ap.add_argument("--seeds", default="",
                    help="comma-separated search.seed values: every strategy once per seed")
    args = ap.parse_args(argv)
    out = args.out / args.study
    out.mkdir(parents=True, exist_ok=True)
    per = {}
    for item in args.strategy_override:
        name, _, ov = item.partition(":")
        per.setdefault(name, []).append(ov)
    specs = parse_strategies(args.strategies)
    names = [label for label, _ in specs]
    base_over = [f"search_study={args.study}", f"budget={args.budget}", *args.override]
    built = SC.build(_compose("swarm_search", base_over))
    problem = built.problem
    strategies = {}
    for label, file in specs:
        if file == "optuna":
            continue
        cfg = _compose("swarm_search", [*base_over, f"search={file}", *per.get(label, [])])
        strategies[label] = SC.strategy(cfg.search)
        try:  # every strategy's settings before the first run
            check_budget(strategies[label], problem.dim, args.budget)
        except SearchError as e:
            raise SystemExit(f"error: {label}: {e}") from None
    if args.seeds:
        seeds = [int(s) for s in args.seeds.split(",") if s]
        if "optuna" in names:
            print("--seeds: Optuna is not run (one sweeper process per seed is too slow)")
        runs, curves = seed_study(problem, list(strategies.items()), seeds, args.budget)
        summary = seed_summary(runs, curves, args.budget)
        runs.to_csv(out / "seeds.csv", index=False)
        curves.to_csv(out / "seeds_curves.csv", index=False)
        (out / "seeds.md").write_text(markdown(summary, ".6g"))  # they differ by 1e-4
        from swarm_jax.search import plots

        fig = plots.plot_seed_convergence(
            curves, f"{args.study}: budget {args.budget}, {len(seeds)} seeds")
        fig.savefig(out / "seeds_convergence.png", bbox_inches="tight")
        print(summary.to_string(index=False))
        return summary
    rows, conv, bests = [], [], []
    for name, strat in strategies.items():
        t0 = time.perf_counter()
        hist = run_search(problem, strat, args.budget, log=print)
        wall = time.perf_counter() - t0
        b = hist.best()
        bests.append(b[list(problem.names)].to_numpy(float))
        conv.append(hist.convergence())
        rows.append({"strategy": name, "evaluations": hist.evaluations,
                     "rejected": hist.infeasible, "best_objective": float(b["objective"]),
                     "train_escape_rate": float(b["escape_rate"]),
                     "train_formation_error": float(b["formation_error"]),
                     **{n: float(b[n]) for n in problem.names}, "wall_seconds": wall,
                     "evaluations_per_second": hist.evaluations / wall})
    if "optuna" in names:
        value, params, wall, values = run_optuna(args.study, args.budget, problem.axes,
                                                 (out / "optuna").resolve(), args.override)
        x = np.array([float(params[n]) for n in problem.names])
        from swarm_jax.search.problem import make_population_evaluator

        tr = make_population_evaluator(problem, 1)(x[None])
        bests.append(x)
        conv.append(pd.DataFrame({"strategy": "optuna", "round": np.arange(len(values)),
                                  "evaluations": np.arange(1, len(values) + 1),
                                  "best_objective": np.minimum.accumulate(values)}))
        rows.append({"strategy": "optuna (hydra sweeper, TPE)", "evaluations": len(values),
                     "rejected": int(sum(v >= 10.0 for v in values)), "best_objective": value,
                     "train_escape_rate": float(tr["escape_rate"][0]),
                     "train_formation_error": float(tr["formation_error"][0]),
                     **{n: float(x[j]) for j, n in enumerate(problem.names)},
                     "wall_seconds": wall, "evaluations_per_second": len(values) / wall})
    # every strategy's best point, and the base gains, on the held-out scenarios in one call
    from swarm_jax.search.problem import make_population_evaluator

    held = dataclasses.replace(problem, scenarios=built.heldout)
    base = flat_params(problem.base)
    base_x = np.array([float(base[n]) for n in problem.names])
    xs = np.stack([*bests, base_x])
    ho = make_population_evaluator(held, len(xs))(xs)
    for i, r in enumerate(rows):
        r["heldout_objective"] = float(ho["objective"][i])
        r["heldout_escape_rate"] = float(ho["escape_rate"][i])
        r["heldout_formation_error"] = float(ho["formation_error"][i])
    tr = make_population_evaluator(problem, 1)(base_x[None])
    rows.append({"strategy": "base gains (no search)", "evaluations": 0, "rejected": 0,
                 "best_objective": float(tr["objective"][0]),
                 "train_escape_rate": float(tr["escape_rate"][0]),
                 "train_formation_error": float(tr["formation_error"][0]),
                 **{n: float(base_x[j]) for j, n in enumerate(problem.names)},
                 "heldout_objective": float(ho["objective"][-1]),
                 "heldout_escape_rate": float(ho["escape_rate"][-1]),
                 "heldout_formation_error": float(ho["formation_error"][-1])})
    df = pd.DataFrame(rows)
    df.to_csv(out / "compare.csv", index=False)
    (out / "compare.md").write_text(markdown(df))
    from swarm_jax.search import plots

    fig = plots.plot_convergence(pd.concat(conv, ignore_index=True),
                                 f"{args.study}: budget {args.budget} evaluations")
    fig.savefig(out / "convergence.png", bbox_inches="tight")
    print(df.to_string(index=False))
    return df


if __name__ == "__main__":
    main()
