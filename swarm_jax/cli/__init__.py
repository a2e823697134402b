"""Command-line apps: ``swarm-sim``, ``swarm-sweep``, ``swarm-search`` (Hydra apps on the
packaged configs, :data:`swarm_jax.config.CONFIG_PATH`), ``swarm-sweep-merge`` and
``swarm-report`` (argparse). Every one answers ``--version`` with the package version.

Each command's console script is :func:`command` of its ``main``: the same function, and a
process that ends as soon as it is done (:func:`end_process`)."""

from __future__ import annotations

import argparse
import atexit
import functools
import logging
import os
import platform
import re
import sys
import threading
from importlib import metadata

from swarm_jax.errors import SwarmJaxError

log = logging.getLogger("swarm_jax")


def quiet_jax() -> None:
    """JAX's backend probing and absl's INFO lines off the terminal, whatever the root
    logger's level (an app's own logging setup may lower it)."""
    for name in ("jax._src.xla_bridge", "jax._src.dispatch", "absl"):
        logging.getLogger(name).setLevel(logging.WARNING)


#: Set to ``1`` by a developer: every error raises with its full traceback (Hydra's switch,
#: honoured by these apps too) instead of the one-line refusal.
FULL_ERROR = "HYDRA_FULL_ERROR"


def full_error() -> bool:
    return os.environ.get(FULL_ERROR) == "1"


def _first_lines(text: str) -> str:
    """Hydra's and OmegaConf's messages on one line: their lines joined, the pointer to Hydra's
    documentation and OmegaConf's node dump (``full_key: ...``, ``object_type=...``) dropped."""
    keep = [ln.strip() for ln in str(text).splitlines()
            if ln.strip() and not ln.startswith(("See https://", "    ", "\t"))
            and not re.match(r"(full_key|object_type|reference_type)[:=]", ln.strip())]
    return "; ".join(keep)


def _omegaconf_line(e) -> str:
    msg = _first_lines(e.msg if getattr(e, "msg", None) else str(e))
    key = getattr(e, "full_key", None)
    return f"{key}: {msg}" if key and not msg.startswith(f"{key}:") else msg


def _run_dir_key(e: OSError) -> str | None:
    """``hydra.run.dir`` or ``hydra.sweep.dir`` when ``e`` was raised by Hydra preparing the
    job's output directory (in ``hydra.core.utils.run_job``, which never lets the task's own
    errors through: it keeps them for later), else ``None``."""
    tb = e.__traceback__
    while tb is not None:
        frame = tb.tb_frame
        if (frame.f_code.co_name == "run_job"
                and frame.f_globals.get("__name__") == "hydra.core.utils"):
            key = frame.f_locals.get("job_dir_key")
            return key if isinstance(key, str) else None
        tb = tb.tb_next
    return None


def refusal(e: BaseException) -> str | None:
    """The one line (without ``error: ``) that refuses ``e``, if ``e`` is bad input: a
    :class:`SwarmJaxError`, a Hydra override or composition error (bad override syntax, an
    unknown key, a value of the wrong type, a missing config group option), an OmegaConf error
    (a missing value, a bad interpolation), or a file or directory that cannot be read or
    written (an ``OSError`` naming it). ``None`` for anything else: a bug, which keeps its
    traceback."""
    from hydra.errors import (
        CompactHydraException,
        MissingConfigException,
        OverrideParseException,
    )
    from omegaconf.errors import OmegaConfBaseException

    if isinstance(e, SwarmJaxError):
        return _first_lines(str(e))
    if isinstance(e, OverrideParseException):
        why = _first_lines("\n".join(ln for ln in e.message.splitlines()
                                      if not ln.startswith("Error parsing")))
        return f"override {e.override!r} does not parse: {why}"
    if isinstance(e, MissingConfigException):
        missing = e.missing_cfg_file or "?"
        group, _, option = missing.rpartition("/")
        if group and e.options is not None:
            return (f"{group}={option}: no such option of the config group {group!r}; options: "
                    f"{', '.join(sorted(e.options)) or 'none'}")
        return f"config {missing!r} not found: {_first_lines(str(e).split('Config search')[0])}"
    if isinstance(e, CompactHydraException):
        head = " ".join(ln.strip() for ln in str(e).splitlines() if ln.strip())
        cause = e.__cause__
        if isinstance(cause, OmegaConfBaseException):
            return f"{_omegaconf_line(cause)} ({head})"
        return head
    if isinstance(e, OmegaConfBaseException):
        return _omegaconf_line(e)
    if isinstance(e, OSError) and e.filename is not None:
        key = _run_dir_key(e)
        where = f"{e.filename} ({key})" if key else f"{e.filename}"
        return f"cannot use {where}: {e.strerror or e}"
    return None


