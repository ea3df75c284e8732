"""The arm's own shape in the 3D view: each URDF link's ``<visual>`` meshes at the poses the slider shows.

A robot read from a URDF keeps the file's path and its chain (``metadata['urdf']``,
``metadata['urdf_chain']``); :func:`urdf_link_meshes` reads the visuals of the links of that chain
(base link to tip link, and the links hanging from them on fixed joints) with
:func:`kincal.io.urdf_visuals.link_visuals` and poses each link with the **drawing model** — the
calibrated model for a calibration, the nominal one otherwise — at each of the poses.

Each link is rigid on one body of the chain: body 0 (before the first moving joint) or the body
moved by moving joint k. The body's frame in kincal's FK is the next joint's frame before its
motion (:meth:`~kincal.kinematics.chain.Chain.joint_frames`), the flange for the last body. The
link's place on its body, ``C = B_k(0)⁻¹ · L(0)``, is taken from the URDF's nominal chain (its POE
model, :func:`kincal.io.urdf.urdf_model`, whose zero pose the URDF's link poses are); its pose at
``q`` is then ``B_k(q) · C`` with ``B_k`` of the drawing model. A drawing model in another
convention than the URDF's POE (a DH-family calibration, say) frames each joint otherwise about the
same axis (and a calibrated POE axis may turn the frame POE picks about it): that constant screw
(rotation about and shift along the joint's z axis, measured at zero joints) is taken out first.
In another convention the flange differs from the URDF's tip link by what the tool absorbs, so the
last body's frame is then the last joint's frame after its motion (which misses only the calibrated
change of the last joint's zero, about its own axis: two calibrations of one data set, POE and
Hayati-MDH, put the links of an IRB 2400 within 0.06 mm of each other, the last link within 1.1 mm,
where the flange and the target's tool share what the data see).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import KincalError
from ..io.urdf import read_urdf, select_chain, urdf_model, xacro_args_of
from ..io.urdf_visuals import FACE_BUDGET, cylinder_mesh, link_visuals
from ..kinematics.transforms import inv_T

__all__ = ["LinkMesh", "body_frames", "cylinder_link_meshes", "urdf_link_meshes"]


@dataclass(frozen=True, eq=False)
class LinkMesh:
    """One visual of a link: ``vertices`` (V, 3) mm in the link frame, ``faces`` (F, 3), and the link's
    pose in the robot base frame at each of the arm's ``K`` poses, ``poses`` (K, 4, 4) mm."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    poses: np.ndarray
    color: str = "#b0b7bf"
    opacity: float = 1.0
    group: str = "arm (URDF visuals)"  # the legend entry of the arm's meshes

    def world_vertices(self, k: int = 0) -> np.ndarray:
        """The vertices (V, 3) mm in the robot base frame at pose ``k``."""
        T = self.poses[k]
        return self.vertices @ T[:3, :3].T + T[:3, 3]


def body_frames(model, q_model, flange: bool = True) -> np.ndarray:
    """Frames (N, n + 1, 4, 4) of the chain's bodies in ``model``'s FK at ``q_model`` (N, n).

    Body 0 (the base side of joint 1) is joint 1's frame before its motion, body k < n (moved by
    joint k) joint k + 1's frame before its motion (both rigid on the body, their z axis the next
    joint's axis: :meth:`~kincal.kinematics.chain.Chain.joint_frames`); body n is the flange, or
    with ``flange=False`` joint n's frame after its motion (a turn about or shift along its z axis).
    """
    q = np.atleast_2d(np.asarray(q_model, float))
    F = model.chain.joint_frames(q)  # (N, n, 4, 4), each before its joint's motion
    if flange:
        last = model.fk(q) @ inv_T(model.tool)
    else:
        last = F[:, -1].copy()
        J = np.broadcast_to(np.eye(4), last.shape).copy()
        if model.joint_types[-1] == "R":
            c, s = np.cos(q[:, -1]), np.sin(q[:, -1])
            J[:, 0, 0], J[:, 0, 1], J[:, 1, 0], J[:, 1, 1] = c, -s, s, c
        else:
            J[:, 2, 3] = q[:, -1]
        last = last @ J
    return np.concatenate([F, last[:, None]], axis=1)


def _chain_links(doc, base: str, joints) -> dict[str, tuple[int, np.ndarray]]:
    """Link → (body index, pose at zero joints in the base link's frame) for the chain's links and the links
    below them on fixed joints only."""
    out = {base: (0, np.eye(4))}
    T, body = np.eye(4), 0
    for j in joints:
        T = T @ j.origin
        body += 1 if j.moving else 0
        out[j.child] = (body, T)
    children: dict[str, list] = {}
    for j in doc.joints.values():
        children.setdefault(j.parent, []).append(j)
    stack = list(out)
    while stack:
        ln = stack.pop()
        body, T = out[ln]
        for j in children.get(ln, ()):
            if j.type == "fixed" and j.child not in out:
                out[j.child] = (body, T @ j.origin)
                stack.append(j.child)
    return out


