"""``swarm-calibrate``: which reading and which actuator limits reproduce the paper's figures?

    swarm-calibrate                                   # about 47 min on a 2-core CPU
    swarm-calibrate hydra.run.dir=outputs/calibration calibration.robustness=false
    swarm-calibrate sweep=calibration_formation calibration.refine_rounds=0   # the rerun

Runs the calibration study (``swarm_jax/conf/sweep/calibration.yaml``: every combination of the
reading switches x ``sim.v_max`` x ``sim.u_max`` x ``r_alpha`` x ``k_ov`` on the two paper cases,
resumable like any study), ranks every combination against what the paper reports
(:mod:`swarm_jax.calibration`), reruns the winner with other steps, RK4, float64 and perturbed
starts, and draws its Figs. 6-8 beside the paper's descriptions. Outputs in the run directory:
``results.parquet``, ``calibration.csv`` (every combination, ranked), ``calibration.md`` (the
top rows), ``robustness.csv`` / ``.md``, ``winner.yaml`` (the presets to copy into
``swarm_jax/conf/model/`` and ``swarm_jax/conf/limits/``), ``fig6_fig7_u_trap.png``,
``fig8_wall.png``, ``summary.json`` and ``left_<reading>.md`` (the top rows ranked under the
other reading of Fig. 8's "towards the left": ``calibration.left`` names the one that picks the
winner, ranked in ``calibration.md``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from swarm_jax import config as C
from swarm_jax import files
from swarm_jax import names as N
from swarm_jax.cli import command, hydra_app, log

C.register_calibrate_configs()


def _yaml_presets(row, model) -> str:
    """The winner as the YAML of a ``model`` preset and a ``limits`` preset."""
    lines = ["# --- swarm_jax/conf/model/<name>.yaml (the reading)", "name: <name>"]
    lines += [f"{k}: {v}" for k, v in vars(model).items()]
    lines += ["", "# --- swarm_jax/conf/limits/paper.yaml (the actuator limits)", "# @package sim"]
    for k in ("v_max", "u_max"):
        v = float(row[N.join("sim", k)])
        lines.append(f"{k}: {'.inf' if math.isinf(v) else repr(v)}")
    lines += ["", "# --- gains not in Table I (swarm_jax/conf/gains/paper.yaml)"]
    lines += [f"{k}: {float(row[N.join('gains', k)])!r}" for k in ("r_alpha", "k_ov")]
    return "\n".join(lines) + "\n"


def _readings_of_left(df, tolerance: float, out_dir: Path, top: int, left: str) -> dict:
    """The last table ranked under each reading of Fig. 8's "left" (the top rows of the
    readings other than ``left``, which ranks ``calibration.md``, written to
    ``left_<reading>.md``): how many combinations meet every criterion, and the winner with
    its score and misses."""
    from swarm_jax import calibration as K

    out = {}
    for name in K.LEFT:
        ranked = K.deduplicate(K.rank(df, name))
        if name != left:
            files.write_text(out_dir / f"left_{name}.md", K.markdown(ranked, top, name) + "\n")
        best = K.winner(ranked, tolerance)
        out[name] = {"meeting_every_criterion": int((ranked["failed"] == 0).sum()),
                     "winner": K.describe(best), "score": float(best["score"]),
                     "misses": {c: float(best[c]) for c, _ in K.criteria(name) if best[c] < 1}}
    return out


def figures(model, params, out_dir: Path, n_steps: int) -> dict:
    """The winner's runs of both paper cases, recorded, drawn beside the paper's text."""
    import numpy as np

    from swarm_jax import calibration as K
    from swarm_jax import plots
    from swarm_jax import scenarios as S
    from swarm_jax.params import SimOptions
    from swarm_jax.rollout import simulate

    out = {}
    scns = [S.PAPER_CASES[c]() for c in K.CASES]
    m, traj = simulate(params, S.stack(scns), model, SimOptions(n_steps=n_steps,
                                                                record_every=20))
    names = {"paper_u_trap": "fig6_fig7_u_trap.png", "paper_wall": "fig8_wall.png"}
    for i, case in enumerate(K.CASES):
        one = type(traj)(*(np.asarray(getattr(traj, f))[i] for f in ("t", "px", "py", "vx",
                                                                       "vy")))
        met = {k: float(np.asarray(v)[i]) for k, v in vars(m).items()}
        fig = plots.plot_paper_comparison(scns[i], one, params, model, met,
                                          K.paper_text(case), title=f"{case}, calibrated")
        files.write_figure(fig, out_dir / names[case], bbox_inches="tight")
        plots.plt.close(fig)
        out[case] = met
    return out


def check_calibration(c) -> None:
    """Refuse a ``calibration`` config (a composed ``swarm-calibrate`` one's) naming the key."""
    from swarm_jax.calibration import LEFT
    from swarm_jax.errors import SwarmJaxError, check_seed

    if c.left not in LEFT:
        raise C.ConfigError(f"calibration.left must be one of {list(LEFT)} (the readings of "
                            f"Fig. 8's 'towards the left'), got {c.left!r}")
    for key in ("top", "copies", "refine_readings"):
        if c[key] < 1:
            raise C.ConfigError(f"calibration.{key} must be >= 1, got {c[key]}")
    if c.refine_rounds < 0:
        raise C.ConfigError(f"calibration.refine_rounds must be >= 0, got {c.refine_rounds}")
    for key in ("jitter", "tolerance"):
        if not (math.isfinite(c[key]) and c[key] >= 0):
            raise C.ConfigError(f"calibration.{key} must be a finite number >= 0, "
                                f"got {c[key]}")
    try:
        check_seed("calibration.seed", c.seed)
    except SwarmJaxError as e:
        raise C.ConfigError(str(e)) from None


def run(cfg: DictConfig, out_dir: Path) -> dict:
    from swarm_jax.cli.sweep import set_cpu_devices, use_compilation_cache
    from swarm_jax.sweep import study_lock

    check_calibration(cfg.calibration)
    execution = C.execution(cfg)  # validated before JAX starts its devices
    set_cpu_devices(cfg.execution.cpu_devices)
    use_compilation_cache(cfg.execution.compilation_cache)
    with study_lock(out_dir, log=log.info):  # one writer, till the last figure
        return _calibrate(cfg, out_dir, execution)


def _calibrate(cfg: DictConfig, out_dir: Path, execution) -> dict:
    from swarm_jax import calibration as K
    from swarm_jax.cli.sweep import record_run
    from swarm_jax.cli.terminal import stage as stage_of
    from swarm_jax.results import RESULTS
    from swarm_jax.sweep import collect, parquet_bytes, run_study

    c = cfg.calibration
    study = C.study(cfg)
    log.info("swarm-calibrate: the calibration study, then up to %d refinement(s) round the "
             "best, %sthe winner's Figs. 6-8 (about 7 min on a 2-core CPU; each stage is "
             "resumable)", c.refine_rounds,
             f"the winner's robustness ({c.copies} perturbed starts), " if c.robustness else "")
    with stage_of(log.info, "the calibration study"):
        manifest = run_study(study, out_dir, execution, log=log.info,
                             on_accept=lambda m: record_run(cfg, out_dir, m))
    if not manifest["complete"]:
        log.warning("incomplete: run the same command again to compute the missing chunks")
        return manifest
    df = collect(out_dir)
    files.write_sealed(out_dir / RESULTS, parquet_bytes(df))
    left = str(c.left)
    ranked = K.deduplicate(K.rank(df, left))
    files.write_table(ranked, out_dir / "calibration.csv")
    table = K.markdown(ranked, c.top, left)
    files.write_text(out_dir / "calibration.md", table + "\n")
    print(f"\ncoarse grid: {len(ranked)} combinations, "
          f"{int((ranked['failed'] == 0).sum())} meet every criterion")
    print(table)
    coarse, current = ranked, study
    for stage in range(1, c.refine_rounds + 1):
        # the best rows lie on a grid: look between its points, and past its ends while the
        # best lies on one, for the readings that are as good as the best
        edge = K.on_edge(current, ranked.iloc[0])
        if stage > 1 and not edge:
            break
        current = K.refine_study(current, ranked, float(c.tolerance), int(c.refine_readings),
                                 stage=stage)
        log.info("refinement %d (best on the edge of %s): %d readings on %s", stage,
                 edge or "no axis", len(current.readings),
                 {a.name: list(a.values) for a in current.space.axes})
        sub = out_dir / f"refine{stage}"
        with stage_of(log.info, f"refinement {stage}"):
            manifest = run_study(current, sub, execution, log=log.info)
        if not manifest["complete"]:
            log.warning("incomplete: run the same command again to compute the missing chunks")
            return manifest
        df = collect(sub)
        ranked = K.deduplicate(K.rank(df, left))
        files.write_table(ranked, out_dir / f"refine{stage}.csv")
        table = K.markdown(ranked, c.top, left)
        files.write_text(out_dir / f"refine{stage}.md", table + "\n")
        print(f"\nrefinement {stage}: {len(ranked)} combinations")
        print(table)
    near = K.contenders(ranked, float(c.tolerance))
    files.write_table(near, out_dir / "contenders.csv")
    best = near.iloc[0]
    model = K.model_of(best)
    params = K.params_of(best, study.base)
    files.write_text(out_dir / "winner.yaml", _yaml_presets(best, model))
    summary = {"combinations": len(coarse), "left": left, "criteria": dict(K.criteria(left)),
               "meeting_every_criterion": int((coarse["failed"] == 0).sum()),
               "tolerance": float(c.tolerance),
               "contenders": len(near),
               "winner": K.describe(best),
               "winner_row": json.loads(best.to_json()),
               "unmatched": K.unmatched(best, params, left),
               "readings_of_left": _readings_of_left(df, float(c.tolerance), out_dir,
                                                     int(c.top), left)}
    print(f"\nwinner (of {len(near)} within {c.tolerance:g} of the best score, the one "
          f"departing least from the text; 'left' read as {left!r}): {summary['winner']}")
    for line in summary["unmatched"]:
        print(f"  {line}")
    for name, r in summary["readings_of_left"].items():
        print(f"  'left' read as {name!r}: {r['meeting_every_criterion']} combinations meet "
              f"every criterion; winner {r['winner']} (score {r['score']:.3g})")
    if c.robustness:
        with stage_of(log.info, f"robustness of the winner (other steps, RK4, float64, "
                                f"{c.copies} perturbed starts)"):
            rob = K.robustness(model, params, n_steps=study.sim.n_steps,
                               jitter=float(c.jitter), copies=int(c.copies), seed=int(c.seed))
        files.write_table(rob, out_dir / "robustness.csv")
        files.write_text(out_dir / "robustness.md",
                         rob.to_markdown(index=False, floatfmt=".4g") + "\n")
        summary["robustness"] = json.loads(rob.to_json(orient="records"))
        print("\nrobustness of the winner:")
        print(rob.to_markdown(index=False, floatfmt=".4g"))
    with stage_of(log.info, "the winner's Figs. 6-8"):
        summary["figures"] = figures(model, params, out_dir, study.sim.n_steps)
    files.write_text(out_dir / "summary.json", json.dumps(summary, indent=2, default=str) + "\n")
    print(f"\noutputs in {out_dir}")
    return summary


@hydra_app("swarm_calibrate", prog="swarm-calibrate")
def main(cfg: DictConfig) -> None:
    run(cfg, Path(HydraConfig.get().runtime.output_dir))


#: The ``swarm-calibrate`` console script: ``main``, then the process ends (cli.end_process).
script = command(main)

if __name__ == "__main__":
    script()
