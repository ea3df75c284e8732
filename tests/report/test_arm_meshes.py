"""The arm drawn from the URDF's own visuals (kincal.io.urdf_visuals, kincal.report.arm_meshes) in the 3D view.

A toy three-joint URDF is written here with a box, a cylinder, a sphere and tiny binary STL
tetrahedra (one relative to the URDF, one through ``package://``, one missing). The reference for
where each visual goes is yourdfpy (its own URDF parser and scene graph: the link's transform, the
visual's origin and the mesh scale), the STL's vertices are the ones the test wrote, and the page
is read back with lxml and json (and its placing script run in Node.js where it is installed).
"""

from __future__ import annotations

import json
import re
import shutil
import struct
import subprocess

import numpy as np
import pytest

from kincal.cli import main
from kincal.io.urdf import robot_from_urdf
from kincal.io.urdf_visuals import box_mesh, cylinder_mesh, decimate, resolve_mesh_path, sphere_mesh
from kincal.report.arm_meshes import urdf_link_meshes
from kincal.report.scene import plan_scene

lxml_html = pytest.importorskip("lxml.html")
yourdfpy = pytest.importorskip("yourdfpy")

#: A tetrahedron (m) and its outward triangles.
TET = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.05, 0], [0, 0, 0.2]])
TET_FACES = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]


def write_stl(path, vertices=TET, faces=TET_FACES) -> None:
    """A binary STL (80-byte header, count, 50 bytes a triangle) of ``vertices[faces]``."""
    tris = np.asarray(vertices, float)[np.asarray(faces)]
    with open(path, "wb") as f:
        f.write(b"kincal test".ljust(80, b"\0") + struct.pack("<I", len(tris)))
        for t in tris:
            f.write(struct.pack("<12fH", 0, 0, 0, *t.ravel(), 0))


_JOINT = ('<joint name="{n}" type="revolute"><parent link="{p}"/><child link="{c}"/><origin xyz="{xyz}" '
          'rpy="{rpy}"/><axis xyz="{axis}"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>')

TOY = f"""<robot name="toy">
<material name="blue"><color rgba="0 0 1 1"/></material>
<link name="base_link"><visual><origin xyz="0 0 0.05"/><geometry><box size="0.2 0.2 0.1"/></geometry>
<material name="blue"/></visual></link>
<link name="l1"><visual><origin xyz="0 0 0.15" rpy="0 0 0.3"/><geometry><cylinder radius="0.05" length="0.3"/>
</geometry></visual></link>
<link name="l2"><visual><origin xyz="0.1 0 0" rpy="0.1 0.2 0.3"/><geometry>
<mesh filename="../meshes/tet.stl" scale="2 1 1"/></geometry></visual></link>
<link name="l3"><visual><origin xyz="0.05 0 0"/><geometry><mesh filename="package://mypkg/meshes/tet.stl"/></geometry>
</visual><visual><geometry><mesh filename="package://mypkg/meshes/missing.stl"/></geometry></visual></link>
<link name="tool0"><visual><geometry><sphere radius="0.02"/></geometry></visual></link>
{_JOINT.format(n="j1", p="base_link", c="l1", xyz="0 0 0.1", rpy="0 0 0", axis="0 0 1")}
{_JOINT.format(n="j2", p="l1", c="l2", xyz="0 0.05 0.3", rpy="1.5707963 0 0", axis="0 0 1")}
{_JOINT.format(n="j3", p="l2", c="l3", xyz="0.4 0 0", rpy="0 0 0.2", axis="0 1 0")}
<joint name="jt" type="fixed"><parent link="l3"/><child link="tool0"/><origin xyz="0.2 0 0" rpy="0 1.5707963 0"/></joint>
</robot>"""


@pytest.fixture
def toy(tmp_path):
    """(robot, URDF path, package directory) of the toy arm in a ROS-like workspace."""
    (tmp_path / "meshes").mkdir()
    (tmp_path / "urdf").mkdir()
    pkg = tmp_path / "src" / "mypkg"
    (pkg / "meshes").mkdir(parents=True)
    write_stl(tmp_path / "meshes" / "tet.stl")
    write_stl(pkg / "meshes" / "tet.stl")
    urdf = tmp_path / "urdf" / "arm.urdf"
    urdf.write_text(TOY)
    return robot_from_urdf(urdf), urdf, pkg


def _q(robot, n=6, seed=1):
    return np.random.default_rng(seed).uniform(-2.0, 2.0, (n, robot.n_joints))


