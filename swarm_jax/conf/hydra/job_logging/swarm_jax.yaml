# The job logging of every swarm-* Hydra app: on the terminal, swarm_jax's own messages as
# plain lines and warnings from anything (warning: ...); third-party INFO lines (matplotlib's
# animation writer, JAX's backend probing, absl) stay off it. The run directory's <app>.log
# keeps the same records with times and logger names.
version: 1
formatters:
  console:
    (): swarm_jax.cli.terminal.ConsoleFormatter
  file:
    format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
handlers:
  console:
    class: logging.StreamHandler
    formatter: console
    stream: ext://sys.stdout
  file:
    class: logging.FileHandler
    formatter: file
    filename: ${hydra.runtime.output_dir}/${hydra.job.name}.log
root:
  level: WARNING
  handlers: [console, file]
loggers:
  swarm_jax:
    level: INFO
disable_existing_loggers: false
