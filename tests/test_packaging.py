"""What an installed package must hold and how its commands present themselves: every YAML in
the wheel, ``--version`` and ``--help`` of every CLI, the documented Optuna command, the
``execution.cpu_devices`` default and a warning-free API reference.

The console scripts are the installed ones next to this interpreter (``pip install -e .``);
they run from a directory outside the checkout. ``.ci/wheel_smoke.py`` installs the wheel
itself, non-editable, into a fresh virtual environment and runs the CLIs from there (CI).
"""

import importlib.util
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import zipfile
from importlib import metadata
from pathlib import Path

import pytest
import yaml

import swarm_jax
from swarm_jax import config as C

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
HYDRA_APPS = {"swarm-sim": "sim", "swarm-sweep": "swarm_sweep", "swarm-search": "swarm_search"}
CLIS = [*HYDRA_APPS, "swarm-sweep-merge", "swarm-report", "swarm-replay"]


def _command(prog, *args):
    exe = BIN / prog if (BIN / prog).exists() else shutil.which(prog)
    assert exe, f"no {prog} next to {sys.executable} nor on PATH: pip install -e ."
    return [str(exe), *args]


def _env():
    return {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}


def _cli(prog, *args, cwd, timeout=300):
    return subprocess.run(_command(prog, *args), capture_output=True, text=True,
                          timeout=timeout, cwd=cwd, env=_env())


def _load(name: str, path: Path):
    """A script of the repository (not a package) as a module."""
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _source_tree(dst: Path) -> Path:
    """What a clean clone builds: CI's own copy of the checkout (``.ci/wheel_smoke.py``)."""
    return _load("wheel_smoke", ROOT / ".ci" / "wheel_smoke.py").source_tree(dst)


HELP_CASES = [
    ("swarm-sim", [], "sim", "swarm-sim: simulate one scenario"),
    ("swarm-sim", ["--config-name=search_trial"], "search_trial", "swarm-sim in trial mode"),
    ("swarm-sweep", [], "swarm_sweep", "swarm-sweep: run a study"),
    ("swarm-search", [], "swarm_search", "swarm-search: tune gains"),
    ("swarm-calibrate", [], "swarm_calibrate", "swarm-calibrate: which reading"),
    ("swarm-sweep", ["sweep=interpretations"], "swarm_sweep", "swarm-sweep: run a study"),
]
ARGPARSE_APPS = ["swarm-sweep-merge", "swarm-report", "swarm-replay"]
#: Every short command of this module (``--version``, ``--help``, ``--info``): argv.
SHORT = sorted({*((p, "--version") for p in CLIS),
                *((p, *a, "--help") for p, a, *_ in HELP_CASES),
                ("swarm-sim", "scenario=paper_wall", "--help"),
                *((p, "--help") for p in ARGPARSE_APPS),
                ("swarm-sim", "--info", "searchpath")})


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    """``argv -> CompletedProcess`` of the installed console scripts on :data:`SHORT`, all
    started at once (each is a Python start of 2-3 s), each in its own empty directory outside
    the checkout."""
    root = tmp_path_factory.mktemp("short")
    procs = {}
    for i, argv in enumerate(SHORT):
        (root / str(i)).mkdir()
        procs[argv] = subprocess.Popen(_command(*argv), stdout=subprocess.PIPE,
                                       stderr=subprocess.PIPE, text=True, cwd=root / str(i),
                                       env=_env())
    done = {}
    for argv, p in procs.items():
        try:
            out, err = p.communicate(timeout=300)
        except subprocess.TimeoutExpired:
            p.kill()
            raise
        done[argv] = subprocess.CompletedProcess(list(argv), p.returncode, out, err)
    return done


def test_configs_live_in_the_package_with_no_link():
    assert C.CONFIG_DIR == Path(swarm_jax.__file__).parent / "conf"
    assert C.CONFIG_PATH == "pkg://swarm_jax.conf"
    assert not (ROOT / "configs").exists() and not (ROOT / "sweeps").exists()
    links = [p for p in C.CONFIG_DIR.rglob("*") if p.is_symlink()]
    assert not links, f"symbolic links do not survive a wheel: {links}"
    for app in HYDRA_APPS.values():
        assert (C.CONFIG_DIR / f"{app}.yaml").is_file()
    assert {p.stem for p in (C.CONFIG_DIR / "sweep").glob("*.yaml")} >= {"default", "ci_smoke"}