def _reference(urdf, link, q, scale, names=("j1", "j2", "j3")) -> list[np.ndarray]:
    """yourdfpy's placing of the tetrahedron of ``link``: base_T_link(q) · origin · diag(scale) · TET, mm."""
    u = yourdfpy.URDF.load(str(urdf), load_meshes=False, build_scene_graph=True)
    origin = np.asarray(u.link_map[link].visuals[0].origin, float)
    out = []
    for qi in q:
        u.update_cfg(dict(zip(names, qi)))
        T = np.asarray(u.get_transform(link, "base_link"), float) @ origin
        out.append(1000.0 * ((TET.astype(np.float32) * scale) @ T[:3, :3].T + T[:3, 3]))  # STL holds float32
    return out


def _same_points(a, b, tol=1e-6) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and np.abs(np.sort(a, axis=0) - np.sort(b, axis=0)).max() < tol and all(
        np.linalg.norm(b - p, axis=1).min() < tol for p in a)


def _page_data(path) -> list:
    """The plotly.js traces of a view page, read with lxml and json."""
    script = list(lxml_html.fromstring(path.read_text(encoding="utf-8")).iter("script"))[-1].text
    return json.loads(re.search(r"Plotly\.newPlot\(\"view\", \{data:(.*)\}\.data, ", script, re.S).group(1))


def test_stl_vertices_are_where_yourdfpy_puts_them(toy):
    robot, urdf, pkg = toy
    q = _q(robot)
    meshes, warnings = urdf_link_meshes(robot, robot.model, q, {"mypkg": str(pkg)})
    by = {m.name.split(":")[0]: m for m in meshes}
    assert set(by) == {"base_link", "l1", "l2", "l3", "tool0"}
    for link, key, scale in (("l2", "l2", (2, 1, 1)), ("l3", "l3", (1, 1, 1))):
        ref = _reference(urdf, link, q, np.array(scale, float))
        assert len(by[key].vertices) == 4 and len(by[key].faces) == 4
        for k in range(len(q)):
            assert _same_points(by[key].world_vertices(k), ref[k], 1e-6), (link, k)
    # The tip link (on a fixed joint) follows kincal's flange, the tool the identity.
    T = robot.model.fk(q)
    assert np.abs(by["tool0"].poses - T).max() < 1e-9
    assert len(warnings) == 1 and "missing.stl" in warnings[0] and "no such file" in warnings[0]


def test_primitives_box_corners_cylinder_and_sphere(toy):
    robot, _, pkg = toy
    meshes, _ = urdf_link_meshes(robot, robot.model, np.zeros((1, 3)), {"mypkg": str(pkg)})
    by = {m.name.split(":")[0]: m for m in meshes}
    box = by["base_link"]
    corners = np.array([[x, y, z] for x in (-100, 100) for y in (-100, 100) for z in (0, 100)], float)
    assert _same_points(box.world_vertices(0), corners, 1e-9)
    assert box.color == "#0000ff" and len(box.faces) == 12
    # Every box triangle is a face's half: its three corners share one coordinate at ±.
    tri = box.vertices[box.faces]
    assert all(any(np.ptp(t[:, c]) == 0 for c in range(3)) for t in tri)
    cyl = by["l1"].world_vertices(0)  # radius 50, from z = 100 to 400 mm on the base z axis
    assert np.allclose(np.hypot(cyl[:, 0], cyl[:, 1])[np.hypot(cyl[:, 0], cyl[:, 1]) > 1], 50.0)
    assert cyl[:, 2].min() == pytest.approx(100.0) and cyl[:, 2].max() == pytest.approx(400.0)
    sph = by["tool0"]
    assert np.allclose(np.linalg.norm(sph.vertices, axis=1), 20.0)
    # Closed, consistently wound primitives: the divergence theorem gives the solid's volume.
    for (v, f), volume in ((box_mesh([1, 2, 3]), 6.0), (cylinder_mesh(1.0, 2.0, 400), 2 * np.pi),
                           (sphere_mesh(1.0, 80, 160), 4 / 3 * np.pi)):
        t = v[f]
        assert np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6 == pytest.approx(volume, rel=2e-3)


