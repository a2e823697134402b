"""Wheel smoke check: build the wheel as a user does, install it (not editable) into a fresh
virtual environment, and run every CLI from a directory outside the checkout.

    python .ci/wheel_smoke.py [--keep]

Asserts exit statuses and outputs; exits 1 naming the first failed check (with the command's
output). Uses only the standard library, so any Python >= 3.10 with pip and venv runs it. The
dependencies come from the package index (pip's cache makes a second run fast).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HYDRA_APPS = ("swarm-sim", "swarm-sweep", "swarm-search", "swarm-calibrate")
CLIS = (*HYDRA_APPS, "swarm-sweep-merge", "swarm-report", "swarm-replay")


class Failed(Exception):
    pass


def run(cmd: list[str], *, cwd: Path, env: dict | None = None, expect: int = 0,
        timeout: int = 600) -> subprocess.CompletedProcess:
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    print(f"  [{time.perf_counter() - t0:5.1f} s] {' '.join(cmd)}", flush=True)
    if r.returncode != expect:
        raise Failed(f"{' '.join(cmd)} exited {r.returncode}, expected {expect}\n"
                     f"--- stdout\n{r.stdout[-4000:]}\n--- stderr\n{r.stderr[-4000:]}")
    return r


def check(ok: bool, what: str, r: subprocess.CompletedProcess | None = None) -> None:
    if not ok:
        if r is not None:
            what += f"\n--- stdout\n{r.stdout[-4000:]}\n--- stderr\n{r.stderr[-4000:]}"
        raise Failed(what)


def source_tree(dst: Path) -> Path:
    """The checkout's files (tracked and untracked, less the ignored): what a clean clone
    builds, without a stale build/ directory that would leak into the wheel."""
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.split("\0")
    for f in filter(None, files):
        if (ROOT / f).is_file():
            (dst / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, dst / f)
    return dst


def version_of(src: Path) -> str:
    m = re.search(r'^__version__ = "([^"]+)"', (src / "swarm_jax" / "__init__.py").read_text(),
                  re.M)
    check(m is not None, "no __version__ in swarm_jax/__init__.py")
    return m.group(1)


def smoke(work: Path) -> None:
    print("wheel smoke check in", work, flush=True)
    src = source_tree(work / "src")
    version = version_of(src)

    # 1. the wheel, built the way a user builds it (isolated build environment)
    run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", str(src),
         "-w", str(work / "dist")], cwd=work)
    wheels = list((work / "dist").glob("swarm_jax-*.whl"))
    check(len(wheels) == 1, f"expected one wheel, got {wheels}")
    wheel = wheels[0]
    names = set(zipfile.ZipFile(wheel).namelist())
    yamls = {p.relative_to(src).as_posix() for p in (src / "swarm_jax" / "conf").rglob("*.yaml")}
    check(bool(yamls) and yamls <= names,
          f"YAML files missing from the wheel: {sorted(yamls - names)}")
    check(f"swarm_jax-{version}.dist-info/licenses/LICENSE" in names, "no LICENSE in the wheel")

    # 2. a fresh virtual environment, the wheel installed in it, not editable
    venv = work / "venv"
    run([sys.executable, "-m", "venv", str(venv)], cwd=work)
    py, bin_ = venv / "bin" / "python", venv / "bin"
    run([str(py), "-m", "pip", "install", "--quiet", str(wheel)], cwd=work)

    # 3. the CLIs, from a directory outside the checkout, importing the installed package only
    here = work / "elsewhere"
    here.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["PATH"] = f"{bin_}{os.pathsep}{env.get('PATH', '')}"
    env["SWARM_JAX_COMPILATION_CACHE"] = str(work / "xla_cache")  # not the user's ~/.cache
    r = run([str(py), "-c", "import swarm_jax; print(swarm_jax.__file__)"], cwd=here, env=env)
    check(Path(r.stdout.strip()).is_relative_to(venv), f"imported {r.stdout.strip()}, not the "
          "installed package", r)

    # independent commands run side by side: each one pays for importing JAX
    sim_dir, sweep_dir = here / "sim", here / "sweep"
    jobs = {("version", p): ([str(bin_ / p), "--version"], 0) for p in CLIS}
    jobs.update({("help", p): ([str(bin_ / p), "--help"], 0) for p in CLIS})
    jobs["info"] = ([str(bin_ / "swarm-sim"), "--info", "searchpath"], 0)
    jobs["refused"] = ([str(bin_ / "swarm-sim"), "gains.c1=3.0",
                        f"hydra.run.dir={here / 'bad'}"], 2)  # one line, status 2, no compute
    jobs["sim"] = ([str(bin_ / "swarm-sim"), "sim.n_steps=200", f"hydra.run.dir={sim_dir}"], 0)
    jobs["sweep"] = ([str(bin_ / "swarm-sweep"), "sweep=ci_smoke", "sim.n_steps=200",
                      "execution.progress=false", f"hydra.run.dir={sweep_dir}"], 0)
    with ThreadPoolExecutor(max_workers=min(4, os.cpu_count() or 1)) as pool:
        futures = {k: pool.submit(run, cmd, cwd=here, env=env, expect=expect)
                   for k, (cmd, expect) in jobs.items()}
        out = {k: f.result() for k, f in futures.items()}

    for prog in CLIS:
        r = out["version", prog]
        check(r.stdout.startswith(f"{prog} (swarm_jax) {version}\n"), f"{prog} --version", r)
        r = out["help", prog]
        check(len(r.stdout.splitlines()) < 60, f"{prog} --help is 60 lines or more", r)
        if prog in HYDRA_APPS:
            check(r.stdout.startswith(f"{prog}: ") and "== Config groups" in r.stdout
                  and "schema" not in r.stdout.split("== Config:")[0]
                  and "Traceback" not in r.stdout + r.stderr, f"{prog} --help", r)
        else:
            check(r.stdout.startswith(f"usage: {prog} "), f"{prog} --help", r)
    check("pkg://swarm_jax.conf" in out["info"].stdout,
          "swarm-sim does not search pkg://swarm_jax.conf", out["info"])
    check("error: gains.c1 must be < gains.c2" in out["refused"].stderr
          and not (here / "bad" / "metrics.json").exists(), "swarm-sim refusal", out["refused"])
    r = out["sim"]
    record = json.loads((sim_dir / "metrics.json").read_text())
    check(record["sim"]["n_steps"] == 200 and "final_distance" in record["metrics"]
          and (sim_dir / "trajectory.png").stat().st_size > 1000
          and "outputs in" in r.stdout, "swarm-sim outputs", r)
    r = out["sweep"]
    for f in ("results.parquet", "summary.json", "heatmap.png"):
        check((sweep_dir / f).stat().st_size > 0, f"swarm-sweep wrote no {f}", r)
    check("ci_smoke:" in r.stdout and "best points" in r.stdout, "swarm-sweep summary", r)
    r = run([str(bin_ / "swarm-report"), str(sweep_dir)], cwd=here, env=env)
    check(re.match(r"\|\s*reading\s*\|\s*gains\.c1\s*\|\s*gains\.c2\s*\|\s*escape_rate",
                   r.stdout) is not None, "swarm-report table", r)

    # a multirun of two shards, then their merge (Hydra's basic launcher, one process)
    multi = here / "multirun"
    run([str(bin_ / "swarm-sweep"), "--multirun", "sweep=ci_smoke", "sim.n_steps=200",
         "execution.progress=false", "shard.count=2", "shard.index=0,1",
         f"hydra.sweep.dir={multi}"], cwd=here, env=env)
    r = run([str(bin_ / "swarm-sweep-merge"), str(multi)], cwd=here, env=env)
    check(r.stdout.startswith("merged 2 shards") and (multi / "results.parquet").exists(),
          "swarm-sweep-merge", r)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--keep", action="store_true", help="keep the temporary directory")
    args = ap.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="swarm_jax_wheel_"))
    t0 = time.perf_counter()
    try:
        smoke(work)
    except Failed as e:
        print(f"wheel smoke check FAILED: {e}", file=sys.stderr)
        return 1
    finally:
        if args.keep:
            print("kept", work)
        else:
            shutil.rmtree(work, ignore_errors=True)
    print(f"wheel smoke check passed in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