def test_wheel_holds_every_config_the_license_and_the_entry_points(tmp_path):
    src = _source_tree(tmp_path / "src")
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                        "--quiet", str(src), "-w", str(tmp_path / "dist")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    wheel, = (tmp_path / "dist").glob("swarm_jax-*.whl")
    assert wheel.name.startswith(f"swarm_jax-{swarm_jax.__version__}-")
    names = set(zipfile.ZipFile(wheel).namelist())
    yamls = {str(p.relative_to(src)) for p in (src / "swarm_jax" / "conf").rglob("*.yaml")}
    assert len(yamls) > 20
    assert not yamls - names, f"missing from the wheel: {sorted(yamls - names)}"
    assert {n.split("/")[0] for n in names} == {"swarm_jax",
                                               f"swarm_jax-{swarm_jax.__version__}.dist-info"}
    dist = f"swarm_jax-{swarm_jax.__version__}.dist-info"
    assert f"{dist}/licenses/LICENSE" in names
    with zipfile.ZipFile(wheel) as z:
        meta = z.read(f"{dist}/METADATA").decode()
        entry = z.read(f"{dist}/entry_points.txt").decode()
    assert "License-Expression: MIT" in meta
    assert f"Version: {swarm_jax.__version__}" in meta
    for prog in CLIS:
        assert f"{prog} = swarm_jax.cli." in entry


def test_installed_version_is_the_package_version():
    assert metadata.version("swarm_jax") == swarm_jax.__version__


@pytest.mark.parametrize("prog", CLIS)
def test_every_cli_prints_the_package_version(prog, short):
    r = short[prog, "--version"]
    assert r.returncode == 0, r.stderr
    first, second = r.stdout.splitlines()
    assert first == f"{prog} (swarm_jax) {swarm_jax.__version__}"
    assert f"jax {metadata.version('jax')}" in second and "hydra-core" in second
    assert "Hydra 1." not in r.stdout  # not Hydra's own --version


def _defaults_groups(config_name: str) -> set[str]:
    """The groups an app config's defaults list picks (Hydra's overrides left out)."""
    defaults = yaml.safe_load((C.CONFIG_DIR / f"{config_name}.yaml").read_text())["defaults"]
    return {k for d in defaults if isinstance(d, dict) for k in d if not k.startswith("override")}


def _fits_a_screen(text: str) -> None:
    """A ``--help`` page under 60 lines of at most 100 characters."""
    lines = text.splitlines()
    assert len(lines) < 60, f"{len(lines)} lines"
    assert max(map(len, lines)) <= 100, max(lines, key=len)


def _help_groups(text: str) -> dict[str, str]:
    """``group -> current choice`` of the group section of a ``--help`` page."""
    section = text.split("== Config groups", 1)[1].split("\n== Config:", 1)[0]
    return dict(re.findall(r"^  (\w+)\s+= (\S+)", section, re.M))


@pytest.mark.parametrize("prog, args, config_name, first_line", HELP_CASES)
def test_help_says_what_the_app_does_and_lists_only_its_groups(prog, args, config_name,
                                                                first_line, short):
    r = short[(prog, *args, "--help")]
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(first_line)
    _fits_a_screen(r.stdout)
    groups = _help_groups(r.stdout)
    assert set(groups) == _defaults_groups(config_name)
    assert "schema" not in r.stdout.split("== Config:")[0]  # no internal entry as an option
    assert "is powered by Hydra" not in r.stdout and "--version" in r.stdout


def test_help_shows_the_current_choice_and_the_options(short):
    r = short["swarm-sim", "scenario=paper_wall", "--help"]
    assert r.returncode == 0, r.stderr
    assert _help_groups(r.stdout) == {"gains": "paper", "model": "paper_calibrated",
                                      "limits": "paper", "scenario": "paper_wall"}
    line = next(x for x in r.stdout.splitlines() if x.startswith("  model "))
    assert line.endswith("options: escape_unlimited, paper_calibrated, paper_literal")
    line = next(x for x in r.stdout.splitlines() if x.startswith("  limits "))
    assert line.endswith("options: none, paper")
    # swarm-sim does not offer the studies: sweep=NAME belongs to swarm-sweep
    assert "ci_smoke" not in r.stdout
    r = short["swarm-sweep", "--help"]
    assert "ci_smoke" in r.stdout.split("== Config:")[0]


@pytest.mark.parametrize("prog", ARGPARSE_APPS)
def test_argparse_help(prog, short):
    r = short[prog, "--help"]
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"usage: {prog} ") and "--version" in r.stdout
    _fits_a_screen(r.stdout)
    assert "``" not in r.stdout


