"""An interactive 3D view of a :class:`~kincal.report.scene.Scene` as one self-contained HTML file (plotly).

The page embeds plotly.js (from the ``plotly`` package: ``pip install kincal[view]``), so it opens
offline, in any browser with WebGL; rotate with the mouse, zoom with the wheel, click a legend
entry to show or hide a layer, and move the slider to put the arm in another of the file's poses.
plotly is imported only here, when a page is written; the figure is given to plotly.js as plain
JSON (no plotly figure objects are built in Python: that alone took ~0.8 s).
"""

from __future__ import annotations

import html
import importlib.util
import json
import math
from pathlib import Path

import numpy as np

from .._version import __version__
from ..errors import KincalError
from .figures import _later
from .page import _e
from .scene import Lines, Points, Scene

__all__ = ["scene_html", "view_section", "write_scene"]

_COLORSCALE = "Viridis"


def _plotly_js() -> str:
    try:
        from plotly.offline import get_plotlyjs
    except ImportError:
        raise KincalError("the 3D view needs plotly: pip install 'kincal[view]' (or pip install plotly)") from None
    return get_plotlyjs()


def _xyz(points) -> dict:
    """``x``, ``y``, ``z`` lists of (M, 3) mm, rounded to 1 µm; NaN rows (polyline breaks) as null."""
    p = np.round(np.asarray(points, float).reshape(-1, 3), 3)
    cols = p.T.tolist()
    return {k: [v if math.isfinite(v) else None for v in c] for k, c in zip("xyz", cols)}


def _trace(layer, n_scales: int) -> tuple[dict, int]:
    """The plotly.js trace of a layer; the count of colour scales so far (to place their bars apart)."""
    t = {"type": "scatter3d", "name": layer.name, **_xyz(layer.points)}
    if not layer.visible:
        t["visible"] = "legendonly"
    if isinstance(layer, Lines):
        t.update(mode="lines", line={"color": layer.color, "width": layer.width}, hoverinfo="name")
        return t, n_scales
    assert isinstance(layer, Points)
    marker = {"size": layer.size, "symbol": layer.symbol, "color": layer.color}
    if layer.values is not None and len(layer.values):
        v = np.asarray(layer.values, float)
        marker.update(color=np.round(v, 6).tolist(), colorscale=_COLORSCALE, cmin=float(v.min()),
                      cmax=float(v.max()) if v.max() > v.min() else float(v.min()) + 1e-9, showscale=True,
                      colorbar={"title": {"text": layer.unit}, "x": 1.0 + 0.09 * n_scales, "len": 0.6})
        n_scales += 1
    t.update(mode="markers+text" if layer.labels else "markers", marker=marker)
    if layer.text:
        t.update(text=list(layer.text), hoverinfo="text+name")
        if layer.labels:
            t["textposition"] = "top center"
    return t, n_scales


