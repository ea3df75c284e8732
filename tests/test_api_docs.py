"""The API reference (docs/api.md) builds from the numpydoc docstrings: every public module gets a
page, and pdoc has nothing to warn about."""

from __future__ import annotations

import importlib
import pkgutil
import subprocess
import sys

import pdoc  # noqa: F401  (the dev extra installs it; without it this test must fail, not skip)

import kincal.report

# Warnings pdoc prints today about modules outside kincal.report, each to be fixed where it
# arises; a warning not listed here fails the test.
KNOWN_WARNINGS = (
    # a NamedTuple's __init__ is evaluated in the typing module's namespace, where "np" is unknown
    "for kincal.io.measurements.Targets.__init__. Import of np failed: name 'np' is not defined",
)


def public_modules(name: str = "kincal") -> list[str]:
    """The modules pdoc documents: a package that sets ``__all__`` shows only the submodules it
    lists there (its ``__init__`` is the public face), any other package every submodule whose
    name does not start with ``_``."""
    out = [name]
    module = importlib.import_module(name)
    if not hasattr(module, "__path__"):
        return out
    listed = getattr(module, "__all__", None)
    for info in pkgutil.iter_modules(module.__path__):
        shown = info.name in listed if listed is not None else not info.name.startswith("_")
        if shown:
            out += public_modules(f"{name}.{info.name}")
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
    assert "kincal.report" in modules and "kincal.calibration.calibrate" in modules
    missing = [m for m in modules if not (out / (m.replace(".", "/") + ".html")).is_file()]
    assert not missing, missing
    report = (out / "kincal" / "report.html").read_text(encoding="utf-8")
    for name in kincal.report.__all__:  # the public face documents what it exports
        assert f'id="{name}"' in report, name
