"""The ``<visual>`` geometry of a URDF's links as triangle meshes, for the 3D view.

:func:`link_visuals` reads every ``<visual>`` of the links asked for: the primitives ``box``,
``cylinder`` and ``sphere`` (tessellated here) and ``mesh`` files (STL, OBJ, DAE and the other
formats trimesh reads: the ``view`` extra, imported only when a URDF has a mesh). Each visual's
triangles are put in its **link frame** (mm): the mesh's ``scale`` and the visual's ``origin``
applied, a COLLADA file's ``<unit meter=...>`` too. A mesh file is found

* ``package://NAME/REST`` — ``REST`` under the package directory given as ``NAME=DIR``
  (``kincal view --package-path``), else under a directory ``NAME`` (with a ``package.xml``) in
  one of ``ROS_PACKAGE_PATH``'s directories (two levels deep at most); ``REST`` may not leave the
  package directory;
* ``file:///ABS/PATH`` — that absolute path;
* anything else without a scheme — relative to the URDF file's directory (ROS's ``../meshes/...``).

A visual that cannot be drawn (file not found, unknown package, a path leaving its package, an
unreadable or empty mesh, trimesh not installed, an unknown scheme such as ``http://``) is left
out with one warning naming it: the view then shows that link as the stick figure alone. Nothing
here raises for a visual.

Large meshes are decimated so that the page stays reasonable: all visuals together keep at most
``face_budget`` triangles (:data:`FACE_BUDGET`, shared in proportion to each mesh's count), by
vertex clustering on a regular grid (the vertices of a cell merged at their mean, the triangles
that collapse dropped): coarse, robust and numpy only.
"""

from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..kinematics.transforms import make_T, rpy_to_matrix

__all__ = ["FACE_BUDGET", "LinkVisual", "box_mesh", "cylinder_mesh", "decimate", "link_visuals",
           "parse_package_paths", "resolve_mesh_path", "sphere_mesh"]

#: Most triangles of all the arm's visuals together (≈ 30 bytes each in the page: ~1.5 MB at the budget).
FACE_BUDGET = 50_000

#: Largest mesh file read (bytes).
MAX_MESH_BYTES = 200_000_000

_DEFAULT_COLOR = "#b0b7bf"
_SEGMENTS = 24


@dataclass(frozen=True, eq=False)
class LinkVisual:
    """One drawable ``<visual>`` of a link: ``vertices`` (V, 3) mm in the link frame, ``faces`` (F, 3) indices.

    ``source`` says what it is (``box``, ``cylinder``, ``sphere`` or the mesh file's path);
    ``faces_read`` the triangle count before decimation.
    """

    link: str
    vertices: np.ndarray
    faces: np.ndarray
    color: str = _DEFAULT_COLOR
    opacity: float = 1.0
    source: str = ""
    faces_read: int = 0


# ----------------------------------------------------------------------------------------------
# Primitives (URDF: centred on the visual's origin; a cylinder's axis is z)
# ----------------------------------------------------------------------------------------------


def box_mesh(size) -> tuple[np.ndarray, np.ndarray]:
    """A box of edge lengths ``size`` (3,) centred on the origin: its 8 corners and 12 triangles."""
    s = 0.5 * np.asarray(size, float)
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return signs * s, faces


