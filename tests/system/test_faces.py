"""Every package's ``__init__`` is its public face (docs/architecture.md, docs/api.md): ``__all__``
lists the names a user needs, each resolves and is documented, ``from kincal.<package> import *``
gives them, no name hides a submodule, and the imports the README and docs show work."""

from __future__ import annotations

import ast
import dataclasses
import importlib
import importlib.util
import inspect
import json
import os
import pkgutil
import re
import subprocess
import sys
from pathlib import Path

import pytest

import kincal

SRC = Path(kincal.__file__).resolve().parent
ROOT = SRC.parents[1]
# ``kincal`` itself sets no __all__: the API reference then lists every public subpackage.
FACES = sorted(f"kincal.{'.'.join(p.parent.relative_to(SRC).parts)}" for p in SRC.rglob("__init__.py")
               if p.parent != SRC and "__pycache__" not in p.parts)
# Constants on a face whose home module gives them no ``#:`` line yet (modules outside this test's
# change); each is to be documented where it is defined, and then removed from here.
KNOWN_UNDOCUMENTED = {
    ("kincal.io.calfile", "FORMAT"),  # io/calfile/_model.py
    ("kincal.io.programs", "CARTESIAN"),  # io/programs/base.py
    ("kincal.io.programs", "JOINT"),  # io/programs/base.py
}


def _face_source(face: str) -> ast.Module:
    path = SRC.joinpath(*face.split(".")[1:], "__init__.py")
    return ast.parse(path.read_text(encoding="utf-8"))


def _homes(face: str) -> dict[str, str]:
    """Public name -> the module that defines it, as the face's ``__init__`` says: its relative
    ``from .module import name`` lines and the ``_HOMES`` mapping of a lazy face."""
    homes: dict[str, str] = {}
    for node in _face_source(face).body:
        if isinstance(node, ast.ImportFrom) and node.level and node.module:
            module = importlib.util.resolve_name("." * node.level + node.module, face)
            homes.update({(a.asname or a.name): module for a in node.names})
        elif (isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "_HOMES" for t in node.targets)):
            homes.update({k: f"{face}.{v}" for k, v in ast.literal_eval(node.value).items()})
    return homes


def _own_docstring(obj) -> str:
    """The docstring ``obj`` was written with: not one inherited, nor the signature a dataclass or
    NamedTuple makes up when the class has none."""
    doc = obj.__dict__.get("__doc__") if inspect.isclass(obj) else getattr(obj, "__doc__", None)
    doc = (doc or "").strip()
    if inspect.isclass(obj) and (dataclasses.is_dataclass(obj) or issubclass(obj, tuple)) \
            and doc.startswith(f"{obj.__name__}("):
        return ""
    return doc


def _constant_documented(module: str, name: str) -> bool:
    """A module-level constant has a ``#:`` comment right above its assignment or a string right after
    it; an object a decorator made of a ``def`` (a click command) has the function's docstring."""
    spec = importlib.util.find_spec(module)
    source = Path(spec.origin).read_text(encoding="utf-8")
    lines, body = source.splitlines(), ast.parse(source).body
    for i, node in enumerate(body):
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)) and node.name == name:
            return bool(ast.get_docstring(node))
        targets = node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(node, ast.AnnAssign) else []
        if any(isinstance(t, ast.Name) and t.id == name for t in targets):
            above = lines[node.lineno - 2].strip() if node.lineno > 1 else ""
            after = body[i + 1] if i + 1 < len(body) else None
            doc_after = (isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                         and isinstance(after.value.value, str))
            return above.startswith("#:") or doc_after
    return False


def test_the_faces_are_the_packages():
    assert {"kincal.kinematics", "kincal.calibration", "kincal.io", "kincal.io.calfile", "kincal.sim",
            "kincal.cli"} <= set(FACES)
    # the known exceptions below are still on their faces (the list does not outlive its entries)
    assert all(name in importlib.import_module(face).__all__ for face, name in KNOWN_UNDOCUMENTED)


@pytest.mark.parametrize("face", FACES)
def test_every_package_has_a_face(face):
    mod = importlib.import_module(face)
    assert (mod.__doc__ or "").strip(), f"{face} has no docstring naming its job"
    assert isinstance(getattr(mod, "__all__", None), list) and mod.__all__, f"{face} sets no __all__"
    assert len(set(mod.__all__)) == len(mod.__all__), sorted({n for n in mod.__all__ if mod.__all__.count(n) > 1})
    assert not [n for n in mod.__all__ if n.startswith("_")]
    # dir() shows the whole face, loaded or not (lazy faces answer from their list)
    assert set(mod.__all__) <= set(dir(mod))