_OUTPUT_DIR = re.compile(r"^(?:\+{0,2})(hydra\.(?:run|sweep)\.dir)=(.*)$", re.S)


def empty_output_dir(argv) -> str | None:
    """The refusal (without ``error: ``) of a command line that sets Hydra's output directory
    to nothing (``hydra.run.dir=``, ``hydra.run.dir=''``, blanks): Hydra would write the run
    into the current directory. ``None`` when no argument does."""
    for arg in argv:
        m = _OUTPUT_DIR.match(arg)
        if m and m.group(2).strip().strip("'\"").strip() == "":
            return (f"{m.group(1)} must name a directory, got {m.group(2)!r} (an empty one would "
                    "write into the current directory)")
    return None


def refuse(e: BaseException) -> None:
    """Print the refusal of ``e`` (one line on stderr, ``error: ...``) and exit with status 2,
    if ``e`` is bad input (:func:`refusal`) and ``HYDRA_FULL_ERROR=1`` is not set; else
    return (the caller re-raises)."""
    line = None if full_error() else refusal(e)
    if line is None:
        return
    print(f"error: {line}", file=sys.stderr)
    sys.exit(2)


def refuse_bad_config(task):
    """Turn refused input (:func:`refusal`) raised by ``task`` into one clear line on stderr,
    status 2."""

    @functools.wraps(task)
    def wrapped(*args, **kwargs):
        quiet_jax()
        try:
            return task(*args, **kwargs)
        except Exception as e:  # noqa: BLE001 -- bad input is refused, the rest re-raised
            refuse(e)
            raise

    return wrapped


def refusing_hydra(run):
    """``run()`` (a ``hydra.main`` app) with Hydra's own errors refused in one line as well.

    Hydra composes the config before the task runs, and reports what goes wrong there (a bad
    override, an unknown key, a missing group option, an output directory it cannot create)
    itself: several lines, exit status 1. With ``HYDRA_FULL_ERROR=1`` it re-raises instead; so
    that is set while Hydra runs (and taken back while the task runs, so that its
    subprocesses see the user's setting), and what Hydra raises is refused here."""
    global _forced
    if full_error():
        return run()
    os.environ[FULL_ERROR] = "1"
    _forced = True
    try:
        return run()
    except Exception as e:  # noqa: BLE001 -- bad input is refused, the rest re-raised
        _forced = False
        os.environ.pop(FULL_ERROR, None)
        refuse(e)
        raise
    finally:
        _forced = False
        os.environ.pop(FULL_ERROR, None)


#: True while :func:`refusing_hydra` has set ``HYDRA_FULL_ERROR`` for Hydra's sake.
_forced = False


def _user_environment(task):
    """``task`` run with ``HYDRA_FULL_ERROR`` as the user left it (not as
    :func:`refusing_hydra` set it for Hydra)."""

    @functools.wraps(task)
    def wrapped(*args, **kwargs):
        if not _forced:
            return task(*args, **kwargs)
        os.environ.pop(FULL_ERROR, None)
        try:
            return task(*args, **kwargs)
        finally:
            os.environ[FULL_ERROR] = "1"

    return wrapped