def figure_json(scene: Scene) -> dict:
    """The plotly.js figure (``data``, ``layout``) of ``scene`` as plain JSON-ready Python."""
    data, n_scales = [], 0
    for layer in scene.layers:
        t, n_scales = _trace(layer, n_scales)
        data.append(t)
    lo, hi = scene.bounds()
    layout = {
        "title": {"text": html.escape(scene.title)},
        "scene": {"aspectmode": "data", "xaxis": {"title": {"text": "x (mm)"}},
                  "yaxis": {"title": {"text": "y (mm)"}}, "zaxis": {"title": {"text": "z (mm)"}},
                  "camera": {"eye": {"x": 1.5, "y": -1.5, "z": 0.9}}},
        "legend": {"x": 0.0, "y": 1.0, "bgcolor": "rgba(255,255,255,0.7)"},
        "margin": {"l": 0, "r": 0, "t": 40, "b": 0}, "uirevision": "kincal",
        "meta": {"kincal": __version__, "bounds_mm": [np.round(lo, 3).tolist(), np.round(hi, 3).tolist()]},
    }
    arm = scene.arm
    if arm is not None:
        mesh_first = len(data)
        meshes = _mesh_traces(arm.meshes)
        data += meshes
        first = len(data)
        width = 4 if meshes else 7
        data.append({"type": "scatter3d", "name": "arm (stick figure)" if meshes else "arm", "mode": "lines+markers",
                     **_xyz(arm.points[0]), "line": {"color": "#34495e", "width": width},
                     "marker": {"size": 3, "color": "#34495e"}, "hoverinfo": "name"})
        which = [first]
        if arm.sight is not None:
            data.append({"type": "scatter3d", "name": "line of sight", "mode": "lines", **_xyz(arm.sight[0]),
                         "line": {"color": "#c0392b", "width": 3, "dash": "dash"}, "hoverinfo": "name"})
            which.append(first + 1)
        if len(arm.labels) > 1:
            steps = []
            for k, label in enumerate(arm.labels):
                parts = [_xyz(arm.points[k])] + ([_xyz(arm.sight[k])] if arm.sight is not None else [])
                steps.append({"method": "restyle", "label": label,
                              "args": [{c: [p[c] for p in parts] for c in "xyz"}, which]})
            layout["sliders"] = [{"active": 0, "steps": steps, "currentvalue": {"prefix": "arm at "},
                                  "pad": {"t": 10}, "len": 0.9, "x": 0.05}]
    fig = {"data": data, "layout": layout}
    if arm is not None and arm.meshes:
        fig["kincal_meshes"] = _mesh_poses(arm.meshes, mesh_first)
    return fig


def _mesh_traces(meshes) -> list[dict]:
    """The plotly.js ``mesh3d`` trace of each link mesh at the arm's first pose (one legend entry for all)."""
    out = []
    for k, m in enumerate(meshes):
        t = {"type": "mesh3d", "name": m.group, "text": m.name, **_xyz(m.world_vertices(0)),
             "i": m.faces[:, 0].tolist(), "j": m.faces[:, 1].tolist(), "k": m.faces[:, 2].tolist(),
             "color": m.color, "opacity": m.opacity, "flatshading": True, "hoverinfo": "text",
             "lighting": {"ambient": 0.55, "diffuse": 0.7, "specular": 0.15}, "legendgroup": m.group,
             "showlegend": k == 0}
        out.append(t)
    return out


def _mesh_poses(meshes, first: int) -> dict:
    """What the page's script needs to move the meshes with the slider: the mesh traces' indices, each
    mesh's vertices in its link frame (mm, 1 µm) and each link's pose at each slider step (the first
    three rows of the 4 × 4, row by row: rotation to 1e-7, translation to 1 µm)."""
    local = [np.round(m.vertices, 3).T.tolist() for m in meshes]
    K = len(meshes[0].poses)
    poses = []
    for k in range(K):
        step = []
        for m in meshes:
            T = m.poses[k][:3]
            step.append(np.concatenate([np.round(T[:, :3], 7), np.round(T[:, 3:], 3)], axis=1).reshape(-1).tolist())
        poses.append(step)
    return {"traces": list(range(first, first + len(meshes))), "local": local, "poses": poses}


