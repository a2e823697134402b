# An evolution strategy of the evosax library (the `search` extra) through its ask/tell
# interface: CMA_ES, Sep_CMA_ES, SNES, xNES, MA_ES, CR_FM_NES or SimpleES.
name: evosax
algorithm: CMA_ES
population: 32
sigma: 0.25
seed: 0
