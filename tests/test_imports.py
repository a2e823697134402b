"""Which module may import which: the tables (``swarm_jax.results``) and the figures
(``swarm_jax.plots``) import neither each other; ``swarm_jax.outputs`` joins them. Read from
the source with ``ast``, so that an import inside a function counts too."""

import ast
from pathlib import Path

import pytest

import swarm_jax

PACKAGE = Path(swarm_jax.__file__).parent


def imported(module: str) -> set[str]:
    """Every module that ``module``'s source imports (at the top or in a function), as a
    dotted name; ``from swarm_jax import plots`` counts as ``swarm_jax.plots``."""
    path = PACKAGE.joinpath(*module.split(".")[1:]).with_suffix(".py")
    package = module.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the package of the module, level - 1 up
                parent = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(parent + ([base] if base else []))
            out.add(base)
            out |= {f"{base}.{a.name}" for a in node.names}
    return out


def test_imported_sees_every_form_of_import():
    names = imported("swarm_jax.outputs")
    assert {"swarm_jax.plots", "swarm_jax.results", "swarm_jax.sweep.RESULTS"} <= names
    # the CLI imports write_outputs inside a function
    assert "swarm_jax.outputs.write_outputs" in imported("swarm_jax.cli.sweep")


@pytest.mark.parametrize(("module", "other"), [("swarm_jax.plots", "swarm_jax.results"),
                                               ("swarm_jax.results", "swarm_jax.plots")])
def test_tables_and_figures_do_not_import_each_other(module, other):
    found = sorted(n for n in imported(module) if n == other or n.startswith(other + "."))
    assert found == [], f"{module} imports {found}"


def test_swarm_sim_imports_neither_pandas_nor_matplotlib_before_it_runs():
    """``swarm-sim`` (its module, what ``--version`` imports) imports no table library and no
    figure library: pandas is imported where a table is made, Matplotlib where a figure is
    drawn (while the run computes: swarm_jax.cli.sim.preload). Each took 0.2-0.4 s of every
    start."""
    import subprocess
    import sys

    code = ("import sys, swarm_jax.cli.sim; "
            "print(sorted(m for m in ('pandas', 'matplotlib', 'xarray') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]", out
