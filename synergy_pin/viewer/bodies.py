"""The robot's bodies in the meshcat scene: its visual geometry, or a ball-and-stick skeleton.

Visual meshes load through pinocchio's ``MeshcatVisualizer`` (primitives,
.stl, .obj, .dae, and other formats from the triangles pinocchio loaded), with
two corrections so that meshcat's browser code draws every part of a link:
Collada files it would draw only in part go through
:func:`synergy_pin.viewer.collada.split_collada`, and OBJ files whose faces mix
attributes through :func:`synergy_pin.viewer.meshes.obj_for_meshcat`. A
geometry that still cannot be shown (its file unreadable, or not a mesh) is
left out with a RuntimeWarning naming it and its file. Robots without visual
geometry (or none that could be shown) get balls at the joints and sticks
along the links.
"""

from __future__ import annotations

import re
import warnings
from typing import Any, Callable, Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..robot import Robot
from .collada import split_collada
from .meshes import obj_for_meshcat

__all__ = ["Movers", "load_robot", "rgb_hex", "translation"]

#: pinocchio data (after forwardKinematics) -> [(node, 4x4 world placement)] of the nodes that move.
Movers = Callable[[Any], list[tuple[str, NDArray[np.float64]]]]


def translation(p: NDArray[np.float64]) -> NDArray[np.float64]:
    """4x4 homogeneous transform translating by ``p: (3,) [m]``."""
    T = np.eye(4)
    T[:3, 3] = p
    return T


def rgb_hex(rgb: Sequence[float]) -> int:
    """0xRRGGBB of an (r, g, b) colour in [0, 1] (extra components ignored)."""
    r, g, b = (int(round(255 * min(max(float(c), 0.0), 1.0))) for c in rgb[:3])
    return (r << 16) | (g << 8) | b


def load_robot(root: Any, robot: Robot, size: float) -> tuple[Movers, dict[str, list[float]]]:
    """Put the robot's geometry in the scene under ``root`` (a meshcat Visualizer node).

    ``size`` [m] scales the skeleton. Returns the movers (see :data:`Movers`)
    and the non-unit mesh scales by node.
    """
    shown: list[tuple[str, int]] = []
    scales: dict[str, list[float]] = {}
    vmodel = robot.visual_model
    if vmodel is not None and vmodel.ngeoms > 0:
        shown = _load_visuals(root, robot)
    if shown:
        vdata = pin.GeometryData(vmodel)
        m = robot.model

        def visual_moves(d: Any) -> list[tuple[str, NDArray[np.float64]]]:
            pin.updateGeometryPlacements(m, d, vmodel, vdata)
            return [(node, vdata.oMg[gid].homogeneous) for node, gid in shown]

        for node, gid in shown:
            scale = np.asarray(vmodel.geometryObjects[gid].meshScale, dtype=float).reshape(3)
            if not np.allclose(scale, 1.0):
                scales[node] = scale.tolist()
        return visual_moves, scales
    return _load_skeleton(root, robot, size), scales


def _visualizer_class() -> type:
    """pinocchio's MeshcatVisualizer, with OBJ files normalised on their way to meshcat."""
    import meshcat.geometry as mg
    from pinocchio.visualize import MeshcatVisualizer

    class Visualizer(MeshcatVisualizer):  # type: ignore[misc]
        def loadMeshFromFile(self, geometry_object: Any) -> Any:  # noqa: N802 - pinocchio's name
            if str(geometry_object.meshPath).lower().endswith(".obj"):
                # As ObjMeshGeometry.from_file does: meshcat 0.3.2's ObjMeshGeometry(text) raises a TypeError.
                return mg.MeshGeometry(obj_for_meshcat(geometry_object.meshPath), "obj")
            return super().loadMeshFromFile(geometry_object)

    return Visualizer


