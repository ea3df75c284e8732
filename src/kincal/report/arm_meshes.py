"""The arm's own shape in the 3D view: each URDF link's ``<visual>`` meshes at the poses the slider shows.

A robot read from a URDF keeps the file's path and its chain (``metadata['urdf']``,
``metadata['urdf_chain']``); :func:`urdf_link_meshes` reads the visuals of the links of that chain
(base link to tip link, and the links hanging from them on fixed joints) with
:func:`kincal.io.urdf_visuals.link_visuals` and poses each link with the **drawing model** — the
calibrated model for a calibration, the nominal one otherwise — at each of the poses.

Each link is rigid on one body of the chain: body 0 (before the first moving joint) or the body
moved by moving joint k. The body's frame in kincal's FK is the frame of the next joint before its
motion (:meth:`~kincal.kinematics.chain.Chain.joint_frames`), or the flange after the last joint.
The link's place on its body, ``C = B_k(0)⁻¹ · L(0)``, is taken from the URDF's nominal chain (its
POE model, :func:`kincal.io.urdf.urdf_model`, whose zero pose the URDF's link poses are); its pose
at ``q`` is then ``B_k(q) · C`` with ``B_k`` of the drawing model. A drawing model in another
convention than the URDF's POE (a DH-family calibration, say) frames each joint differently about
the same axis: that constant screw (rotation about and shift along the joint's z axis, measured at
zero joints) is taken out first.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..kinematics.transforms import inv_T

__all__ = ["LinkMesh", "body_frames", "urdf_link_meshes"]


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

    def world_vertices(self, k: int = 0) -> np.ndarray:
        """The vertices (V, 3) mm in the robot base frame at pose ``k``."""
        T = self.poses[k]
        return self.vertices @ T[:3, :3].T + T[:3, 3]


def body_frames(model, q_model) -> np.ndarray:
    """Frames (N, n + 1, 4, 4) of the chain's bodies: body 0 (the base side of joint 1), body k (moved by
    joint k: the frame of joint k + 1 before its motion; the flange for the last)."""
    q = np.atleast_2d(np.asarray(q_model, float))
    F = model.chain.joint_frames(q)
    flange = model.fk(q) @ inv_T(model.tool)
    return np.concatenate([F, flange[:, None]], axis=1)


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
    """The rotation about z and shift along z of a transform ``E`` (its other parts dropped)."""
    a = np.arctan2(E[1, 0], E[0, 0])
    S = np.eye(4)
    S[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
    S[2, 3] = E[2, 3]
    return S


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
    from ..errors import KincalError
    from ..io.urdf import read_urdf, select_chain, urdf_model, xacro_args_of
    from ..io.urdf_visuals import FACE_BUDGET, link_visuals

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
    B0 = body_frames(nominal, np.zeros((1, nominal.n_joints)))[0]
    B = body_frames(model, q)  # (K, n + 1, 4, 4)
    if type(model) is not type(nominal):
        D0 = body_frames(model, np.zeros((1, model.n_joints)))[0]
        fix = [_screw_about_z(inv_T(B0[k]) @ D0[k]) if k < nominal.n_joints else np.eye(4) for k in range(len(B0))]
    else:
        fix = [np.eye(4)] * len(B0)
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