def version_text(prog: str) -> str:
    """What ``PROG --version`` prints: ``PROG (swarm_jax) VERSION``, then the versions of the
    libraries that decide its numbers and its configs (for bug reports)."""
    import swarm_jax

    deps = []
    for dist in ("jax", "jaxlib", "hydra-core"):
        try:
            deps.append(f"{dist} {metadata.version(dist)}")
        except metadata.PackageNotFoundError:  # jaxlib is absent from some JAX installs
            pass
    deps.append(f"Python {platform.python_version()}")
    return f"{prog} (swarm_jax) {swarm_jax.__version__}\n{', '.join(deps)}"


def hydra_app(config_name: str, prog: str):
    """Decorate a task ``main(cfg)`` into a Hydra app on the packaged config ``config_name``
    (``swarm_jax/conf/<config_name>.yaml``), with ``--version`` and every refusal of bad input
    in one line, status 2, whether the task raises it (:func:`refuse_bad_config`) or Hydra
    does, composing the config (:func:`refusing_hydra`).

    Hydra's own ``--version`` prints Hydra's version; ``--version`` anywhere on the command line
    prints :func:`version_text` instead and exits 0 before Hydra parses anything. Called with a
    config (``main(cfg)``), the result runs the task on it, as ``hydra.main`` does."""
    import hydra

    from swarm_jax.cli.help import register_help_resolver
    from swarm_jax.config import CONFIG_PATH

    register_help_resolver()

    def decorate(task):
        run = hydra.main(config_path=CONFIG_PATH, config_name=config_name,
                         version_base="1.3")(_user_environment(refuse_bad_config(task)))

        @functools.wraps(task)
        def main(*args, **kwargs):
            if not args and not kwargs and "--version" in sys.argv[1:]:
                print(version_text(prog))
                return None
            if args or kwargs:  # main(cfg): the task on a composed config, no Hydra
                return run(*args, **kwargs)
            line = empty_output_dir(sys.argv[1:])
            if line is not None and not full_error():
                print(f"error: {line}", file=sys.stderr)
                sys.exit(2)
            return refusing_hydra(run)

        return main

    return decorate


def add_version_flag(parser: argparse.ArgumentParser, prog: str) -> None:
    """``--version`` on an argparse command: the same text as the Hydra apps', unwrapped
    (argparse's own version action refills it into one paragraph)."""

    class Version(argparse.Action):
        def __call__(self, parser, namespace, values, option_string=None):
            print(version_text(prog))
            parser.exit()

    parser.add_argument("--version", action=Version, nargs=0,
                        help="print the swarm_jax version (and JAX's, Hydra's, Python's), exit")


def help_text(doc: str) -> str:
    """A module docstring as argparse help: reST literals (````x````) shown as plain text."""
    return doc.replace("``", "")


def end_process(status=None):
    """End the process with ``status`` (``None``: 0), skipping the interpreter's teardown.

    A command that has run JAX spends a good part of a second after its last line tearing
    down its modules and objects (the XLA client among them), a tenth of a ``swarm-sim`` run
    on a warm compilation cache (``python -m benchmarks.cli_time --base REV``); nothing of it
    reaches the user. What a normal exit does for the
    user is kept: the ``atexit`` functions run (logging's flush of the run's log file, a
    coverage tool's data), then the standard streams are flushed and the process exits.
    Where a normal exit would do more (a thread other than the main one still to be joined,
    a status that is not an int), the exit is the normal one."""
    code = 0 if status is None else status
    others = [t for t in threading.enumerate()
              if t is not threading.main_thread() and t.is_alive() and not t.daemon]
    if not isinstance(code, int) or others:
        sys.exit(status)
    try:
        # the functions registered with atexit, as a normal exit runs them (there is no
        # public name for it; without it, os._exit would skip them)
        getattr(atexit, "_run_exitfuncs", lambda: None)()
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):  # closed or gone: nothing left to write to
                pass
        os._exit(code)


def command(main):
    """The console script of a command's ``main``: ``main()`` (with ``sys.argv``), then the
    process ends with its status (:func:`end_process`). An exception, ``sys.exit`` included
    (a refusal's status 2), ends it the normal way. ``main`` itself stays a function that
    returns, for callers in Python (tests call the argparse commands' ``main(argv)``)."""

    @functools.wraps(main)
    def script():
        end_process(main())

    return script