def test_page_places_the_meshes_at_every_slider_pose(toy, tmp_path):
    from kincal.report.view3d import figure_json, scene_html

    robot, _, pkg = toy
    scene = plan_scene(robot, _q(robot, 5), package_paths={"mypkg": str(pkg)})
    assert len(scene.warnings) == 1 and "missing.stl" in scene.warnings[0]
    fig = figure_json(scene)
    page = scene_html(scene)
    doc = lxml_html.fromstring(page)
    script = list(doc.iter("script"))[-1].text
    blob = json.loads(re.search(r"const kincalMeshes = (\{.*?\});\n", script, re.S).group(1))
    data = json.loads(re.search(r"Plotly\.newPlot\(\"view\", \{data:(.*)\}\.data, (.*), \{responsive", script,
                                re.S).group(1))
    meshes = scene.arm.meshes
    assert blob["traces"] == [i for i, t in enumerate(data) if t["type"] == "mesh3d"] and len(meshes) == 5
    assert len(blob["poses"]) == len(scene.arm.labels) == 5
    for m, t, local in zip(meshes, blob["traces"], blob["local"]):
        assert data[t]["x"] == [] and data[t]["text"] == m.name  # placed by the script, not written twice
        assert np.allclose(np.array(local).T, m.vertices, atol=1e-3)
        assert fig["data"][t]["i"] == m.faces[:, 0].tolist()
        assert np.allclose(np.c_[fig["data"][t]["x"], fig["data"][t]["y"], fig["data"][t]["z"]],
                           m.world_vertices(0), atol=1e-3)
    for k in range(5):
        for m, local, T in zip(meshes, blob["local"], blob["poses"][k]):
            T = np.array(T).reshape(3, 4)
            assert np.allclose(np.array(local).T @ T[:, :3].T + T[:, 3], m.world_vertices(k), atol=2e-3)
    assert "warning: arm.urdf: link &#x27;l3&#x27; visual 2" in page or "warning: arm.urdf: link 'l3' visual 2" in page
    node = shutil.which("node")
    if node is not None:  # the page's own script, run on its own data
        js = script.split("Plotly.newPlot")[0] + "\nconsole.log(JSON.stringify([0, 1, 2, 3, 4].map(kincalPlace)));"
        out = json.loads(subprocess.run([node, "-e", js], capture_output=True, text=True, timeout=30,
                                        check=True).stdout)
        for k in range(5):
            for j, m in enumerate(meshes):
                got = np.c_[out[k]["x"][j], out[k]["y"][j], out[k]["z"][j]]
                assert np.allclose(got, m.world_vertices(k), atol=2e-3)


def test_a_calibrated_arm_moves_its_links_with_the_calibration(toy, tmp_path):
    """A DH-family drawing model frames each joint otherwise about the same axis: the screw is taken out, so
    the links sit where the nominal POE puts them when the drawing model is the nominal one converted."""
    from kincal.kinematics.convert import convert

    robot, _, pkg = toy
    q = _q(robot)
    ref, _ = urdf_link_meshes(robot, robot.model, q, {"mypkg": str(pkg)})
    mdh = convert(robot.model, "hayati-mdh")
    got, _ = urdf_link_meshes(robot, mdh, q, {"mypkg": str(pkg)})
    for a, b in zip(ref, got):
        assert np.abs(a.poses - b.poses).max() < 1e-6, a.name


def test_two_calibrations_of_one_data_set_draw_the_links_alike(tmp_path):
    """POE (the URDF's own convention) and Hayati-MDH calibrations of the same IRB 2400 measurements: each link
    (a box on every link of tests/reference/abb_irb2400.urdf) in nearly the same place; the tip link on the POE
    calibration's flange."""
    from kincal.calibration.calibrate import calibrate
    from kincal.report.scene import calibration_scene
    from kincal.sim.simulate import simulate_sets
    from tests.paths import REFERENCE

    box = ('<link name="{}"><visual><origin xyz="0.01 0.02 0.03" rpy="0.1 0.2 0.3"/><geometry>'
           '<box size="0.1 0.05 0.02"/></geometry></visual></link>')
    text = re.sub(r'<link name="([^"]+)"/>', lambda m: box.format(m[1]), (REFERENCE / "abb_irb2400.urdf").read_text())
    (tmp_path / "irb.urdf").write_text(text)
    robot = robot_from_urdf(tmp_path / "irb.urdf")
    (meas,), _ = simulate_sets(robot, [30], seed=3)
    cals = {m: calibrate(robot, meas, method=m) for m in ("poe", "zrm-mdh")}
    scenes = {m: calibration_scene(c, meas) for m, c in cals.items()}
    a = {x.name: x for x in scenes["poe"].arm.meshes}
    b = {x.name: x for x in scenes["zrm-mdh"].arm.meshes}
    assert set(a) == set(b) and len(a) == 9 and scenes["poe"].warnings == []
    for name in a:
        tol = 1.5 if name.startswith(("link_6", "tool0")) else 0.1
        assert np.abs(a[name].poses[:, :3, 3] - b[name].poses[:, :3, 3]).max() < tol, name
    poe = cals["poe"].robot.model
    flange = poe.fk(cals["poe"].nominal_robot.model_measurements(meas).q) @ np.linalg.inv(poe.tool)  # 30 ≤ 120
    assert np.abs(a["tool0: box"].poses - flange).max() < 1e-9
    # A CAL.json keeps the URDF's path: kincal view draws the same links from it (the arm at zero joints).
    from kincal.io.calfile import save_calibration

    save_calibration(cals["zrm-mdh"], tmp_path / "cal.json")
    assert main(["view", str(tmp_path / "cal.json"), "-o", str(tmp_path / "v.html")]) == 0
    assert [t["text"] for t in _page_data(tmp_path / "v.html") if t["type"] == "mesh3d"] == list(b)


