"""``swarm-sweep``: run a study (``sweep=NAME``: ``swarm_jax/conf/sweep/NAME.yaml``) and leave
its table, summary and heatmap.

    swarm-sweep                                   # the default study, about 15 s on a 2-core CPU
    swarm-sweep sweep=c1_c2_escape execution.chunk_size=4096
    swarm-sweep --multirun hydra/launcher=submitit_slurm sweep=c1_c2_escape \\
        shard.count=8 'shard.index=range(8)'      # one job per shard; then swarm-sweep-merge DIR

Re-running the same command into the same directory (``hydra.run.dir=...``) computes only the
chunks a crash left missing. One writer at a time: a second ``swarm-sweep`` into a directory
being written is refused, and a refused run writes nothing there (Hydra's ``.hydra/`` is off;
this app writes ``.hydra/config.yaml`` and ``.hydra/overrides.yaml`` once the directory is
accepted, and records the overrides of every run in ``manifest.json``).
"""

from __future__ import annotations

import os
from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from swarm_jax import config as C
from swarm_jax.cli import command, hydra_app, log

C.register_sweep_configs()


def set_cpu_devices(n: int) -> None:
    """Split the host CPU into ``n`` JAX devices. Must run before JAX starts its backends."""
    if n <= 0:
        return
    import jax

    flag = f"--xla_force_host_platform_device_count={n}"
    flags = [f for f in os.environ.get("XLA_FLAGS", "").split()
             if not f.startswith("--xla_force_host_platform_device_count")]
    os.environ["XLA_FLAGS"] = " ".join([*flags, flag])
    if jax.default_backend() == "cpu" and len(jax.local_devices()) != n:
        log.warning("execution.cpu_devices=%d not applied: JAX had already started with %d "
                    "device(s)", n, len(jax.local_devices()))


def use_compilation_cache(path: str | None) -> None:
    """JAX's persistent compilation cache in ``path`` (``execution.compilation_cache``; "" or
    None: off), whatever ``SWARM_JAX_COMPILATION_CACHE`` says
    (:func:`swarm_jax.compilation_cache.use`)."""
    from swarm_jax import compilation_cache

    compilation_cache.use(path)


def record_run(cfg: DictConfig, out_dir: Path, manifest: dict) -> None:
    """Once ``out_dir`` is accepted: the resolved config and the overrides of this run, in
    ``.hydra/`` (as Hydra would have written them) and in the manifest's record of the run."""
    from swarm_jax.sweep import atomic_write_bytes

    overrides = list(HydraConfig.get().overrides.task) if HydraConfig.initialized() else []
    manifest["runs"][-1]["overrides"] = overrides
    hydra_dir = out_dir / ".hydra"
    hydra_dir.mkdir(exist_ok=True)
    atomic_write_bytes(hydra_dir / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True).encode())
    atomic_write_bytes(hydra_dir / "overrides.yaml",
                       OmegaConf.to_yaml(OmegaConf.create(overrides)).encode())


def building(timing: dict) -> str:
    """``compile 5.1 s (1 program)``, or ``loading 0.9 s (1 program read from the compilation
    cache)``, or both counted, for a run's ``timing`` record of the manifest
    (:meth:`swarm_jax.compiling.CompileClock.building`): the seconds the study waited for its
    programs, and, when it built some while others compiled or ran, the seconds they took
    (``compile 40.2 s (13 programs), 79.5 s of building, up to 2 at once``)."""
    from swarm_jax.compiling import CompileClock

    clock = CompileClock(seconds=timing["compile_seconds"], programs=timing.get("programs", 0),
                         cached=timing.get("programs_from_compilation_cache", 0))
    text = clock.building(noun=True)
    built = timing.get("build_seconds")
    if built is not None and built > timing["compile_seconds"] + 0.05:
        # programs built in threads while others compiled or ran (swarm_jax.sweep.building):
        # the study waited the first figure, the programs took the second
        text += (f", {built:.1f} s of building, up to {timing.get('compiles_at_once')} at "
                 "once")
    return text


def run(cfg: DictConfig, out_dir: Path) -> dict:
    from swarm_jax import results as R
    from swarm_jax.sweep import collect, run_study, study_lock

    execution = C.execution(cfg)  # validated before JAX starts its devices
    set_cpu_devices(cfg.execution.cpu_devices)
    use_compilation_cache(cfg.execution.compilation_cache)
    # the lock first: a second writer is refused before any scenario is built; it is held
    # until the outputs are written
    with study_lock(out_dir, log=log.info):
        study = C.study(cfg)
        manifest = run_study(study, out_dir, execution, log=log.info,
                             on_accept=lambda m: record_run(cfg, out_dir, m))
        t = manifest["timing"][-1]
        if t["variants"]:
            log.info("%s, run %.1f s, %.3g swarm-steps/s, %.1f%% of wall time outside the "
                     "compiled rollouts", building(t), t["run_seconds"],
                     t["swarm_steps_per_second"] or 0, 100 * (t["outside_compiled_share"] or 0))
        if not manifest["complete"]:
            log.warning("incomplete: run the same command again to compute the missing chunks")
            return manifest
        if cfg.shard.count > 1:
            log.info("shard %d/%d complete; combine the shards with: swarm-sweep-merge %s",
                     cfg.shard.index + 1, cfg.shard.count, out_dir.parent)
            return manifest
        from swarm_jax.outputs import write_outputs  # matplotlib: only for a complete study

        df = collect(out_dir)
        title = f"{study.name}: {cfg.sweep.description}".strip(": ")
        write_outputs(out_dir, df, title=title)
    summary = R.summarize(df)
    print(f"\n{study.name}: {len(df)} variants, {len(summary)} parameter points x readings, "
          f"{manifest['n_scenarios']} scenarios")
    print("best points (escape rate = reached with no collision, over the scenarios):")
    print(R.format_best(summary))
    print(f"\nresults: {out_dir / R.RESULTS}\nsummary: {out_dir / 'summary.json'}\n"
          f"heatmap: {out_dir / 'heatmap.png'}")
    return manifest


@hydra_app("swarm_sweep", prog="swarm-sweep")
def main(cfg: DictConfig) -> None:
    run(cfg, Path(HydraConfig.get().runtime.output_dir))


#: The ``swarm-sweep`` console script: ``main``, then the process ends (cli.end_process).
script = command(main)

if __name__ == "__main__":
    script()
