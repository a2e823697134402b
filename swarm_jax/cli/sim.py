"""``swarm-sim``: run one scenario, print its metrics, write ``metrics.json``, the figures and
the stored run ``trajectory.nc`` (:mod:`swarm_jax.store`; ``swarm-replay RUN_DIR`` redraws the
figures from it).

    swarm-sim scenario=paper_u_trap gains.c1=0.5 model=paper_literal hydra.run.dir=out/run1
"""

from __future__ import annotations

import importlib
import json
import sys
import threading
import time
from pathlib import Path

import jax
import numpy as np
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from swarm_jax import config as C
from swarm_jax import files, store
from swarm_jax.cli import command, hydra_app, log
from swarm_jax.compilation_cache import use_default as use_default_compilation_cache
from swarm_jax.params import flat_params, limits_name
from swarm_jax.rollout import simulate
from swarm_jax.scenarios import batch_size, take
from swarm_jax.search.config import register_search_configs
from swarm_jax.store import json_value as _json_value

C.register_configs()
register_search_configs()  # conf/search_trial.yaml: the trial mode of docs/search.md


def write_figures(out_dir: Path, scn, traj, params, metrics: dict, title: str,
                  snapshots: int = 5, animate: bool = False, rotation: bool = True) -> list[Path]:
    """``trajectory.png`` and ``distances.png`` (and ``animation.gif`` when ``animate``) of one
    run into ``out_dir``; what ``swarm-sim`` draws and ``swarm-replay`` redraws.

    A large scene (one that ``sim.neighbours=auto`` sends to the neighbour path) gets
    ``large_scene.png`` instead (:func:`swarm_jax.plots.plot_large_scene`: map, swarm, paths)
    and no animation: the small-scene figures draw a legend entry per robot and a curve per
    robot pair, which at N = 1024 is half a million curves (17 GB of memory after 14 min, and
    not done).

    ``scn``, ``traj``: one scenario and its trajectory (no batch axis); ``params``: the run's
    :class:`~swarm_jax.params.Params` (``r_beta``, ``r_alpha``, ``r0`` are read; a stored run's:
    :func:`swarm_jax.store.run_params`); ``metrics``:
    ``{name: float}``; ``rotation``: the run's ``model.rotation`` (for the legend). Returns
    the paths written."""
    from swarm_jax import plots
    from swarm_jax.neighbours import mode
    from swarm_jax.params import SimOptions

    g = params.gains
    r_beta, r_alpha, r0 = float(g.r_beta), float(g.r_alpha), float(g.r0)
    out_dir.mkdir(parents=True, exist_ok=True)
    n, m = np.shape(scn.robot_x)[-1], np.shape(scn.obstacle_x)[-1]
    if mode(SimOptions(neighbours="auto"), n, m) == "cells":
        paths = [out_dir / "large_scene.png"]
        fig = plots.plot_large_scene(scn, traj, r_alpha, title=title, metrics=metrics)
        files.write_figure(fig, paths[0], bbox_inches="tight")
        plots.plt.close(fig)
        return paths
    paths = [out_dir / "trajectory.png", out_dir / "distances.png"]
    fig = plots.plot_trajectory(scn, traj, r_beta, r_alpha, title=title,
                                n_snapshots=snapshots, metrics=metrics, rotation=rotation)
    files.write_figure(fig, paths[0], bbox_inches="tight")
    plots.plt.close(fig)
    fig = plots.plot_distances(scn, traj, r0, r_alpha, title=f"Distances between robots: {title}")
    files.write_figure(fig, paths[1], bbox_inches="tight")
    plots.plt.close(fig)
    if animate:
        paths.append(plots.save_gif(scn, traj, r_beta, r_alpha, out_dir / "animation.gif"))
    return paths


#: What the outputs of a recorded run import (the stored run's SciPy NetCDF writer, the
#: figures' Matplotlib): imported while the run computes, see :func:`preload`.
OUTPUT_MODULES = ("scipy.io", "swarm_jax.plots")


