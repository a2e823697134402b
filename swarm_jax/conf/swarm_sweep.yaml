# swarm-sweep: a study of the sweep/ group (picked with sweep=NAME) over gains x scenarios x
# readings.
defaults:
  - sweep_schema
  - model: paper_calibrated
  - gains: paper
  - limits: paper          # actuator limits: paper (calibrated) | none
  - _self_
  - sweep: default
  - override hydra/help: swarm_jax
  - override hydra/job_logging: swarm_jax   # no third-party INFO on the terminal

sim:
  dt: 0.05
  n_steps: 12000       # 600 s (limited robots are slower than unlimited ones)
  integrator: semi_implicit_euler
  metric_every: 10
  record_every: 0      # sweeps keep metrics only
  dtype: float32

execution:
  chunk_size: 2048     # the most variants per compiled call: a reading's variants run in as few
                       # chunks as that allows, of equal size (changes no result)
  # the host CPU is split into this many JAX devices and each chunk is sharded over them:
  # by default one per core this process may use (${swarm_jax.cores:}); 0: JAX's own count
  # (one device). Only the CPU backend reads it; on a GPU the chunk is sharded over the GPUs.
  # No result depends on it.
  cpu_devices: ${swarm_jax.cores:}
  progress: true
  # JAX's persistent compilation cache ("" or null: off); shards and reruns of a study reuse
  # its compiled program (compiling is 2-3 s of a default study's 10 s on this CPU)
  compilation_cache: ${oc.env:SWARM_JAX_COMPILATION_CACHE,'~/.cache/swarm_jax/xla'}

shard:
  index: 0
  count: 1

hydra:
  run:
    dir: outputs/sweep/${sweep.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/sweep/${sweep.name}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: job${hydra.job.num}_shard${shard.index}of${shard.count}
  job:
    chdir: false
  # no .hydra/ from Hydra: it would be written before the app can refuse the directory (another
  # study, another writer) and overwrite that study's; swarm-sweep writes .hydra/config.yaml and
  # .hydra/overrides.yaml itself once the directory is accepted
  output_subdir: null
  help:
    app_name: swarm-sweep
    header: |-
      swarm-sweep: run a study (sweep=NAME: parameter points x scenarios x readings of the
      model) in chunks of one compiled program, resumable, and write results.parquet (one row
      per variant), summary.json and heatmap.png into the run directory.

        swarm-sweep                                 # the default study, about 30 s on 2 cores
        swarm-sweep sweep=ci_smoke hydra.run.dir=out/smoke   # what CI runs
        swarm-sweep --multirun hydra/launcher=submitit_slurm sweep=c1_c2_escape \
            shard.count=8 'shard.index=range(8)'    # one job per shard

      Rerun the same command into the same hydra.run.dir to compute only the missing chunks;
      swarm-sweep-merge DIR combines the shards of a multirun. execution.cpu_devices defaults to
      the number of CPU cores (CPU backend only); no result depends on it nor on chunk_size.
