"""The replay's meshcat scene: robot, targets and hand paths, the animation, the framing and the camera.

Everything the replay draws lives under ``/meshcat/`` :data:`ROOT`. Each
reach's target is a small see-through sphere shown during that reach, and its
hand path a line (with dots) shown from the moment it starts.

The camera orbits the centre of the scene. meshcat 0.3.2 has no command to
move the orbit target, and pinocchio's ``setCameraTarget``/``setCameraPosition``
call methods this meshcat lacks (AttributeError), while three.js always looks at
the world origin. So the replay shifts the scene (and meshcat's grid and axes)
by minus its centre instead, and sets the camera's ``position`` and ``fov``
with plain ``set_property`` commands at the right distance. A planar arm is
seen along the normal of its plane (from above for an arm in the xy plane).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..robot import Robot
from .bodies import load_robot, rgb_hex, translation
from .plan import Plan

__all__ = ["ROOT", "PALETTE", "FOV_DEG", "build_scene", "play", "framing", "set_camera", "robot_size"]

#: meshcat node (under ``/meshcat``) holding everything the replay draws.
ROOT = "synergy_pin"
#: Vertical field of view given to meshcat's camera [deg] (its default, 75, distorts).
FOV_DEG = 40.0
#: Target/path colours, one per reach in turn; no blue or orange, which the bundled planar arm wears.
PALETTE = (
    (0.84, 0.15, 0.16),  # red
    (0.17, 0.63, 0.17),  # green
    (0.58, 0.40, 0.74),  # purple
    (0.09, 0.75, 0.81),  # cyan
    (0.89, 0.47, 0.76),  # pink
    (0.55, 0.34, 0.29),  # brown
    (0.74, 0.74, 0.13),  # olive
    (0.50, 0.50, 0.50),  # grey
)
_BACKGROUND_TOP = [0.98, 0.98, 0.98]
_BACKGROUND_BOTTOM = [0.80, 0.80, 0.82]


def robot_size(robot: Robot) -> float:
    """Sum of the joint-to-joint and last-joint-to-hand distances [m] (at least 0.1)."""
    m = robot.model
    total = sum(float(np.linalg.norm(m.jointPlacements[j].translation)) for j in range(1, m.njoints))
    total += float(np.linalg.norm(m.frames[robot.ee_frame_id].placement.translation))
    return max(total, 0.1)


def build_scene(vis: Any, robot: Robot, plan: Plan) -> Any:
    """Draw robot, targets and paths under /meshcat/ROOT of ``vis``; return the recorded animation."""
    import meshcat.geometry as g
    from meshcat.animation import Animation

    size = robot_size(robot)
    centre, radius = framing(robot, plan, size)
    root = vis[ROOT]
    shift = translation(-centre)
    root.set_transform(shift)
    vis["/Grid"].set_transform(shift)
    vis["/Axes"].set_transform(shift)
    vis["/Background"].set_property("top_color", _BACKGROUND_TOP)
    vis["/Background"].set_property("bottom_color", _BACKGROUND_BOTTOM)
    set_camera(vis, robot, radius)

    anim = Animation(default_framerate=plan.fps)
    movers, scales = load_robot(root, robot, size)

    # Targets and hand paths, one colour per reach. The target is a see-through
    # ball larger than a hand, so the hand shows inside it when the reach lands.
    ball = max(0.02, 0.05 * size)
    dot = max(0.01, 0.025 * size)  # three.js point sizes shrink with a narrow fov
    n_frames = plan.x.shape[0]
    for k in range(len(plan.paths)):
        colour = PALETTE[k % len(PALETTE)]
        tnode = root[f"targets/reach_{k}"]
        tnode["ball"].set_object(
            g.Sphere(ball), g.MeshLambertMaterial(color=rgb_hex(colour), opacity=0.55, transparent=True)
        )
        tnode.set_transform(translation(plan.targets[k]))
        pnode = root[f"paths/reach_{k}"]
        pts = np.ascontiguousarray(plan.paths[k].T, dtype=np.float32)  # (3, N+1)
        rgb = np.repeat(np.asarray(colour, dtype=np.float32)[:, None], pts.shape[1], axis=1)
        pnode["line"].set_object(g.Line(g.PointsGeometry(pts, rgb), g.LineBasicMaterial(vertexColors=True)))
        # Dots along the path keep it visible where WebGL draws lines 1 px wide.
        step = max(1, pts.shape[1] // 80)
        pnode["dots"].set_object(
            g.Points(g.PointsGeometry(pts[:, ::step], rgb[:, ::step]), g.PointsMaterial(size=dot))
        )
        start, end = plan.reach_start[k], plan.reach_end[k]
        # Static state = the last frame (see play()); the animation starts from frame 0.
        tnode.set_property("visible", k == len(plan.paths) - 1)
        pnode.set_property("visible", True)
        tkeys = {0: k == 0, start: True}
        if end + 1 < n_frames:
            tkeys[end + 1] = False
        tkeys.setdefault(n_frames - 1, end + 1 >= n_frames)
        pkeys = {0: k == 0, start: True, n_frames - 1: True}
        for frame_no, visible in sorted(tkeys.items()):
            with anim.at_frame(root, frame_no) as frame:
                frame[f"targets/reach_{k}"].set_property("visible", "boolean", bool(visible))
        for frame_no, visible in sorted(pkeys.items()):
            with anim.at_frame(root, frame_no) as frame:
                frame[f"paths/reach_{k}"].set_property("visible", "boolean", bool(visible))

    # The moving bodies: static pose of the last frame, then every frame.
    # Animation keys carry position and rotation only; mesh scales are set once.
    m = robot.model
    d = m.createData()
    qs = robot.to_pinocchio(plan.x)
    for i in range(n_frames):
        pin.forwardKinematics(m, d, qs[i])
        moves = movers(d)
        if i == n_frames - 1:
            for node, matrix in moves:
                scale = scales.get(node)
                root[node].set_transform(matrix if scale is None else matrix @ np.diag([*scale, 1.0]))
        with anim.at_frame(root, i) as frame:
            for node, matrix in moves:
                frame[node].set_transform(matrix)
                if i == 0 and node in scales:
                    frame[node].set_property("scale", "vector3", list(scales[node]))
    return anim


def play(vis: Any, anim: Any) -> None:
    """``vis.set_animation(anim)``, but filed after the whole scene.

    The server (and its static HTML) replays a scene in tree order, and
    ``set_animation`` sits at the root, so a browser would start the animation
    before loading the meshes, and a slow browser would finish it before then.
    Filed under a node of its own, created last, it comes after everything
    else. The browser ignores the path of an animation command. The static
    state of the scene is the last frame, so whatever order a browser ends up
    applying commands in, the scene rests where the animation ends.
    """
    from meshcat.commands import SetAnimation

    class _LastSetAnimation(SetAnimation):
        __slots__ = ()

        def lower(self) -> dict[str, Any]:
            data = super().lower()
            data["path"] = f"/{ROOT}_animation"
            return data

    vis.window.send(_LastSetAnimation(anim, play=True, repetitions=1))


def framing(robot: Robot, plan: Plan, size: float) -> tuple[NDArray[np.float64], float]:
    """Centre ``(3,) [m]`` and radius [m] of a sphere holding arm, paths and targets."""
    pts = np.concatenate([plan.joint_pos.reshape(-1, 3), np.concatenate(plan.paths), plan.targets])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = 0.5 * (lo + hi)
    pad = 0.05 + 0.1 * size  # geometry sticks out of the joint origins
    if robot.is_planar:
        axes = list(robot.task_axes)
        half = 0.5 * (hi - lo)[axes]
        radius = float(np.max(half)) + pad
    else:
        radius = 0.5 * float(np.linalg.norm(hi - lo)) + pad
    return centre, max(radius, 0.1)


def set_camera(vis: Any, robot: Robot, radius: float) -> None:
    """Place meshcat's default camera; it orbits the world origin (= the scene centre).

    The camera lives in ``/Cameras/default/rotated`` whose axes are three.js's
    y-up ones: world (x, y, z) is (x, z, -y) there. ``radius`` [m] is the
    radius of the sphere to keep in view (see :func:`framing`).
    """
    half_fov = np.radians(FOV_DEG / 2.0)
    if robot.is_planar:
        normal = ({0, 1, 2} - set(robot.task_axes)).pop()
        dist = radius / np.tan(half_fov) * 1.05
        world = np.zeros(3)
        if normal == 2:  # xy plane: from above, +y up on screen
            world[2] = dist
            world[1] = -1e-3 * dist  # exactly overhead would leave "up" undefined
        elif normal == 1:  # xz plane: from the front (-y), +z up
            world[1] = -dist
        else:  # yz plane: from +x, +z up
            world[0] = dist
    else:
        direction = np.array([1.0, -1.2, 0.8])
        direction /= np.linalg.norm(direction)
        world = direction * radius / np.sin(half_fov)
    local = [float(world[0]), float(world[2]), float(-world[1])]
    camera = vis["/Cameras/default/rotated/<object>"]
    vis["/Cameras/default"].set_transform(np.eye(4))
    camera.set_property("fov", FOV_DEG)
    camera.set_property("position", local)