def preload(modules=OUTPUT_MODULES) -> threading.Thread:
    """Import ``modules`` in a daemon thread, started before the simulation: loading and
    running its program leaves the interpreter free most of that time (XLA works without the
    GIL), so the outputs after it find their libraries imported. An import waits for one
    under way in the thread (Python's import lock); one that fails there is simply tried
    again where it is used, and raises there."""

    def imports():
        for name in modules:
            try:
                importlib.import_module(name)
            except Exception:  # noqa: BLE001, S112 -- raised again, with its traceback, by the
                continue  # import where the module is used

    t = threading.Thread(target=imports, name="swarm-sim preload", daemon=True)
    t.start()
    return t


def what_runs(cfg: DictConfig, built, scn) -> str:
    """The first line of ``swarm-sim``: the scene (``scn``, the one scenario that runs), the
    reading and limits, the steps, the programs to compile."""
    from swarm_jax.neighbours import mode
    from swarm_jax.rollout import layout

    sim = built.sim
    n, m = int(np.sum(scn.robot_mask)), int(np.sum(scn.obstacle_mask))
    dt = float(built.params.sim.dt)
    shapes = np.shape(scn.robot_x)[-1], np.shape(scn.obstacle_x)[-1]
    path = mode(sim, *shapes)
    # the done line counts every program built: the rollout alone (the lane layout's padding
    # is done on the host, swarm_jax.rollout.pad_to_lanes); a large scene runs one variant at
    # a time
    how = ("the batch padded to whole lane blocks" if layout(*shapes) == "minor_axis"
           else "one variant at a time")
    programs = ("1 rollout program to compile" if path == "dense" else
                "1 rollout program to compile on the neighbour lists (one more for each "
                "overflow rerun)") + f", {how}"
    limits = limits_name(built.params.sim.v_max, built.params.sim.u_max, built.sim.saturation)
    return (f"swarm-sim: {cfg.scenario.name} ({n} robots, {m} obstacle points), "
            f"{built.model.departures()}, limits={limits}; {sim.n_steps} steps of {dt:g} s "
            f"({sim.n_steps * dt:g} s simulated); {programs}")


