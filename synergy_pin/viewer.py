"""Browser replay of solved reaches with meshcat (an edge module: the core never imports it).

:func:`replay` plays one or several :class:`~synergy_pin.synergies.Solution`
reaches one after another in a single meshcat animation: the robot's visual
geometry (or a ball-and-stick skeleton when it has none), each reach's target
as a small coloured sphere shown during that reach, and the hand path of every
reach drawn as a line from the moment it starts.

Two outputs:

- live (``html_path=None``): a meshcat server on the loopback interface; the
  URL is printed and returned, and the animation plays when a browser opens
  it. The server runs until :func:`close` (or the end of the Python process);
- HTML (``html_path`` given): a single self-contained file (the meshcat
  viewer's JavaScript plus the scene and the animation, base64-packed) that
  works offline, written atomically. meshcat assembles that file in its
  server, so one runs on the loopback interface meanwhile and is stopped.

Visual meshes load through pinocchio's ``MeshcatVisualizer`` (primitives, .stl,
.obj, .dae). Collada files that meshcat 0.3.2's browser code would draw only
in part (a mesh with several materials inside a file of several meshes, as in
the UR and Panda arms) are split into one document per mesh first.

The camera orbits the centre of the scene. meshcat 0.3.2 has no command to
move the orbit target (pinocchio's ``setCameraTarget``/``setCameraPosition``
call methods this meshcat lacks), and three.js always looks at the world
origin, so the replay shifts the scene (and meshcat's grid and axes) by minus
its centre instead and puts the camera at the right distance. A planar arm is
seen along the normal of its plane (from above for an arm in the xy plane).
"""

from __future__ import annotations

import os
import re
import warnings
import webbrowser
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .exceptions import InvalidInputError
from .fileio import atomic_path
from .kinematics import ee_positions
from .robot import Robot
from .solver import Solution
from .trajectory import Trajectory

if TYPE_CHECKING:  # pragma: no cover
    import meshcat

__all__ = ["replay", "close", "PAUSE", "ROOT"]

#: Seconds the final pose of each reach is held before the next reach starts.
PAUSE = 0.5
#: meshcat node (under ``/meshcat``) holding everything the replay draws.
ROOT = "synergy_pin"