def _load_visuals(root: Any, robot: Robot) -> list[tuple[str, int]]:
    """Load visual geometry with pinocchio's MeshcatVisualizer; (node, geometry id) of those shown."""
    vmodel = robot.visual_model
    viz = _visualizer_class()(robot.model, None, vmodel)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "no get_image" and friends
        viz.initViewer(viewer=root)
    viz.viewerRootNodeName = "robot"
    viz.viewerVisualGroupName = "robot/visuals"
    viz.viewerCollisionGroupName = "robot/collisions"
    viz.viewerFramesGroupName = "robot/frames"
    viz.display_collisions = False
    viz.display_frames = False
    viz.display_visuals = True
    shown: list[tuple[str, int]] = []
    failed: list[str] = []
    for gid, obj in enumerate(vmodel.geometryObjects):
        node = viz.getViewerNodeName(obj, pin.GeometryType.VISUAL)
        parts = split_collada(obj.meshPath) if obj.meshPath.lower().endswith(".dae") else None
        if parts is not None:
            for i, part in enumerate(parts):
                root[node][f"part_{i}"].window.send(part.at(root[node][f"part_{i}"].path))
            shown.append((node, gid))
            continue
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            viz.loadViewerGeometryObject(obj, pin.GeometryType.VISUAL)
        if any(issubclass(w.category, UserWarning) and obj.name in str(w.message) for w in caught):
            mesh = f"mesh '{obj.meshPath}': " if obj.meshPath else ""
            failed.append(f"{obj.name} ({mesh}{_first_line(caught)})")
            continue
        shown.append((node, gid))
    if failed:
        more = f"; and {len(failed) - 5} more" if len(failed) > 5 else ""
        warnings.warn(
            f"the replay could not show {len(failed)} of {vmodel.ngeoms} visual geometries of "
            f"'{robot.source}': " + "; ".join(failed[:5]) + more,
            RuntimeWarning,
            stacklevel=5,  # replay()'s caller: replay -> build_scene -> load_robot -> _load_visuals
        )
    return shown


def _first_line(caught: list[Any]) -> str:
    for w in caught:
        text = " ".join(str(w.message).split())
        if text:
            return re.sub(r"^Error while loading geometry object: \S+ Error message: ", "", text)[:160]
    return "unknown error"


def _load_skeleton(root: Any, robot: Robot, size: float) -> Movers:
    """Balls at the joints and sticks along the links, for robots without visuals."""
    import meshcat.geometry as g

    m = robot.model
    joint_r = max(0.008, 0.025 * size)
    stick_r = 0.55 * joint_r
    ball_mat = g.MeshLambertMaterial(color=rgb_hex((0.15, 0.15, 0.15)))
    stick_mat = g.MeshLambertMaterial(color=rgb_hex((0.20, 0.45, 0.80)))
    hand_mat = g.MeshLambertMaterial(color=rgb_hex((0.90, 0.50, 0.15)))

    def stick(node: Any, vec: NDArray[np.float64]) -> None:
        length = float(np.linalg.norm(vec))
        if length < 1e-6:
            return
        # three.js cylinders run along their local y axis; rotate y onto vec.
        y = np.array([0.0, 1.0, 0.0])
        u = vec / length
        R = pin.Quaternion.FromTwoVectors(y, u).toRotationMatrix()
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = 0.5 * vec
        node.set_object(g.Cylinder(length, stick_r), stick_mat)
        node.set_transform(T)

    nodes = {j: f"skeleton/joint_{j}" for j in range(m.njoints)}
    root[nodes[0]]["base"].set_object(g.Sphere(1.3 * joint_r), ball_mat)
    for j in range(1, m.njoints):
        root[nodes[j]]["ball"].set_object(g.Sphere(joint_r), ball_mat)
        stick(root[nodes[m.parents[j]]][f"link_to_{j}"], np.asarray(m.jointPlacements[j].translation))
    ee = m.frames[robot.ee_frame_id]
    parent = int(ee.parentJoint)
    stick(root[nodes[parent]]["link_to_hand"], np.asarray(ee.placement.translation))
    hand = root[nodes[parent]]["hand"]
    hand.set_object(g.Sphere(joint_r), hand_mat)
    hand.set_transform(translation(np.asarray(ee.placement.translation)))

    def skeleton_moves(d: Any) -> list[tuple[str, NDArray[np.float64]]]:
        return [(nodes[j], d.oMi[j].homogeneous) for j in range(1, m.njoints)]

    return skeleton_moves