def test_cylinders_per_link_for_a_built_in_robot(tmp_path, capsys):
    """``--arm cylinders``: each link's cylinder runs along the stick figure's segment at every pose."""
    from kincal.report.scene import stick_points
    from kincal.robots import load_robot

    robot = load_robot("staubli-tx60")
    qc = np.random.default_rng(4).uniform(0.5 * robot.limits[:, 0], 0.5 * robot.limits[:, 1], (4, 6))
    q = robot.to_model_joints(qc)
    scene = plan_scene(robot, qc, meshes="cylinders")
    stick = stick_points(robot.model, q)  # base, joints 1..6, flange, target
    meshes = scene.arm.meshes
    # (coincident frame origins, as the TX60's wrist, make no cylinder)
    assert scene.warnings == [] and 3 <= len(meshes) <= 8 and all(m.group == "arm (link cylinders)" for m in meshes)
    radius = max(10.0, 0.04 * float(np.linalg.norm(robot.model.fk(np.zeros((1, 6)))[0, :3, 3])))
    for m in meshes:
        k = int(m.name.split()[1].rstrip(":"))
        for j in range(len(q)):
            a, b = stick[j, k], stick[j, k + 1]
            axis = (b - a) / np.linalg.norm(b - a)
            w = m.world_vertices(j) - a
            along = w @ axis
            assert np.allclose(np.linalg.norm(w - np.outer(along, axis), axis=1)[np.abs(along) > 1e-6].max(),
                               radius, atol=1e-6) or np.linalg.norm(b - a) < 1.0
            assert along.min() > -1e-6 and along.max() < np.linalg.norm(b - a) + 1e-6
    assert plan_scene(robot, qc).arm.meshes == ()  # a built-in robot: no URDF, no meshes by default
    np.savetxt(tmp_path / "p.csv", np.rad2deg(qc), delimiter=",", header="q1,q2,q3,q4,q5,q6", comments="")
    assert main(["view", str(tmp_path / "p.csv"), "--robot", "staubli-tx60", "--arm", "cylinders", "-o",
                 str(tmp_path / "v.html")]) == 0
    capsys.readouterr()
    assert {t["name"] for t in _page_data(tmp_path / "v.html") if t["type"] == "mesh3d"} == {"arm (link cylinders)"}


def test_decimation_keeps_the_budget_and_the_shape():
    v, f = sphere_mesh(100.0, 150, 300)
    assert len(f) > 80_000
    dv, df = decimate(v, f, 5_000)
    assert 1_000 < len(df) <= 5_000 and df.max() < len(dv)
    r = np.linalg.norm(dv, axis=1)
    assert r.max() <= 100.0 + 1e-9 and r.min() > 97.0  # cluster means: just inside the sphere
    same = decimate(v[:10], np.array([[0, 1, 2]]), 12)
    assert len(same[1]) == 1


def test_the_face_budget_is_shared_over_the_visuals(toy):
    robot, _, pkg = toy
    meshes, _ = urdf_link_meshes(robot, robot.model, np.zeros((1, 3)), {"mypkg": str(pkg)}, face_budget=60)
    assert sum(len(m.faces) for m in meshes) <= 60 + 12 * len(meshes)