@pytest.mark.parametrize("face", FACES)
def test_face_names_resolve_and_are_documented(face):
    mod = importlib.import_module(face)
    homes = _homes(face)
    undocumented = []
    for name in mod.__all__:
        obj = getattr(mod, name)  # raises if a name does not resolve
        if inspect.ismodule(obj) or inspect.isclass(obj) or inspect.isroutine(obj):
            if inspect.isroutine(obj) or inspect.isclass(obj):
                # the face shows the object itself, not a copy: its home module defines it
                assert obj.__module__.startswith(face), (name, obj.__module__)
            if not _own_docstring(obj):
                undocumented.append(name)
        elif not _constant_documented(homes.get(name, face), name) and (face, name) not in KNOWN_UNDOCUMENTED:
            undocumented.append(name)
    assert not undocumented, f"{face}: no docstring for {undocumented}"


@pytest.mark.parametrize("face", FACES)
def test_star_import_gives_the_face(face):
    mod = importlib.import_module(face)
    namespace: dict = {}
    exec(f"from {face} import *", namespace)  # noqa: S102
    assert set(mod.__all__) <= set(namespace)
    assert all(namespace[n] is getattr(mod, n) for n in mod.__all__)
    assert not {n for n in namespace if not n.startswith("__")} - set(mod.__all__)


@pytest.mark.parametrize("face", FACES)
def test_no_face_name_hides_a_submodule(face):
    """``kincal.calibration.calibrate`` is a module and defines ``calibrate``: a face that bound the
    function to the name would make ``import kincal.calibration.calibrate as m`` give the function."""
    mod = importlib.import_module(face)
    for name in mod.__all__:
        getattr(mod, name)  # a lazy face loads its names
    for info in pkgutil.iter_modules(mod.__path__):
        full = f"{face}.{info.name}"
        if info.name == "kernel_numba" and importlib.util.find_spec("numba") is None:
            continue
        namespace: dict = {}
        exec(f"import {full} as m", namespace)  # noqa: S102
        assert inspect.ismodule(namespace["m"]) and namespace["m"].__name__ == full, (full, namespace["m"])
        assert getattr(mod, info.name) is sys.modules[full], full


def test_calibrate_is_the_module_and_its_function_is_inside():
    import kincal.calibration.calibrate as m
    from kincal.calibration import calibrate

    assert inspect.ismodule(m) and calibrate is m and inspect.isfunction(m.calibrate)
    import kincal.kinematics.convert as c
    import kincal.sim.simulate as s

    assert inspect.ismodule(c) and inspect.isfunction(c.convert)
    assert inspect.ismodule(s) and inspect.isfunction(s.simulate)


def test_calibration_face_registers_the_joint_error_terms_in_order():
    code = ("import json, kincal.calibration as c\n"
            "print(json.dumps([list(c.JOINT_ERROR_REGISTRY.names), 'numpy' in __import__('sys').modules]))")
    env = {**os.environ, "PYTHONPATH": str(SRC.parent) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    names, _ = json.loads(out.stdout)
    assert names[:2] == ["compliance", "transmission"]


def test_lazy_faces_load_nothing_until_used():
    """The command line imports ``kincal.io.outputs`` and ``kincal.robots.builtin`` before it knows
    the command: their packages' faces must not pull numpy in."""
    code = ("import json, sys\nimport kincal.io.outputs, kincal.robots.builtin, kincal.sim\n"
            "import kincal.io, kincal.robots\n"
            "names = sorted(set(kincal.io.__all__) & set(dir(kincal.io)))\n"
            "print(json.dumps(['numpy' in sys.modules, len(names) == len(kincal.io.__all__)]))\n"
            "kincal.io.read_measurements\nprint(json.dumps('numpy' in sys.modules))")
    env = {**os.environ, "PYTHONPATH": str(SRC.parent) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    before, after = (json.loads(line) for line in out.stdout.splitlines())
    assert before == [False, True]
    assert after is True  # ... and the first use loads the name's home


_IMPORT = re.compile(r"^[ \t]*(?:>>>[ \t]*)?from[ \t]+(kincal(?:\.\w+)*)[ \t]+import[ \t]+(\([^)]*\)|[^\n#]+)", re.M)


def _documented_imports() -> list[tuple[str, str, str]]:
    """``(file, module, name)`` of every ``from kincal... import name`` in README.md and docs/*.md."""
    out = []
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for module, names in _IMPORT.findall(path.read_text(encoding="utf-8")):
            for part in names.strip("()").replace("\n", " ").split(","):
                name = part.split("#")[0].split(" as ")[0].strip().rstrip("\\").strip()
                if name:
                    out.append((path.name, module, name))
    return out


DOCUMENTED = _documented_imports()


def test_the_docs_show_imports():
    assert len(DOCUMENTED) >= 10 and any(f == "README.md" for f, _, _ in DOCUMENTED)


@pytest.mark.parametrize(("file", "module", "name"), DOCUMENTED, ids=[f"{f}:{m}.{n}" for f, m, n in DOCUMENTED])
def test_documented_imports_work(file, module, name):
    namespace: dict = {}
    exec(f"from {module} import {name}", namespace)  # noqa: S102
    obj = namespace[name]
    assert _own_docstring(obj) or not (inspect.isroutine(obj) or inspect.isclass(obj) or inspect.ismodule(obj)), \
        f"{file}: {module}.{name} has no docstring"