def cylinder_mesh(radius: float, length: float, segments: int = _SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """A closed cylinder on the z axis, centred on the origin: two rings of ``segments`` and two centres."""
    t = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([radius * np.cos(t), radius * np.sin(t)], axis=1)
    h = 0.5 * length
    v = np.concatenate([np.c_[ring, np.full(segments, -h)], np.c_[ring, np.full(segments, h)],
                        [[0, 0, -h], [0, 0, h]]])
    a = np.arange(segments)
    b = (a + 1) % segments
    lo, hi = 2 * segments, 2 * segments + 1
    faces = np.concatenate([np.c_[a, b, b + segments], np.c_[a, b + segments, a + segments],
                            np.c_[np.full(segments, lo), b, a], np.c_[np.full(segments, hi), a + segments,
                                                                      b + segments]])
    return v, faces


def sphere_mesh(radius: float, rings: int = 12, segments: int = _SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """A UV sphere of ``radius`` centred on the origin (poles and ``rings - 1`` latitude rings)."""
    phi = np.linspace(0.0, np.pi, rings + 1)[1:-1]
    t = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    P, Tt = np.meshgrid(phi, t, indexing="ij")
    body = radius * np.stack([np.sin(P) * np.cos(Tt), np.sin(P) * np.sin(Tt), np.cos(P)], axis=-1).reshape(-1, 3)
    v = np.concatenate([[[0, 0, radius]], body, [[0, 0, -radius]]])
    idx = 1 + np.arange(len(phi) * segments).reshape(len(phi), segments)
    nxt = np.roll(idx, -1, axis=1)
    faces = [np.c_[np.zeros(segments, int), idx[0], nxt[0]]]
    for r in range(len(phi) - 1):
        faces += [np.c_[idx[r], idx[r + 1], nxt[r + 1]], np.c_[idx[r], nxt[r + 1], nxt[r]]]
    faces.append(np.c_[np.full(segments, len(v) - 1), nxt[-1], idx[-1]])
    return v, np.concatenate(faces)


# ----------------------------------------------------------------------------------------------
# Decimation
# ----------------------------------------------------------------------------------------------


def _cluster(vertices: np.ndarray, faces: np.ndarray, cells: int) -> tuple[np.ndarray, np.ndarray]:
    """The mesh with the vertices of each cell of a ``cells``-wide grid (over its largest extent) merged."""
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    size = max(float((hi - lo).max()), 1e-12) / cells
    key = np.minimum(np.floor((vertices - lo) / size).astype(np.int64), cells)
    _, inverse = np.unique((key[:, 0] * (cells + 1) + key[:, 1]) * (cells + 1) + key[:, 2], return_inverse=True)
    inverse = inverse.reshape(-1)
    n = int(inverse.max()) + 1
    counts = np.bincount(inverse, minlength=n)[:, None]
    merged = np.stack([np.bincount(inverse, vertices[:, c], minlength=n) for c in range(3)], axis=1) / counts
    f = inverse[faces]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    if len(f):  # one of each triangle (the same three cells), whatever its winding
        s = np.sort(f, axis=1)
        f = f[np.unique((s[:, 0] * n + s[:, 1]) * n + s[:, 2], return_index=True)[1]]
    used = np.unique(f)
    remap = np.full(n, -1)
    remap[used] = np.arange(len(used))
    return merged[used], remap[f]


def decimate(vertices, faces, budget: int) -> tuple[np.ndarray, np.ndarray]:
    """At most ``budget`` triangles of a mesh (vertex clustering on the finest grid found that fits; the mesh
    unchanged when it fits already).

    Parameters
    ----------
    vertices : (V, 3) array
    faces : (F, 3) int array
    budget : int
        Most triangles kept (at least 12).
    """
    vertices, faces = np.asarray(vertices, float), np.asarray(faces, int)
    budget = max(int(budget), 12)
    if len(faces) <= budget:
        return vertices, faces
    # A surface of area A on a grid of cells of side h keeps about 2 A / h² triangles: start just below the budget.
    t = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum()
    extent = float(np.ptp(vertices, axis=0).max())
    cells = int(np.clip(0.9 * extent * np.sqrt(budget / max(2.0 * area, 1e-300)), 2, 1024))
    while True:  # a surface's triangles grow as the square of the grid's resolution
        v, f = _cluster(vertices, faces, cells)
        if len(f) <= budget or cells <= 2:
            return v, f
        cells = max(2, min(int(cells / 1.15), int(cells * 0.97 * np.sqrt(budget / len(f)))))


# ----------------------------------------------------------------------------------------------
# Mesh files
# ----------------------------------------------------------------------------------------------


def parse_package_paths(items) -> dict[str, str]:
    """``{'ur_description': '/opt/ur'}`` of ``["ur_description=/opt/ur"]`` (``--package-path``; the last wins).

    Raises
    ------
    ValueError
        An item that is not ``NAME=DIR``.
    """
    out = {}
    for item in items or ():
        name, sep, d = str(item).partition("=")
        if not sep or not name.strip() or not d.strip():
            raise ValueError(f"--package-path {item!r} is not NAME=DIR")
        out[name.strip()] = d.strip()
    return out


def _ros_package(name: str) -> Path | None:
    """The directory of package ``name`` on ``ROS_PACKAGE_PATH``: a path ending in it, or ``NAME`` one or two
    levels below a path's directory."""
    for root in filter(None, os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep)):
        r = Path(root)
        if not r.is_dir():
            continue
        if r.name == name:
            return r
        if (r / name).is_dir():
            return r / name
        for child in sorted(c for c in r.iterdir() if c.is_dir()):
            if (child / name).is_dir():
                return child / name
    return None


def resolve_mesh_path(filename: str, urdf_file: str, package_paths: dict | None = None) -> tuple[Path | None, str]:
    """The file a ``<mesh filename=...>`` names, or ``(None, why)`` when it cannot be found.

    See the module's description for ``package://``, ``file://`` and relative names.
    """
    package_paths = package_paths or {}
    m = re.match(r"([A-Za-z][A-Za-z0-9+.-]*)://(.*)", filename)
    if m is None:
        p = Path(filename)
        return (p if p.is_absolute() else Path(urdf_file).resolve().parent / p), ""
    scheme, rest = m[1].lower(), m[2]
    if scheme == "file":
        return Path("/" + rest.lstrip("/")), ""
    if scheme != "package":
        return None, f"scheme {scheme}:// is not read (package://, file:// or a path relative to the URDF)"
    name, _, sub = rest.partition("/")
    root = Path(package_paths[name]) if name in package_paths else _ros_package(name)
    if root is None:
        return None, (f"unknown package {name!r}: give --package-path {name}=DIR (the package's directory) "
                      "or set ROS_PACKAGE_PATH")
    root = root.resolve()
    target = (root / sub).resolve()
    if not target.is_relative_to(root):
        return None, f"the path leaves the package directory {root}"
    return target, ""


def _units_factor(units) -> float:
    """Metres per unit of a trimesh ``units`` text (``"meters"``, ``"0.001 * meters"``, ``"millimeters"``)."""
    if not units:
        return 1.0
    text = str(units).strip().lower()
    m = re.fullmatch(r"([0-9.eE+-]+)\s*\*\s*meters?", text)
    if m:
        return float(m[1])
    return {"millimeters": 1e-3, "mm": 1e-3, "centimeters": 1e-2, "cm": 1e-2, "inches": 0.0254}.get(text, 1.0)


def _load_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (m, the file's unit applied for COLLADA) and triangles of a mesh file (trimesh)."""
    try:
        import trimesh
    except ImportError:
        raise RuntimeError("reading mesh files needs trimesh: pip install 'kincal[view]'") from None
    load_scene = getattr(trimesh, "load_scene", None)  # trimesh ≥ 4.6; before it, load(force="scene")
    scene = load_scene(str(path)) if load_scene is not None else trimesh.load(str(path), force="scene")
    mesh = scene.to_mesh() if hasattr(scene, "to_mesh") else scene.dump(concatenate=True)
    units = getattr(scene, "units", None) or scene.metadata.get("units")
    factor = _units_factor(units) if path.suffix.lower() in (".dae", ".zae") else 1.0
    return np.asarray(mesh.vertices, float) * factor, np.asarray(mesh.faces, int)


def _material_colors(root) -> dict[str, tuple[str, float]]:
    out = {}
    for m in root.findall("material"):
        c = _color(m)
        if m.get("name") and c is not None:
            out[m.get("name")] = c
    return out


def _color(material) -> tuple[str, float] | None:
    c = None if material is None else material.find("color")
    if c is None or c.get("rgba") is None:
        return None
    try:
        rgba = [min(max(float(x), 0.0), 1.0) for x in c.get("rgba").split()]
    except ValueError:
        return None
    if len(rgba) != 4:
        return None
    return "#" + "".join(f"{round(255 * x):02x}" for x in rgba[:3]), (rgba[3] if rgba[3] > 0 else 1.0)


def _numbers(text, n: int, default) -> np.ndarray | None:
    if text is None:
        return np.array(default, float)
    try:
        v = np.array([float(x) for x in text.split()], float)
    except ValueError:
        return None
    return v if v.shape == (n,) and np.all(np.isfinite(v)) else None


def link_visuals(urdf_text: str, urdf_file: str, links, package_paths: dict | None = None,
                 face_budget: int = FACE_BUDGET) -> tuple[dict[str, list[LinkVisual]], list[str]]:
    """The drawable visuals of ``links`` (link frame, mm) and a warning per visual left out.

    Parameters
    ----------
    urdf_text : str
        The URDF (a xacro already expanded).
    urdf_file : str
        Its path: relative mesh names are resolved from its directory; named in the warnings.
    links : iterable of str
        The links to draw.
    package_paths : dict, optional
        ``package://`` name → directory (:func:`parse_package_paths`).
    face_budget : int
        Most triangles of all visuals together (:func:`decimate` shares it out).

    Returns
    -------
    visuals : dict
        Link name → its :class:`LinkVisual` list (links without a drawable visual are absent).
    warnings : list of str
    """
    root = ET.fromstring(urdf_text)
    wanted = set(links)
    materials = _material_colors(root)
    warnings: list[str] = []
    loaded: dict[Path, tuple] = {}
    raw = []  # (link, vertices m link frame, faces, colour, opacity, source)
    where = Path(urdf_file).name
    for le in root.findall("link"):
        name = le.get("name")
        if name not in wanted:
            continue
        for k, ve in enumerate(le.findall("visual")):
            label = f"{where}: link {name!r} visual {k + 1}"
            o = ve.find("origin")
            xyz = _numbers(None if o is None else o.get("xyz"), 3, (0, 0, 0))
            rpy = _numbers(None if o is None else o.get("rpy"), 3, (0, 0, 0))
            g = ve.find("geometry")
            shape = None if g is None or not len(g) else g[0]
            if xyz is None or rpy is None or shape is None:
                warnings.append(f"{label}: no geometry or a bad <origin>: drawn as the stick figure")
                continue
            mat = ve.find("material")
            col = _color(mat) or (materials.get(mat.get("name")) if mat is not None else None)
            color, opacity = col if col is not None else (_DEFAULT_COLOR, 1.0)
            got = _shape(shape, label, urdf_file, package_paths, loaded, warnings)
            if got is None:
                continue
            v, f, source = got
            T = make_T(rpy_to_matrix(rpy), xyz)
            raw.append((name, v @ T[:3, :3].T + T[:3, 3], f, color, opacity, source))
    total = sum(len(r[2]) for r in raw)
    out: dict[str, list[LinkVisual]] = {}
    for name, v, f, color, opacity, source in raw:
        budget = len(f) if total <= face_budget else max(12, int(face_budget * len(f) / total))
        dv, df = decimate(v, f, budget)  # (in the link frame: the same file on two links is decimated twice)
        out.setdefault(name, []).append(LinkVisual(name, 1000.0 * dv, df, color, opacity, source, len(f)))
    return out, warnings


def _shape(shape, label, urdf_file, package_paths, loaded, warnings):
    """(vertices m, faces, source) of one ``<geometry>`` child, or None (with a warning)."""
    tag = shape.tag
    try:
        if tag == "box":
            size = _numbers(shape.get("size"), 3, None) if shape.get("size") else None
            if size is None or np.any(size <= 0):
                raise ValueError(f"box size {shape.get('size')!r}")
            return (*box_mesh(size), "box")
        if tag in ("cylinder", "sphere"):
            r = float(shape.get("radius"))
            length = float(shape.get("length")) if tag == "cylinder" else 1.0
            if not (np.isfinite(r) and r > 0 and np.isfinite(length) and length > 0):
                raise ValueError(f"{tag} radius {shape.get('radius')!r}")
            return (*(cylinder_mesh(r, length) if tag == "cylinder" else sphere_mesh(r)), tag)
    except (TypeError, ValueError) as exc:
        warnings.append(f"{label}: bad {tag} ({exc}): drawn as the stick figure")
        return None
    if tag != "mesh":
        warnings.append(f"{label}: geometry <{tag}> is not drawn: the stick figure instead")
        return None
    filename = shape.get("filename") or ""
    scale = _numbers(shape.get("scale"), 3, (1, 1, 1))
    if scale is None:
        warnings.append(f"{label}: mesh scale {shape.get('scale')!r} is not 3 numbers: drawn as the stick figure")
        return None
    path, why = resolve_mesh_path(filename, urdf_file, package_paths)
    if path is not None and not path.is_file():
        path, why = None, "not a regular file" if path.exists() else "no such file"
    elif path is not None and path.stat().st_size > MAX_MESH_BYTES:
        path, why = None, f"larger than {MAX_MESH_BYTES // 1_000_000} MB"
    if path is None:
        warnings.append(f"{label}: mesh {filename!r} not drawn ({why}): the stick figure instead")
        return None
    if path not in loaded:
        try:
            v, f = _load_mesh(path)
            if len(f) and not np.isfinite(v).all():  # no triangle through a NaN, no vertex unused
                f = f[np.isfinite(v).all(axis=1)[f].all(axis=1)]
                used = np.unique(f)
                v, f = v[used], np.searchsorted(used, f)
            if not len(f):
                raise ValueError("no triangles")
            loaded[path] = (v, f)
        except Exception as exc:  # trimesh raises many kinds for a damaged file; each is one warning
            loaded[path] = " ".join(str(exc).split())[:200] or type(exc).__name__
    got = loaded[path]
    if isinstance(got, str):
        warnings.append(f"{label}: mesh {filename!r} ({path}) could not be read ({got}): the stick figure instead")
        return None
    return got[0] * scale, got[1], str(path)
