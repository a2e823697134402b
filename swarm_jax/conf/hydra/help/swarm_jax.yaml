# The --help page of every swarm-* Hydra app. Each app config sets hydra.help.app_name and
# hydra.help.header; the group list is derived from the app's defaults list
# (hydra.runtime.choices), so a group added to an app shows up here by itself; the config
# part is swarm_jax.cli.help.config_help (a scenario's fields: only those its family reads).
app_name: ${hydra.job.name}
header: ${hydra.help.app_name}
footer: ""
template: |-
  ${hydra.help.header}

  == Config groups: group=option (current choice, then every option) ==
  ${swarm_jax.group_help:${hydra.runtime.choices}}

  == Config: override any value with key=value; a family's fields: swarm-sim scenario=NAME --help ==
  ${swarm_jax.config_help:}

  == Flags ==
    --version         the swarm_jax version (and JAX's, Hydra's, Python's), then exit
    --cfg job         the composed config as YAML, then exit (-p KEY: one part; --resolve)
    --multirun, -m    one job per combination of comma-separated values (key=a,b)
    --hydra-help      Hydra's own options (https://hydra.cc): launchers, sweepers, logging