def _screw_about_z(E: np.ndarray) -> np.ndarray:
    """The rotation about z and shift along z of a transform ``E`` (its other parts dropped); when ``E`` turns
    z over (a convention that points the joint's axis the other way), that half turn about x kept too."""
    flip = np.diag([1.0, -1.0, -1.0, 1.0]) if E[2, 2] < 0 else np.eye(4)
    E = E @ flip
    a = np.arctan2(E[1, 0], E[0, 0])
    S = np.eye(4)
    S[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
    S[2, 3] = E[2, 3]
    return S @ flip


def urdf_link_meshes(robot, model, q_model, package_paths: dict | None = None,
                     face_budget: int | None = None) -> tuple[list[LinkMesh], list[str]]:
    """The visual meshes of ``robot``'s URDF chain posed by ``model`` at ``q_model`` (K, n), and warnings.

    Parameters
    ----------
    robot : Robot
        The nominal robot (its ``metadata`` names the URDF and chain); a robot not read from a URDF
        gives no meshes and no warning.
    model : KinematicModel
        The drawing model (robot base frame), the same joints as ``robot``'s model.
    q_model : (K, n) array
        Model joint values of the poses shown.
    package_paths : dict, optional
        ``package://`` name → directory.
    face_budget : int, optional
        Most triangles of all meshes (default :data:`kincal.io.urdf_visuals.FACE_BUDGET`).

    Returns
    -------
    meshes : list of LinkMesh
    warnings : list of str
        One per visual left out (then drawn as the stick figure alone), or one when the URDF itself
        cannot be read any more.
    """
    meta = getattr(robot, "metadata", None) or {}
    file = meta.get("urdf")
    if not file:
        return [], []
    try:
        doc = read_urdf(file, xacro_args_of(meta) if str(file).lower().endswith(".xacro") else None)
        base, _tip, joints = select_chain(doc, meta.get("urdf_chain"))
    except KincalError as exc:
        return [], [f"the arm is drawn as a stick figure: its URDF could not be read ({exc})"]
    links = _chain_links(doc, base, joints)
    visuals, warnings = link_visuals(doc.text, file, links, package_paths,
                                     FACE_BUDGET if face_budget is None else face_budget)
    if not visuals:
        return [], warnings
    nominal, _ = urdf_model(joints)
    q = np.atleast_2d(np.asarray(q_model, float))
    same = type(model) is type(nominal)  # else: the flanges differ (a tool absorbs it), joints by a screw
    B0 = body_frames(nominal, np.zeros((1, nominal.n_joints)), flange=same)[0]
    B = body_frames(model, q, flange=same)  # (K, n + 1, 4, 4)
    # A joint's frame is the model's choice about its axis (POE picks one from the axis alone, which a
    # calibrated axis may turn): measured at zero joints, taken out (the flange is no choice).
    D0 = body_frames(model, np.zeros((1, model.n_joints)), flange=same)[0]
    fix = [_screw_about_z(inv_T(B0[k]) @ D0[k]) for k in range(len(B0) - 1)]
    fix.append(np.eye(4) if same else _screw_about_z(inv_T(B0[-1]) @ D0[-1]))
    out = []
    for ln, vis in visuals.items():
        body, L0 = links[ln]
        C = inv_T(fix[body]) @ inv_T(B0[body]) @ L0
        poses = B[:, body] @ C
        for k, v in enumerate(vis):
            label = ln if len(vis) == 1 else f"{ln} ({k + 1})"
            src = v.source if v.source in ("box", "cylinder", "sphere") else Path(v.source).name
            out.append(LinkMesh(f"{label}: {src}", v.vertices, v.faces, poses, v.color, v.opacity))
    return out, warnings


def cylinder_link_meshes(model, q_model, radius: float | None = None) -> list[LinkMesh]:
    """A cylinder per link of any model (no URDF needed): from the base origin to joint 1's frame origin, from each
    joint frame's origin to the next one's and to the flange, posed at ``q_model`` (K, n) by ``model``.

    A joint frame's origin lies on the joint's axis, so it moves with the bodies on both sides of the
    joint: the segment between two successive origins is rigid on the body between them (body k,
    in its frame of :func:`body_frames`). ``radius`` defaults to 4 % of the arm's reach at zero
    joints (at least 10 mm); segments shorter than a millimetre are left out.
    """
    q = np.atleast_2d(np.asarray(q_model, float))
    zero = np.zeros((1, model.n_joints))
    F0 = model.chain.joint_frames(zero)[0]
    ends = [np.zeros(3), *F0[:, :3, 3], (model.fk(zero)[0] @ inv_T(model.tool))[:3, 3]]
    if radius is None:
        radius = max(10.0, 0.04 * float(np.linalg.norm(model.fk(zero)[0, :3, 3])))
    B0 = body_frames(model, zero)[0]
    B = body_frames(model, q)
    out = []
    for k in range(len(ends) - 1):
        a, b = ends[k], ends[k + 1]
        length = float(np.linalg.norm(b - a))
        if length < 1.0:
            continue
        v, f = cylinder_mesh(radius, length, 16)
        z = (b - a) / length
        x = np.cross(z, [1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0])
        x /= np.linalg.norm(x)
        R = np.stack([x, np.cross(z, x), z], axis=1)
        world = v @ R.T + 0.5 * (a + b)  # at zero joints
        # segment 0: the base origin to joint 1 (body 0); segment k: joint k to joint k + 1 or the flange (body k)
        local = (world - B0[k][:3, 3]) @ B0[k][:3, :3]
        out.append(LinkMesh(f"link {k}: cylinder", local, f, B[:, k], group="arm (link cylinders)"))
    return out
