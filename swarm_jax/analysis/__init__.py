"""Analysis behind the notebooks, one module per idea, on top of the tables of
:mod:`swarm_jax.results` (``load``, ``summarize``, ``best_points``) and the pictures of
:mod:`swarm_jax.plots` (``plot_metric_map``, ``plot_trajectory``, ``plot_distances``):

* :mod:`swarm_jax.analysis.sweeps`: a sweep's table read: :func:`marginal_effects` (with the
  spread across scenarios), :func:`pareto_front`, :func:`best_table`, :func:`plot_maps`,
  :func:`load_results`, :func:`run_grid` (a tiny in-process grid in the results-table format);
* :mod:`swarm_jax.analysis.sensitivity_map`: :func:`elasticities` of the frame
  :func:`swarm_jax.sensitivity.sensitivities` returns, and :func:`plot_sensitivity_map`;
* :mod:`swarm_jax.analysis.field_maps`: the force fields of Figs. 3-5 on a grid
  (:func:`attractive_field`, :func:`repulsive_field`, :func:`rotational_field`,
  :func:`link_field`, :func:`link_amplitude`) and the figures :func:`plot_fig3`,
  :func:`plot_fig4`, :func:`plot_fig5`;
* :mod:`swarm_jax.analysis.paper_cases`: the paper's runs (Figs. 6-8) under several readings:
  :func:`paper_runs`, :func:`metrics_table`, :func:`compare_to_paper`, :func:`plot_paper_case`;
* :mod:`swarm_jax.analysis.wall_formation`: a stored run's link graph sample by sample, its
  breaks and the way round the paper's wall: :func:`formation_diagnosis`,
  :func:`formation_report`, :func:`plot_formation`, :func:`link_graph`, :data:`WALL_ARMS`;
* :mod:`swarm_jax.analysis.labels`: the symbol, equation and unit of each gain on an axis, the
  metric labels, the Table I values.

Every public name of these modules is re-exported here, for the notebooks'
``from swarm_jax import analysis as A; A.plot_fig3()``.

Units: lengths in the paper's length unit, time in s; the fields are accelerations
(``u_i`` of eq. 1, force per unit mass), in length unit / s^2.
"""

from swarm_jax.analysis.field_maps import (
    FORCE_UNIT,
    LINK_KD_READINGS,
    attractive_field,
    balance_point,
    link_amplitude,
    link_equilibria,
    link_field,
    plot_field,
    plot_fig3,
    plot_fig4,
    plot_fig5,
    repulsive_field,
    rotational_field,
    square_grid,
)
from swarm_jax.analysis.labels import (
    EQUATIONS,
    METRIC_LABELS,
    SYMBOLS,
    TABLE_I,
    UNITS,
    axis_label,
)
from swarm_jax.analysis.paper_cases import (
    PAPER_CASE_TITLES,
    PAPER_REPORTED,
    TABLE_METRICS,
    PaperRun,
    compare_to_paper,
    metrics_table,
    paper_runs,
    plot_paper_case,
)
from swarm_jax.analysis.sensitivity_map import elasticities, plot_sensitivity_map
from swarm_jax.analysis.sweeps import (
    best_table,
    load_results,
    marginal_effects,
    pareto_front,
    plot_map,
    plot_maps,
    plot_marginal_effects,
    plot_pareto,
    run_grid,
)
from swarm_jax.analysis.wall_formation import (
    WALL_ARMS,
    formation_diagnosis,
    formation_report,
    link_graph,
    plot_formation,
)
from swarm_jax.plots import plt as plt  # the notebooks' A.plt: pyplot on the Agg backend

# The modules first: pdoc lists as submodules of a package only the names in its __all__.
__all__ = [
    "field_maps", "labels", "paper_cases", "sensitivity_map", "sweeps", "wall_formation",
    "FORCE_UNIT", "LINK_KD_READINGS", "attractive_field", "balance_point", "link_amplitude",
    "link_equilibria", "link_field", "plot_field", "plot_fig3", "plot_fig4", "plot_fig5",
    "repulsive_field", "rotational_field", "square_grid",
    "EQUATIONS", "METRIC_LABELS", "SYMBOLS", "TABLE_I", "UNITS", "axis_label",
    "PAPER_CASE_TITLES", "PAPER_REPORTED", "TABLE_METRICS", "PaperRun", "compare_to_paper",
    "metrics_table", "paper_runs", "plot_paper_case",
    "elasticities", "plot_sensitivity_map",
    "best_table", "load_results", "marginal_effects", "pareto_front", "plot_map", "plot_maps",
    "plot_marginal_effects", "plot_pareto", "run_grid",
    "WALL_ARMS", "formation_diagnosis", "formation_report", "link_graph", "plot_formation",
]