def run(cfg: DictConfig, out_dir: Path, report=None) -> dict:
    """Simulate the configured scenario and write the outputs into ``out_dir``: ``metrics.json``
    and, when a trajectory is recorded (``sim.record_every > 0``), ``trajectory.nc`` and the
    figures. Says what it does on the ``swarm_jax`` logger, with timings; ``report(record)``
    is called once the metrics are in, before anything is drawn (``swarm-sim`` prints them
    there). Returns the record of ``metrics.json``."""
    from swarm_jax.cli.terminal import SimulatedTime, compile_clock, wants_bar

    built = C.build(cfg)
    n = batch_size(built.scenarios)
    idx = cfg.scenario.index
    if not 0 <= idx < n:
        raise C.ConfigError(f"scenario.index must be in [0, {n}), got {idx}")
    scn = take(built.scenarios, idx)
    log.info(what_runs(cfg, built, scn))
    log.info("compiling and running %d steps ...", built.sim.n_steps)
    # on a terminal, a bar over the simulated time of a long run (the program then reports
    # every sim.metric_every steps, the same bits, and is compiled at every run: JAX's
    # compilation cache keeps no program with a host callback; terminal.wants_bar)
    robot_steps = built.sim.n_steps * np.shape(scn.robot_x)[-1]
    bar = (SimulatedTime(built.sim.n_steps, float(built.params.sim.dt))
           if wants_bar(cfg.get("progress", "auto"), robot_steps, sys.stderr.isatty())
           else None)
    if built.sim.record_every > 0:  # figures and a stored run will follow
        preload()
    t0 = time.perf_counter()
    try:
        with compile_clock() as clock:
            metrics, traj = simulate(built.params, scn, built.model, built.sim, progress=bar)
            jax.block_until_ready(metrics)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    log.info(clock.done(wall))
    m = {k: _json_value(v) for k, v in vars(metrics).items()}
    record = {
        "scenario": {"name": cfg.scenario.name, "family": cfg.scenario.family,
                     "seed": cfg.scenario.seed, "index": idx},
        "model": OmegaConf.to_container(cfg.model),
        "reading": built.model.describe(),
        "departures": built.model.departures(),
        "limits": limits_name(built.params.sim.v_max, built.params.sim.u_max,
                              built.sim.saturation),
        "params": {k: _json_value(v) for k, v in flat_params(built.params).items()},
        "sim": {"n_steps": built.sim.n_steps, "integrator": built.sim.integrator,
                "metric_every": built.sim.metric_every, "saturation": built.sim.saturation,
                "dtype": str(built.dtype)},
        "metrics": m,
        "wall_seconds": wall,
        "compile_seconds": clock.seconds,
        "programs": {"built": clock.programs, "from_compilation_cache": clock.cached},
        "jax_version": jax.__version__,
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    files.write_text(out_dir / "metrics.json", json.dumps(record, indent=2) + "\n")
    if report is not None:
        report(record)
    g = built.params.gains
    sp = built.params.sim
    # the title names the reading that ran (its departures from the text) and the limits, not
    # the preset: an override of a preset's switch shows
    title = (f"{cfg.scenario.name}: {built.model.departures()}\n"
             f"limits={record['limits']} (v_max={float(sp.v_max):g}, u_max={float(sp.u_max):g}),"
             f" c1={g.c1:g}, c2={g.c2:g}")
    if traj is not None:
        t0 = time.perf_counter()
        traj = jax.tree_util.tree_map(np.asarray, traj)
        scn = jax.tree_util.tree_map(np.asarray, scn)
        store.write_run(out_dir / store.TRAJECTORY, scn, traj, metrics=metrics,
                        params=built.params, model=built.model,
                        config=OmegaConf.to_yaml(cfg, resolve=True), title=title,
                        record_every=built.sim.record_every, source="swarm-sim")
        mfloat = {k: float(np.asarray(v)) for k, v in vars(metrics).items()}
        log.info("drawing the figures%s ...", " and the animation" if cfg.animate else "")
        paths = write_figures(out_dir, scn, traj, built.params, mfloat, title,
                              cfg.snapshots, cfg.animate, rotation=bool(built.model.rotation))
        log.info("wrote %s, %s in %.1f s", store.TRAJECTORY, ", ".join(p.name for p in paths),
                 time.perf_counter() - t0)
    return record


def search_trial(cfg: DictConfig, out_dir: Path) -> float:
    """Trial mode (``--config-name=search_trial``): the search objective of ``cfg.gains`` over
    the study's training scenarios, the float a Hydra sweeper (Optuna) minimises."""
    from swarm_jax.cli.terminal import significant
    from swarm_jax.search.config import evaluate_trial

    t0 = time.perf_counter()
    obj = evaluate_trial(cfg)
    value = min(float(obj["objective"]), float(cfg.infeasible_value))  # diverged: inf -> cap
    out_dir.mkdir(parents=True, exist_ok=True)
    record = {"study": cfg.study, "gains": OmegaConf.to_container(cfg.gains),
              "value": value, "objectives": {k: _json_value(v) for k, v in obj.items()},
              "wall_seconds": time.perf_counter() - t0}
    files.write_text(out_dir / "trial.json", json.dumps(record, indent=2) + "\n")
    parts = ", ".join(f"{k} {significant(float(v), 4)}" for k, v in obj.items())
    print(f"{cfg.study}: objective {significant(value, 4)} ({parts})")
    return value


@hydra_app("sim", prog="swarm-sim")
def main(cfg: DictConfig) -> float:
    use_default_compilation_cache()
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    if cfg.get("search_trial"):
        return search_trial(cfg, out_dir)
    record = run(cfg, out_dir, report=print_metrics)
    print(f"outputs in {out_dir}")
    return float(record["metrics"]["final_distance"])


def print_metrics(record: dict) -> None:
    """The metrics of a run, rounded for people (``metrics.json`` keeps every digit)."""
    from swarm_jax.cli.terminal import metric_lines
    from swarm_jax.store import from_json_value

    m = {k: from_json_value(v) for k, v in record["metrics"].items()}
    print("metrics (rounded; metrics.json has every digit):")
    print("\n".join(metric_lines(m)), flush=True)


#: The ``swarm-sim`` console script: ``main``, then the process ends (cli.end_process).
script = command(main)

if __name__ == "__main__":
    script()