def test_apps_find_the_packaged_configs(short):
    r = short["swarm-sim", "--info", "searchpath"]
    assert r.returncode == 0, r.stderr
    assert re.search(r"\|\s*main\s*\|\s*pkg://swarm_jax\.conf\s*\|", r.stdout), r.stdout


def test_cpu_devices_default_to_the_core_count():
    cfg = C.compose("swarm_sweep", "sweep=ci_smoke")
    explicit = C.compose("swarm_sweep", "execution.cpu_devices=3")
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    assert cfg.execution.cpu_devices == cores == C.cores()
    assert explicit.execution.cpu_devices == 3


def _commented_command(text: str, start: str) -> list[str]:
    """The shell command starting with ``start`` in ``text`` (a YAML comment or an indented
    Markdown block), its continuation lines joined, as argv."""
    lines = [re.sub(r"^\s*#?\s*", "", x) for x in text.splitlines()]
    i = next(i for i, x in enumerate(lines) if x.startswith(start))
    parts = [lines[i]]
    while parts[-1].endswith("\\"):
        i += 1
        parts[-1] = parts[-1][:-1]
        parts.append(lines[i])
    return shlex.split(" ".join(parts))


def test_documented_optuna_command_runs(tmp_path):
    """The Optuna sweeper command of ``search_trial.yaml`` (the same as ``docs/search.md``'s),
    with 2 trials on a tiny study: it runs and Optuna reports the best of the trials."""
    if importlib.util.find_spec("hydra_plugins.hydra_optuna_sweeper") is None:
        pytest.skip("the Optuna sweeper is the `search` extra: pip install -e '.[search]'")
    start = "swarm-sim --config-name=search_trial --multirun hydra/sweeper=optuna"
    cmd = _commented_command((C.CONFIG_DIR / "search_trial.yaml").read_text(), start)
    assert cmd == _commented_command((ROOT / "docs" / "search.md").read_text(), start)
    assert "hydra.sweeper.n_trials=128" in cmd
    cmd = [("hydra.sweeper.n_trials=2" if a.startswith("hydra.sweeper.n_trials=") else a)
           for a in cmd]
    out = tmp_path / "optuna"
    tiny = ["sim.n_steps=100", "train=[{name: tr, family: u_trap, count: 2, seed: 11}]",
            f"hydra.sweep.dir={out}"]
    r = _cli(cmd[0], *cmd[1:], *tiny, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    best = yaml.safe_load((out / "optimization_results.yaml").read_text())
    values = [json.loads((out / str(i) / "trial.json").read_text())["value"] for i in range(2)]
    assert best["best_value"] == pytest.approx(min(values))
    assert -0.95 <= best["best_params"]["gains.c1"] <= 3.8
    assert 0.05 <= best["best_params"]["gains.c2"] <= 4.8


def test_api_reference_builds_without_warnings(tmp_path):
    """From the repository root, with the package imported from elsewhere (as from a
    non-editable install): pdoc must not take the checkout's swarm_jax/ for the module."""
    site = tmp_path / "site"
    shutil.copytree(ROOT / "swarm_jax", site / "swarm_jax",
                    ignore=shutil.ignore_patterns("__pycache__"))
    out = tmp_path / "api"
    env = {**os.environ, "PYTHONPATH": str(site)}
    r = subprocess.run([sys.executable, str(ROOT / "docs" / "build_api.py"), str(out)],
                       capture_output=True, text=True, timeout=600, cwd=ROOT, env=env)
    assert r.returncode == 0, r.stderr[-5000:]
    assert not r.stderr.strip()
    for name in ("swarm_jax", "swarm_jax.rollout", "swarm_jax.sweep", "swarm_jax.cli.sim",
                 "swarm_jax.search.strategies", "swarm_jax.config"):
        page = out / (name.replace(".", "/") + ".html")
        assert page.stat().st_size > 5000, name
    top = (out / "swarm_jax.html").read_text()  # the reference browses from the top
    for mod in ("rollout", "params", "sweep", "results", "config", "cli", "search"):
        assert f'href="swarm_jax/{mod}.html"' in top, mod


def test_api_check_flags_unconverted_markup(tmp_path):
    build_api = _load("build_api", ROOT / "docs" / "build_api.py")
    (tmp_path / "m.html").write_text('<div class="docstring"><p>see :func:`run` and '
                                     "``x`` here</p><pre>``kept``</pre></div>")
    found = build_api.leftovers(tmp_path)
    assert len(found) == 3 and all(f.startswith("m.html: ") for f in found)  # ``, ``, :func:
