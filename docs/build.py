"""Build the API reference and the tutorials with pdoc: ``python docs/build.py [OUT]`` (default ``site``).

The reference is generated from locmap's docstrings; the tutorials (``docs/*.md``) are the docstrings of the
small ``docs/tutorials`` package, so they appear in the same site beside the reference. Any warning pdoc
emits (an import that fails, a docstring it cannot process, an include it cannot find) fails the build.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

DOCS = Path(__file__).resolve().parent
MODULES = ("locmap", "tutorials")


def build(out: Path, modules=MODULES) -> list[str]:
    """Render ``modules`` (locmap and the tutorials) into ``out``; return the warnings, one line each."""
    import pdoc
    import pdoc.render

    if str(DOCS) not in sys.path:
        sys.path.insert(0, str(DOCS))  # the tutorials package
    pdoc.render.configure(docformat="restructuredtext", footer_text="locmap")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pdoc.pdoc(*modules, output_directory=Path(out))
    return [f"{w.category.__name__}: {w.message} ({w.filename}:{w.lineno})" for w in caught]


def main(argv: list[str]) -> int:
    out = Path(argv[0] if argv else "site")
    problems = build(out)
    for line in problems:
        print(line, file=sys.stderr)
    if problems:
        print(f"docs: {len(problems)} warnings", file=sys.stderr)
        return 1
    print(f"wrote {out / 'index.html'}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