_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="generator" content="kincal {version}"><title>{title}</title>
<style>body{{font-family:system-ui,sans-serif;margin:0;color:#1d232a}} #view{{width:100%;height:86vh}}
p.note{{margin:2px 12px;font-size:.85em;color:#4a5561}} p.warn{{color:#9a5b00}}</style>
<script>{plotly}</script></head><body>
<div id="view"></div>
{notes}
<p class="note">Drag to rotate, scroll to zoom, click a legend entry to show or hide it{slider}. Written by
kincal {version}; self-contained (plotly.js is embedded).</p>
<script>{meshes}
Plotly.newPlot("view", {figure}.data, {figure_layout}, {{responsive: true, displaylogo: false}}){then};
</script>
</body></html>
"""


#: Places the link meshes: each vertex (link frame) times its link's pose at the slider's step.
_MESH_SCRIPT = """
const kincalMeshes = BLOB;
function kincalPlace(k) {
  const out = {x: [], y: [], z: []};
  kincalMeshes.local.forEach(function (L, m) {
    const T = kincalMeshes.poses[k][m], n = L[0].length, x = new Array(n), y = new Array(n), z = new Array(n);
    for (let i = 0; i < n; i++) {
      const a = L[0][i], b = L[1][i], c = L[2][i];
      x[i] = T[0] * a + T[1] * b + T[2] * c + T[3];
      y[i] = T[4] * a + T[5] * b + T[6] * c + T[7];
      z[i] = T[8] * a + T[9] * b + T[10] * c + T[11];
    }
    out.x.push(x); out.y.push(y); out.z.push(z);
  });
  return out;
}
function kincalReady(gd) {
  gd.on("plotly_sliderchange", function (e) { Plotly.restyle(gd, kincalPlace(e.slider.active), kincalMeshes.traces); });
  return Plotly.restyle(gd, kincalPlace(0), kincalMeshes.traces);
}"""


def scene_html(scene: Scene) -> str:
    """The self-contained HTML page (plotly.js embedded) of ``scene``.

    Raises
    ------
    KincalError
        plotly is not installed.
    """
    js = _plotly_js()
    fig = figure_json(scene)
    dump = json.dumps(fig["data"], separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    lay = json.dumps(fig["layout"], separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    notes = "\n".join([f'<p class="note">{html.escape(n)}</p>' for n in scene.notes]
                      + [f'<p class="note warn">warning: {html.escape(w)}</p>' for w in scene.warnings])
    meshes = ""
    if "kincal_meshes" in fig:
        for t in fig["kincal_meshes"]["traces"]:  # the script places them (from the link frames): not twice
            fig["data"][t].update(x=[], y=[], z=[])
        dump = json.dumps(fig["data"], separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
        blob = json.dumps(fig["kincal_meshes"], separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
        meshes = _MESH_SCRIPT.replace("BLOB", blob)
    slider = "; the slider puts the arm in another pose" if "sliders" in fig["layout"] else ""
    return _PAGE.format(version=html.escape(__version__), title=html.escape(scene.title), plotly=js,
                        notes=notes, slider=slider, meshes=meshes, then=".then(kincalReady)" if meshes else "",
                        figure=f"{{data:{dump}}}", figure_layout=lay)


def _view_file(folder: Path, name: str, scene) -> str:
    write_scene(scene, folder / name)
    return name


def view_section(folder, scene_of, what: str, name: str = "view3d.html") -> list[str]:
    """A report's "3D view" section: ``scene_of()``'s page written as ``folder/name`` (with the report's figures,
    in a worker process where there is one) and a link to it; without plotly, a line saying how to get it.

    The page is a file of its own beside ``index.html``, which stays script-free, small and quick to
    open (plotly.js is ~4.8 MB: in a frame, a browser would load it with the report).

    Parameters
    ----------
    folder : path-like
        The report's folder.
    scene_of : callable
        Returns the :class:`Scene` (called only when plotly is there).
    what : str
        What the page shows (HTML-escaped here), after "The 3D view shows".
    name : str
        The page's file name.
    """
    body = ["<h2>3D view</h2>"]
    if importlib.util.find_spec("plotly") is None:
        return body + ['<p class="small">The interactive 3D view needs plotly: <code>pip install '
                       "'kincal[view]'</code> and write the report again (or <code>kincal view</code>).</p>"]
    scene = scene_of()
    name = _later(_view_file, Path(folder), name, scene, cost=2.0)
    warned = "".join(f'<p class="warn">3D view: {_e(w)}</p>' for w in scene.warnings)
    return body + [f'<p><a href="{_e(name)}"><b>Open the interactive 3D view</b></a> ({_e(name)} in this folder: '
                   "self-contained, works offline).</p>",
                   f'<p class="small">The 3D view shows {_e(what)}, in the robot base frame (mm); drag to rotate, '
                   "scroll to zoom. A page of its own: plotly.js (4.8 MB) loads only when it is opened.</p>"
                   + warned]


def write_scene(scene: Scene, path) -> Path:
    """Write :func:`scene_html` of ``scene`` to ``path`` (plain write: the caller stages it); returns the path."""
    path = Path(path)
    path.write_text(scene_html(scene), encoding="utf-8")
    return path