# Browsers draw at most a few hundred frames per second; more only bloats the file.
_MAX_FPS = 1000.0
# Vertical field of view given to meshcat's camera [deg] (its default, 75, distorts).
_FOV_DEG = 40.0
# Target/path colours; no blue or orange, which the bundled planar arm wears.
_PALETTE = (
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

# Live servers started by replay(), so close() can stop them.
_LIVE: list[Any] = []


# --------------------------------------------------------------------- public
def replay(
    robot: Robot,
    solutions: Solution | Sequence[Solution],
    html_path: str | os.PathLike[str] | None = None,
    *,
    fps: float = 30,
    open_browser: bool = False,
) -> str:
    """Replay solved reaches in a browser; return the viewer URL or the HTML file path.

    Parameters
    ----------
    robot:
        the robot the solutions were solved for.
    solutions:
        one :class:`~synergy_pin.synergies.Solution` or a list of them, played
        in sequence with a pause of :data:`PAUSE` seconds between reaches.
        Each shows ``sol.forward`` (the simulated, executed reach) when it was
        verified, else the planned ``sol.trajectory``.
    html_path:
        ``None`` starts a live meshcat server on 127.0.0.1, prints its URL and
        returns it. A path writes one standalone HTML file there (atomically)
        and returns the absolute path; an unwritable path raises
        :class:`~synergy_pin.exceptions.InvalidInputError` before any work.
    fps:
        animation frames per second of simulated time; the trajectories'
        samples are interpolated to this rate.
    open_browser:
        also open the result in the system's web browser.
    """
    sols = _check_solutions(robot, solutions)
    try:
        rate = float(fps)
    except (TypeError, ValueError):
        raise InvalidInputError(f"fps must be a number of frames per second, got {fps!r}") from None
    if not np.isfinite(rate) or rate <= 0 or rate > _MAX_FPS:
        raise InvalidInputError(
            f"fps must be a number of frames per second in (0, {_MAX_FPS:g}], got {fps!r}"
        )

    if html_path is None:
        plan = _plan(robot, sols, rate)
        vis = _start_server()
        try:
            anim = _build_scene(vis, robot, plan)
            _play(vis, anim)
        except BaseException:
            _stop_server(vis)
            raise
        _LIVE.append(vis)
        url = str(vis.url())
        print(f"synergy-pin replay: {url}", flush=True)
        if open_browser:
            webbrowser.open(url, new=2)
        return url

    target = _check_html_path(html_path)
    with atomic_path(target, suffix=".html") as tmp:  # creates the temp file: proves we may write
        plan = _plan(robot, sols, rate)
        vis = _start_server()
        try:
            anim = _build_scene(vis, robot, plan)
            _play(vis, anim)
            html = vis.static_html()
        finally:
            _stop_server(vis)
        tmp.write_text(html, encoding="utf-8")
        _make_readable(tmp)
    if open_browser:
        webbrowser.open(target.as_uri(), new=2)
    return str(target)


def close(url: str | None = None) -> int:
    """Stop the live meshcat servers :func:`replay` started (only the one at ``url`` if given).

    Returns the number of servers stopped.
    """
    stopped = 0
    for vis in list(_LIVE):
        if url is None or str(vis.url()) == url:
            _stop_server(vis)
            _LIVE.remove(vis)
            stopped += 1
    return stopped


# ----------------------------------------------------------------- validation
def _check_solutions(robot: Robot, solutions: Any) -> list[Solution]:
    if not isinstance(robot, Robot):
        raise InvalidInputError(f"robot must be a synergy_pin.Robot, got {type(robot).__name__}")
    if isinstance(solutions, Solution):
        sols = [solutions]
    else:
        try:
            sols = list(solutions)
        except TypeError:
            raise InvalidInputError(
                f"solutions must be a Solution or a list of them, got {type(solutions).__name__}"
            ) from None
    if not sols:
        raise InvalidInputError("no solutions to replay; give at least one Solution")
    for i, s in enumerate(sols):
        if not isinstance(s, Solution):
            raise InvalidInputError(f"solutions[{i}] is a {type(s).__name__}, not a Solution")
        traj = _trajectory_of(s)
        q = np.asarray(traj.q)
        if q.ndim != 3 or q.shape[0] < 1 or q.shape[2] != robot.nv:
            raise InvalidInputError(
                f"solutions[{i}] has joint trajectories of shape {q.shape}; expected "
                f"(1, N+1, {robot.nv}) for '{robot.source}': was it solved for another robot?"
            )
        if q.shape[1] < 2 or not np.all(np.isfinite(q)) or not np.all(np.isfinite(traj.t)):
            raise InvalidInputError(f"solutions[{i}] has a trajectory with fewer than 2 samples or non-finite values")
    return sols


def _check_html_path(html_path: str | os.PathLike[str]) -> Path:
    """Absolute target path, or InvalidInputError if it obviously cannot be written."""
    try:
        raw = os.fspath(html_path)
    except TypeError:
        raise InvalidInputError(f"html_path must be a file path, got {type(html_path).__name__}") from None
    if not isinstance(raw, str) or not raw.strip():
        raise InvalidInputError(f"html_path must be a non-empty file path, got {html_path!r}")
    target = Path(os.path.abspath(os.path.expanduser(raw)))
    if target.is_dir() or raw.endswith(("/", os.sep)):
        raise InvalidInputError(f"cannot write the replay to '{raw}': it is a folder; give a file name such as replay.html")
    parent = target.parent
    if not parent.is_dir():
        raise InvalidInputError(f"cannot write the replay to '{raw}': folder '{parent}' does not exist")
    if target.exists() and not target.is_file():
        raise InvalidInputError(f"cannot write the replay to '{raw}': it exists and is not a regular file")
    return target


def _make_readable(path: Path) -> None:
    """mkstemp makes 0600 files; give the HTML the usual permissions."""
    mask = os.umask(0)
    os.umask(mask)
    try:
        os.chmod(path, 0o666 & ~mask)
    except OSError:  # pragma: no cover - best effort
        pass


def _trajectory_of(sol: Solution) -> Trajectory:
    return sol.forward if sol.forward is not None else sol.trajectory


# ----------------------------------------------------------------------- plan
@dataclass
class _Plan:
    """Everything the scene needs, computed before meshcat is touched."""

    x: NDArray[np.float64]  # (F, nv) joint coordinates per animation frame
    reach_start: list[int]  # first frame of each reach
    reach_end: list[int]  # last frame of each reach (pause included)
    paths: list[NDArray[np.float64]]  # (N+1, 3) hand positions of each reach [m]
    targets: NDArray[np.float64]  # (M, 3) hand targets [m]
    joint_pos: NDArray[np.float64]  # (F, njoints, 3) joint origins per frame [m]
    fps: float


def _resample(traj: Trajectory, fps: float) -> NDArray[np.float64]:
    """Joint coordinates at ``fps`` frames per second of simulated time: (F, nv)."""
    t = np.asarray(traj.t, dtype=float)
    q = np.asarray(traj.q[0], dtype=float)
    T = float(t[-1] - t[0])
    n = int(np.floor(T * fps + 1e-9))
    times = t[0] + np.arange(n + 1) / fps
    if times[-1] < t[-1] - 1e-9:
        times = np.append(times, t[-1])
    return np.stack([np.interp(times, t, q[:, j]) for j in range(q.shape[1])], axis=1)


def _plan(robot: Robot, sols: list[Solution], fps: float) -> _Plan:
    hold = int(round(PAUSE * fps))
    chunks: list[NDArray[np.float64]] = []
    starts: list[int] = []
    ends: list[int] = []
    paths: list[NDArray[np.float64]] = []
    f = 0
    for i, s in enumerate(sols):
        traj = _trajectory_of(s)
        xs = _resample(traj, fps)
        if i < len(sols) - 1 and hold > 0:
            xs = np.concatenate([xs, np.repeat(xs[-1:], hold, axis=0)])
        starts.append(f)
        f += xs.shape[0]
        ends.append(f - 1)
        chunks.append(xs)
        paths.append(ee_positions(robot, np.asarray(traj.q[0], dtype=float)))
    x = np.concatenate(chunks)
    m = robot.model
    d = m.createData()
    qs = robot.to_pinocchio(x)
    joint_pos = np.empty((x.shape[0], m.njoints, 3))
    for k in range(x.shape[0]):
        pin.forwardKinematics(m, d, qs[k])
        for j in range(m.njoints):
            joint_pos[k, j] = d.oMi[j].translation
    targets = np.stack([np.asarray(s.ee_target, dtype=float).reshape(3) for s in sols])
    return _Plan(x, starts, ends, paths, targets, joint_pos, fps)


# ---------------------------------------------------------------------- scene
def _start_server() -> "meshcat.Visualizer":
    from contextlib import redirect_stdout
    from io import StringIO

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # meshcat 0.3.2 imports zmq.eventloop.ioloop
        try:
            import meshcat
        except ImportError:  # pragma: no cover - declared dependency
            raise ImportError("the browser replay needs meshcat: pip install meshcat") from None

    with redirect_stdout(StringIO()):  # meshcat prints its URL; replay() reports it itself
        return meshcat.Visualizer(zmq_url=None)


def _stop_server(vis: Any) -> None:
    window = getattr(vis, "window", None)
    proc = getattr(window, "server_proc", None)
    sock = getattr(window, "zmq_socket", None)
    if sock is not None:
        try:
            sock.close(linger=0)
        except Exception:  # pragma: no cover - best effort
            pass
    if proc is not None and proc.poll() is None:
        proc.kill()
        try:
            proc.wait(timeout=10)
        except Exception:  # pragma: no cover - best effort
            pass
    for stream in (getattr(proc, "stdout", None), getattr(proc, "stderr", None)):
        if stream is not None:
            stream.close()


def _translation(p: NDArray[np.float64]) -> NDArray[np.float64]:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _hex(rgb: Sequence[float]) -> int:
    r, g, b = (int(round(255 * min(max(float(c), 0.0), 1.0))) for c in rgb[:3])
    return (r << 16) | (g << 8) | b


def _robot_size(robot: Robot) -> float:
    """Sum of the joint-to-joint and last-joint-to-hand distances [m] (at least 0.1)."""
    m = robot.model
    total = sum(float(np.linalg.norm(m.jointPlacements[j].translation)) for j in range(1, m.njoints))
    total += float(np.linalg.norm(m.frames[robot.ee_frame_id].placement.translation))
    return max(total, 0.1)


def _build_scene(vis: Any, robot: Robot, plan: _Plan) -> Any:
    """Draw robot, targets and paths under /meshcat/ROOT and record the animation."""
    import meshcat.geometry as g
    from meshcat.animation import Animation

    size = _robot_size(robot)
    centre, radius = _framing(robot, plan, size)
    root = vis[ROOT]
    shift = _translation(-centre)
    root.set_transform(shift)
    vis["/Grid"].set_transform(shift)
    vis["/Axes"].set_transform(shift)
    vis["/Background"].set_property("top_color", _BACKGROUND_TOP)
    vis["/Background"].set_property("bottom_color", _BACKGROUND_BOTTOM)
    _set_camera(vis, robot, radius)

    anim = Animation(default_framerate=plan.fps)
    movers, scales = _load_robot(root, robot, size)

    # Targets and hand paths, one colour per reach. The target is a see-through
    # ball larger than a hand, so the hand shows inside it when the reach lands.
    ball = max(0.02, 0.05 * size)
    dot = max(0.01, 0.025 * size)  # three.js point sizes shrink with a narrow fov
    n_frames = plan.x.shape[0]
    for k in range(len(plan.paths)):
        colour = _PALETTE[k % len(_PALETTE)]
        tnode = root[f"targets/reach_{k}"]
        tnode["ball"].set_object(
            g.Sphere(ball), g.MeshLambertMaterial(color=_hex(colour), opacity=0.55, transparent=True)
        )
        tnode.set_transform(_translation(plan.targets[k]))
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
        # Static state = the last frame (see _play); the animation starts from frame 0.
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


def _play(vis: Any, anim: Any) -> None:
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


def _framing(robot: Robot, plan: _Plan, size: float) -> tuple[NDArray[np.float64], float]:
    """Centre [m] and radius [m] of a sphere holding arm, paths and targets."""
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


def _set_camera(vis: Any, robot: Robot, radius: float) -> None:
    """Place meshcat's default camera; it orbits the world origin (= the scene centre).

    The camera lives in ``/Cameras/default/rotated`` whose axes are three.js's
    y-up ones: world (x, y, z) is (x, z, -y) there.
    """
    half_fov = np.radians(_FOV_DEG / 2.0)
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
    camera.set_property("fov", _FOV_DEG)
    camera.set_property("position", local)


def _load_robot(root: Any, robot: Robot, size: float) -> tuple[Any, dict[str, list[float]]]:
    """Put the robot's geometry in the scene.

    Returns a function (pinocchio data after forwardKinematics) -> [(node, 4x4
    placement)] for the nodes that move, and the non-unit mesh scales by node.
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


def _load_visuals(root: Any, robot: Robot) -> list[tuple[str, int]]:
    """Load visual geometry with pinocchio's MeshcatVisualizer; (node, geometry id) of those shown."""
    from pinocchio.visualize import MeshcatVisualizer

    vmodel = robot.visual_model
    viz = MeshcatVisualizer(robot.model, None, vmodel)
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
        parts = _collada_parts(obj.meshPath) if obj.meshPath.lower().endswith(".dae") else None
        if parts is not None:
            for i, part in enumerate(parts):
                root[node][f"part_{i}"].window.send(part.at(root[node][f"part_{i}"].path))
            shown.append((node, gid))
            continue
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            viz.loadViewerGeometryObject(obj, pin.GeometryType.VISUAL)
        if any(issubclass(w.category, UserWarning) and obj.name in str(w.message) for w in caught):
            failed.append(f"{obj.name} ({_first_line(caught)})")
            continue
        shown.append((node, gid))
    if failed:
        warnings.warn(
            f"the replay could not show {len(failed)} of {vmodel.ngeoms} visual geometries of "
            f"'{robot.source}': " + "; ".join(failed[:5]),
            RuntimeWarning,
            stacklevel=4,
        )
    return shown


# ------------------------------------------------------------ Collada meshes
_COLLADA = "http://www.collada.org/2005/11/COLLADASchema"
_NS = "{" + _COLLADA + "}"
_PRIMITIVES = {_NS + t for t in ("triangles", "polylist", "polygons", "lines", "linestrips", "trifans", "tristrips")}
_NODE_CONTENT = {_NS + t for t in ("node", "instance_geometry", "instance_node", "instance_camera", "instance_light", "instance_controller")}


class _MeshFile:
    """A set_object command for one Collada document (meshcat's ``_meshfile_object``)."""

    def __init__(self, text: str, resources: dict[str, str]) -> None:
        import uuid

        self.text = text
        self.resources = resources
        self.uuid = str(uuid.uuid4())
        self.path: Any = None

    def at(self, path: Any) -> "_MeshFile":
        self.path = path
        return self

    def lower(self) -> dict[str, Any]:
        return {
            "type": "set_object",
            "path": self.path.lower(),
            "object": {
                "metadata": {"version": 4.5, "type": "Object"},
                "geometries": [],
                "materials": [],
                "object": {
                    "uuid": self.uuid,
                    "type": "_meshfile_object",
                    "format": "dae",
                    "data": self.text,
                    "resources": self.resources,
                    "matrix": np.eye(4).flatten().tolist(),
                },
            },
        }


def _collada_parts(path: str) -> list[_MeshFile] | None:
    """Split a Collada file that meshcat 0.3.2 would draw incompletely, else ``None``.

    meshcat's viewer merges the meshes of a .dae file into one geometry with one
    material per mesh; a mesh that has several materials itself (an array)
    then renders as nothing. The UR and Panda arms have such files (the UR5's
    shoulder shows only its blue cap). Each mesh instance becomes its own
    document here (the same scene chain and materials, only its geometry), so
    every part is drawn in its own colours. ``None`` keeps pinocchio's loader
    (files that are fine, or that use features this splitter does not handle).
    """
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError):
        return None
    if root.tag != _NS + "COLLADA" or root.find(f".//{_NS}instance_node") is not None:
        return None
    if root.find(f".//{_NS}instance_controller") is not None:
        return None
    lib_geom = root.find(_NS + "library_geometries")
    scenes = root.find(_NS + "library_visual_scenes")
    if lib_geom is None or scenes is None:
        return None
    scene = scenes.find(_NS + "visual_scene")
    ref = root.find(f"{_NS}scene/{_NS}instance_visual_scene")
    url = ref.get("url", "") if ref is not None else ""
    if url.startswith("#"):
        scene = next((v for v in scenes.findall(_NS + "visual_scene") if v.get("id") == url[1:]), scene)
    if scene is None:
        return None
    geometries = {g.get("id"): g for g in lib_geom.findall(_NS + "geometry")}

    # Every instance_geometry with the chain of nodes above it.
    instances: list[tuple[list[Any], Any]] = []

    def walk(node: Any, chain: list[Any]) -> None:
        for child in node:
            if child.tag == _NS + "instance_geometry":
                instances.append((chain, child))
            elif child.tag == _NS + "node":
                walk(child, chain + [child])

    walk(scene, [])

    def groups(inst: Any) -> int:
        g = geometries.get(inst.get("url", "").lstrip("#"))
        mesh = None if g is None else g.find(_NS + "mesh")
        return 0 if mesh is None else sum(1 for c in mesh if c.tag in _PRIMITIVES)

    if len(instances) < 2 or all(groups(inst) <= 1 for _, inst in instances):
        return None
    if any(inst.get("url", "").lstrip("#") not in geometries for _, inst in instances):
        return None

    def shallow(el: Any, keep: Any = None) -> Any:
        out = ET.Element(el.tag, el.attrib)
        out.text, out.tail = el.text, el.tail
        for c in el:
            if c.tag not in _NODE_CONTENT:
                out.append(c)
        if keep is not None:
            out.append(keep)
        return out

    # Write Collada elements unprefixed (three.js's loader looks tags up by bare name).
    ET.register_namespace("", _COLLADA)
    resources = _collada_resources(root, Path(path).parent)
    parts: list[_MeshFile] = []
    for chain, inst in instances:
        leaf = inst
        for node in reversed(chain):
            leaf = shallow(node, leaf)
        new_scene = shallow(scene, leaf)
        new_scenes = ET.Element(scenes.tag, scenes.attrib)
        new_scenes.append(new_scene)
        new_lib = ET.Element(lib_geom.tag, lib_geom.attrib)
        new_lib.append(geometries[inst.get("url").lstrip("#")])
        doc = ET.Element(root.tag, root.attrib)
        for child in root:
            doc.append(new_lib if child is lib_geom else new_scenes if child is scenes else child)
        text = ET.tostring(doc, encoding="unicode")
        parts.append(_MeshFile('<?xml version="1.0" encoding="utf-8"?>\n' + text, resources))
    return parts