def test_mesh_paths_resolve_and_bad_ones_are_warned(toy, tmp_path, monkeypatch):
    robot, urdf, pkg = toy
    assert resolve_mesh_path("../meshes/tet.stl", str(urdf))[0] == (urdf.parent / "../meshes/tet.stl").resolve() \
        or resolve_mesh_path("../meshes/tet.stl", str(urdf))[0].resolve() == tmp_path / "meshes" / "tet.stl"
    assert resolve_mesh_path(f"file://{pkg}/meshes/tet.stl", str(urdf))[0] == pkg / "meshes" / "tet.stl"
    assert resolve_mesh_path("package://mypkg/meshes/tet.stl", str(urdf), {"mypkg": str(pkg)})[0] == \
        (pkg / "meshes" / "tet.stl").resolve()
    path, why = resolve_mesh_path("package://mypkg/../../../etc/passwd", str(urdf), {"mypkg": str(pkg)})
    assert path is None and "leaves the package directory" in why
    path, why = resolve_mesh_path("package://nopkg/a.stl", str(urdf), {})
    assert path is None and "unknown package 'nopkg'" in why and "--package-path nopkg=DIR" in why
    path, why = resolve_mesh_path("http://example.com/a.stl", str(urdf))
    assert path is None and "http://" in why
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "src"))
    assert resolve_mesh_path("package://mypkg/meshes/tet.stl", str(urdf))[0] == (pkg / "meshes" / "tet.stl").resolve()


def test_obj_and_dae_meshes_and_the_dae_unit(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    pytest.importorskip("collada")
    from kincal.io.urdf_visuals import link_visuals

    (tmp_path / "tet.obj").write_text("".join(f"v {x} {y} {z}\n" for x, y, z in TET)
                                      + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in TET_FACES))
    dae = trimesh.exchange.dae.export_collada(trimesh.Trimesh(TET * 1000.0, TET_FACES, process=False)).decode()
    (tmp_path / "tet.dae").write_text(dae.replace("<up_axis>", '<unit meter="0.001" name="millimeter"/><up_axis>'))
    text = ('<robot name="r"><link name="a"><visual><geometry><mesh filename="tet.obj"/></geometry></visual>'
            '<visual><geometry><mesh filename="tet.dae"/></geometry></visual></link></robot>')
    vis, warnings = link_visuals(text, str(tmp_path / "r.urdf"), ["a"])
    assert warnings == [] and len(vis["a"]) == 2
    for v in vis["a"]:
        assert _same_points(v.vertices, 1000.0 * TET, 1e-6), v.source


def test_kincal_view_warns_and_falls_back_to_the_stick_figure(toy, tmp_path, capsys):
    robot, urdf, pkg = toy
    np.savetxt(tmp_path / "plan.csv", np.rad2deg(_q(robot, 3)), delimiter=",", header="q1,q2,q3", comments="",
               fmt="%.5f")
    out = tmp_path / "v.html"
    assert main(["view", str(tmp_path / "plan.csv"), "--robot", str(urdf), "-o", str(out)]) == 0
    err = capsys.readouterr().err
    # Without --package-path: both package:// meshes are warned about, the rest is drawn.
    assert err.count("warning:") == 2 and "unknown package 'mypkg'" in err
    data = _page_data(out)
    assert sum(t["type"] == "mesh3d" for t in data) == 4 and any(t["name"] == "arm (stick figure)" for t in data)
    assert main(["view", str(tmp_path / "plan.csv"), "--robot", str(urdf), "-o", str(out), "--arm", "stick"]) == 0
    assert capsys.readouterr().err == ""
    data = _page_data(out)
    assert not any(t["type"] == "mesh3d" for t in data)
    assert main(["view", str(tmp_path / "plan.csv"), "--robot", str(urdf), "-o", str(out), "--package-path",
                 f"mypkg={pkg}"]) == 0
    assert capsys.readouterr().err.count("warning:") == 1


def test_a_mesh_with_nan_vertices_keeps_its_finite_triangles(tmp_path, monkeypatch):
    import kincal.io.urdf_visuals as uv

    v = np.array([[0, 0, 0], [1, 0, 0], [np.nan, 0, 0], [0, 1, 0.0]])
    monkeypatch.setattr(uv, "_load_mesh", lambda path: (v, np.array([[0, 1, 3], [0, 2, 3]])))
    (tmp_path / "x.stl").write_bytes(b"-")
    text = '<robot name="r"><link name="a"><visual><geometry><mesh filename="x.stl"/></geometry></visual></link></robot>'
    vis, warnings = uv.link_visuals(text, str(tmp_path / "r.urdf"), ["a"], face_budget=12)
    (got,) = vis["a"]
    assert warnings == [] and np.isfinite(got.vertices).all() and len(got.vertices) == 3
    assert _same_points(got.vertices[got.faces[0]], 1000.0 * v[[0, 1, 3]])
