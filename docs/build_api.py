"""Build the API reference of ``swarm_jax`` (HTML, from the docstrings) with pdoc.

    python docs/build_api.py            # -> build/api/index.html
    python docs/build_api.py OUT_DIR

Fails (exit status 1, each problem on stderr) on any warning raised while the modules are
imported or rendered, and on reST markup left unconverted in a rendered docstring, so CI
(``tests/test_packaging.py``) keeps the reference clean. ``docs/api.md`` says how to read it.
"""

from __future__ import annotations

import argparse
import functools
import html
import os
import pkgutil
import re
import sys
import tempfile
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Sphinx roles with a leading "~" (show the last component only); pdoc's reST converter keeps
# the "~", which then defeats its cross-reference links: drop it.
_TILDE_ROLE = re.compile(r"(:(?:py:)?(?:mod|func|data|const|class|meth|attr|exc|obj):`)~")
# A reST inline literal may wrap onto the next line; a Markdown code span may not.
_WRAPPED_LITERAL = re.compile(r"``([^`]+?)``", re.S)
# What must not survive conversion into a rendered docstring.
_LEFTOVER = re.compile(r"``|:(?:py:)?(?:mod|func|data|const|class|meth|attr|exc|obj):`")


def _sphinx_to_pdoc(rst):
    """Wrap pdoc's reST converter with the two fixes above."""

    def convert(contents: str, source_file):
        contents = _TILDE_ROLE.sub(r"\1", contents)
        contents = _WRAPPED_LITERAL.sub(lambda m: "``" + " ".join(m.group(1).split()) + "``",
                                        contents)
        return rst(contents, source_file)

    return convert


def modules() -> list[str]:
    """``swarm_jax`` and its direct submodules (pdoc walks the subpackages ``cli`` and
    ``search`` itself)."""
    import swarm_jax

    return ["swarm_jax"] + [f"swarm_jax.{m.name}" for m in pkgutil.iter_modules(swarm_jax.__path__)
                            if not m.name.startswith("_")]


def _list_every_submodule(module_cls) -> None:
    """pdoc lists as submodules of a package only the names in its ``__all__``; the one of
    ``swarm_jax`` names the API it re-exports (``simulate``, ``Params``, ...), not its modules.
    List them all on its page, so that the reference can be browsed from the top."""
    own = module_cls.submodules

    def submodules(self):
        if self.modulename != "swarm_jax":
            return own.func(self)
        return [module_cls.from_name(name) for name in modules()[1:]]

    prop = functools.cached_property(submodules)
    prop.__set_name__(module_cls, "submodules")
    module_cls.submodules = prop


def leftovers(out: Path) -> list[str]:
    """reST markup left in the rendered docstrings of ``out`` (source listings and preformatted
    blocks, which show code as written, excluded): one ``page: excerpt`` per occurrence."""
    found = []
    for page in sorted(out.rglob("*.html")):
        text = page.read_text()
        text = re.sub(r'<div class="pdoc-code codehilite">.*?</div>', "", text, flags=re.S)
        text = re.sub(r"<pre>.*?</pre>", "", text, flags=re.S)
        for m in _LEFTOVER.finditer(text):
            excerpt = html.unescape(re.sub(r"<[^>]+>", "", text[max(0, m.start() - 60):
                                                                 m.end() + 60]))
            found.append(f"{page.relative_to(out)}: ...{' '.join(excerpt.split())}...")
    return found


def build(out: Path) -> list[str]:
    """Render every module into ``out``; returns the problems (warnings, leftover markup)."""
    import pdoc
    import pdoc.doc
    import pdoc.docstrings
    import pdoc.render

    import swarm_jax

    pdoc.docstrings.rst = _sphinx_to_pdoc(pdoc.docstrings.rst)
    _list_every_submodule(pdoc.doc.Module)
    pdoc.render.configure(docformat="restructuredtext", show_source=True,
                          footer_text=f"swarm_jax {swarm_jax.__version__}")
    out = Path(out).resolve()
    cwd = os.getcwd()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        # pdoc reads a module name that is also a directory of the working directory (the
        # checkout's swarm_jax/ from the repository root) as that path, and warns when the
        # imported package lies elsewhere (a non-editable install): the names given here are
        # modules, the ones imported, so pdoc runs from a directory that holds none of them
        with tempfile.TemporaryDirectory() as neutral:
            os.chdir(neutral)
            try:
                pdoc.pdoc(*modules(), output_directory=out)
            finally:
                os.chdir(cwd)
    problems = [f"warning: {w.category.__name__}: {w.message} ({w.filename}:{w.lineno})"
                for w in caught]
    return problems + [f"unconverted reST: {x}" for x in leftovers(out)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0].replace("``", ""))
    ap.add_argument("out", nargs="?", type=Path, default=ROOT / "build" / "api",
                    help="output directory (default: build/api in the checkout)")
    args = ap.parse_args(argv)
    problems = build(args.out)
    for p in problems:
        print(p, file=sys.stderr)
    if problems:
        print(f"{len(problems)} problem(s); the API reference in {args.out} is not clean",
              file=sys.stderr)
        return 1
    print(f"API reference: {args.out / 'index.html'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
