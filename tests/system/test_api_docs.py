"""The API reference (docs/api.md) builds from the numpydoc docstrings: every public module gets a
page, and pdoc has nothing to warn about."""

from __future__ import annotations

import ast
import importlib
import pkgutil
import subprocess
import sys
from pathlib import Path

import pdoc  # noqa: F401  (the dev extra installs it; without it this test must fail, not skip)

import kincal

# Warnings pdoc prints today about modules outside kincal.report, each to be fixed where it
# arises; a warning not listed here fails the test.
KNOWN_WARNINGS = (
    # the string annotations of a NamedTuple's generated constructor are evaluated outside the
    # module's namespace, where "np" is unknown
    "for kincal.io.measurements.Targets.__init__. Import of np failed: name 'np' is not defined",
)


def _declared_all(name: str, init: Path) -> list[str] | None:
    """A package's ``__all__``, read from its ``__init__.py`` (importing every package would cost
    seconds); imported only when it is not a literal."""
    for node in ast.parse(init.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, ast.AnnAssign):
            targets = [node.target]
        else:
            continue
        if any(isinstance(t, ast.Name) and t.id == "__all__" for t in targets):
            try:
                return list(ast.literal_eval(node.value))
            except ValueError:
                return list(importlib.import_module(name).__all__)
    return None


def public_modules(name: str = "kincal", path: Path = Path(kincal.__file__).parent) -> list[str]:
    """The modules pdoc documents: a package that sets ``__all__`` shows only the submodules it
    lists there (its ``__init__`` is the public face), any other package every submodule whose
    name does not start with ``_``."""
    out = [name]
    listed = _declared_all(name, path / "__init__.py")
    for info in pkgutil.iter_modules([str(path)]):
        shown = info.name in listed if listed is not None else not info.name.startswith("_")
        if shown:
            out += public_modules(f"{name}.{info.name}", path / info.name) if info.ispkg else [f"{name}.{info.name}"]
    return out


def test_api_reference_builds_without_warnings(tmp_path):
    out = tmp_path / "api"
    # The command of docs/api.md without the source listings and the search index, which take
    # two thirds of the time and hold no docstring.
    cmd = [sys.executable, "-m", "pdoc", "--docformat", "numpy", "--no-show-source", "--no-search",
           "-o", str(out), "kincal"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    unexpected = [line for line in (proc.stdout + proc.stderr).splitlines()
                  if line.strip() and not any(known in line for known in KNOWN_WARNINGS)]
    assert not unexpected, "pdoc warned:\n" + "\n".join(unexpected)

    modules = public_modules()
    assert "kincal.report" in modules  # a kincal.__all__ without the subpackages would hide them all
    missing = [m for m in modules if not (out / (m.replace(".", "/") + ".html")).is_file()]
    assert not missing, missing
    report = (out / "kincal" / "report.html").read_text(encoding="utf-8")
    for name in _declared_all("kincal.report", Path(kincal.__file__).parent / "report" / "__init__.py"):
        assert f'id="{name}"' in report, name