def _collada_resources(root: Any, folder: Path) -> dict[str, str]:
    """Texture images of a Collada file as data URIs (as pinocchio's loader does)."""
    import base64
    import mimetypes

    out: dict[str, str] = {}
    for el in root.iter(_NS + "init_from"):
        ref = (el.text or "").strip()
        if not ref or ref in out or not Path(ref).suffix:
            continue
        file = Path(ref) if Path(ref).is_absolute() else folder / ref
        if file.is_file():
            mime = mimetypes.guess_type(file.name)[0] or "image/png"
            out[ref] = f"data:{mime};base64," + base64.b64encode(file.read_bytes()).decode()
    return out


def _first_line(caught: list[Any]) -> str:
    for w in caught:
        text = " ".join(str(w.message).split())
        if text:
            return re.sub(r"^Error while loading geometry object: \S+ Error message: ", "", text)[:160]
    return "unknown error"


def _load_skeleton(root: Any, robot: Robot, size: float) -> Any:
    """Balls at the joints and sticks along the links, for robots without visuals."""
    import meshcat.geometry as g

    m = robot.model
    joint_r = max(0.008, 0.025 * size)
    stick_r = 0.55 * joint_r
    ball_mat = g.MeshLambertMaterial(color=_hex((0.15, 0.15, 0.15)))
    stick_mat = g.MeshLambertMaterial(color=_hex((0.20, 0.45, 0.80)))
    hand_mat = g.MeshLambertMaterial(color=_hex((0.90, 0.50, 0.15)))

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
    hand.set_transform(_translation(np.asarray(ee.placement.translation)))

    def skeleton_moves(d: Any) -> list[tuple[str, NDArray[np.float64]]]:
        return [(nodes[j], d.oMi[j].homogeneous) for j in range(1, m.njoints)]

    return skeleton_moves
