"""Draw an exported run as Foxglove's 3D panel draws it, from the MCAP file alone.

    python docs/foxglove_view.py run.mcap docs/img/foxglove_valve.png [--at SECONDS]

The robot is the URDF of ``/robot_description``, each link placed where the
``/tf`` and ``/tf_static`` tree puts it at the chosen time (the latest
transform of each frame at or before it, as a tf buffer answers); the joint
angles PyBullet is given come from ``/cogskills/joint_states`` and the base
from ``world -> vehicle``, and the script checks that PyBullet's forward
kinematics lands every link on its tf pose.  Drawn as well, as the 3D panel's
default settings show them: the grid in the world's z = 0 plane below the
robot, the axes of every frame, the target (``/cogskills/target``) and the
tool tip's path so far.  PyBullet's TinyRenderer draws the picture (DIRECT
mode, no display).  By default the time is 3 s into the manipulation phase
(``/cogskills/phase``).
"""

from __future__ import annotations

import argparse
import io
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from scipy.spatial.transform import Rotation

BACKGROUND = (21, 21, 26)  # Foxglove's dark 3D background


def _ns(h: Any) -> int:
    return int(h.stamp.sec) * 1_000_000_000 + int(h.stamp.nanosec)


def _matrix(tr: Any) -> np.ndarray:
    q, p = tr.rotation, tr.translation
    m = np.eye(4)
    m[:3, :3] = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
    m[:3, 3] = [p.x, p.y, p.z]
    return m


def read(path: Path) -> dict[str, list[tuple[int, Any]]]:
    """Every message of the topics drawn, ``(log time ns, decoded)`` in time order."""
    wanted = {
        "/robot_description",
        "/tf",
        "/tf_static",
        "/cogskills/joint_states",
        "/cogskills/target",
        "/cogskills/phase",
    }
    got: dict[str, list[tuple[int, Any]]] = {t: [] for t in wanted}
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _, channel, message, msg in reader.iter_decoded_messages(topics=sorted(wanted)):
            got[channel.topic].append((message.log_time, msg))
    return got


def tree_at(got: dict[str, list[tuple[int, Any]]], ns: int) -> dict[str, tuple[str, np.ndarray]]:
    """``child -> (parent, transform)``: the latest transform of each frame at or before ``ns``."""
    edges: dict[str, tuple[str, np.ndarray]] = {}
    for topic in ("/tf_static", "/tf"):
        for _, msg in got[topic]:
            for tr in msg.transforms:
                if topic == "/tf_static" or _ns(tr.header) <= ns:
                    edges[tr.child_frame_id] = (tr.header.frame_id, _matrix(tr.transform))
    return edges


def in_world(edges: dict[str, tuple[str, np.ndarray]], frame: str) -> np.ndarray:
    """Pose of ``frame`` in ``world`` (raises when the frame does not reach it)."""
    m = np.eye(4)
    for _ in range(len(edges) + 1):
        if frame == "world":
            return m
        parent, tr = edges[frame]
        m, frame = tr @ m, parent
    raise ValueError("the tf tree has a cycle")


def render(
    mcap: Path, out: Path, at: float | None, width: int, height: int, camera: tuple[float, float, float]
) -> dict[str, float]:
    import matplotlib.pyplot as plt
    import pybullet

    from cogskills._atomic import is_png_file, write_bytes
    from scenarios._bullet import BulletClient

    got = read(mcap)
    if not got["/robot_description"]:
        raise SystemExit(f"{mcap}: no /robot_description (export a log written by `cogskills run`)")
    t0 = min(ns for msgs in got.values() for ns, _ in msgs)
    if at is None:
        manip = [ns for ns, m in got["/cogskills/phase"] if m.data == "manipulation"]
        ns = (manip[0] if manip else got["/tf"][-1][0]) + 3_000_000_000
    else:
        ns = t0 + int(round(at * 1e9))
    ns = min(ns, got["/tf"][-1][0])
    edges = tree_at(got, ns)
    urdf = got["/robot_description"][0][1].data
    joints = [m for stamp, m in got["/cogskills/joint_states"] if stamp <= ns][-1]

    pb = BulletClient(gui=False)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            f = Path(tmp) / "robot.urdf"
            f.write_text(urdf, encoding="utf-8")
            base = in_world(edges, "vehicle")
            quat = Rotation.from_matrix(base[:3, :3]).as_quat()
            body = pb.loadURDF(str(f), base[:3, 3].tolist(), quat.tolist(), useFixedBase=True)
        index = {pb.getJointInfo(body, j)[1].decode(): j for j in range(pb.getNumJoints(body))}
        for name, q in zip(joints.name, joints.position):
            pb.resetJointState(body, index[name], float(q))
        # PyBullet's own kinematics against the exported tree: every link where tf says
        worst = 0.0
        for j in range(pb.getNumJoints(body)):
            link = pb.getJointInfo(body, j)[12].decode()
            pos = np.asarray(pb.getLinkState(body, j, computeForwardKinematics=1)[4])
            worst = max(worst, float(np.linalg.norm(pos - in_world(edges, link)[:3, 3])))

        def box(centre: Any, half: Any, rgba: Any, orn: Any = (0, 0, 0, 1)) -> None:
            shape = pb.createVisualShape(pybullet.GEOM_BOX, halfExtents=list(half), rgbaColor=list(rgba))
            pb.createMultiBody(0, -1, shape, list(map(float, centre)), list(map(float, orn)))

        def ball(centre: Any, r: float, rgba: Any) -> None:
            shape = pb.createVisualShape(pybullet.GEOM_SPHERE, radius=r, rgbaColor=list(rgba))
            pb.createMultiBody(0, -1, shape, list(map(float, centre)))

        # the 3D panel's default grid: 10 m, 1 m divisions, in the display frame's z = 0 plane
        grid = (0.14, 0.56, 1.0, 1.0)
        cx, cy = np.round(base[:2, 3])
        for k in range(-5, 6):
            box((cx + k, cy, 0.0), (0.006, 5.0, 0.006), grid)
            box((cx, cy + k, 0.0), (5.0, 0.006, 0.006), grid)
        # the axes of every frame (x red, y green, z blue), as the panel draws them
        for frame in [*edges, "world"]:
            m = in_world(edges, frame)
            size = 0.3 if frame in ("vehicle", "world") else 0.12
            for axis, rgba in enumerate(((1, 0.2, 0.2, 1), (0.2, 1, 0.2, 1), (0.3, 0.4, 1, 1))):
                d = m[:3, axis]
                rot = Rotation.align_vectors([d], [[1.0, 0.0, 0.0]])[0].as_quat()
                box(m[:3, 3] + d * size / 2, (size / 2, 0.006, 0.006), rgba, rot)
        # the tool tip's path so far, from the tree at each /tf stamp, and the target
        stamps = [s for s, _ in got["/tf"] if s <= ns][::4]
        for s in stamps:
            ball(in_world(tree_at(got, s), "tool_tip")[:3, 3], 0.012, (1.0, 0.85, 0.2, 1))
        targets = [m for s, m in got["/cogskills/target"] if s <= ns]
        if targets:
            p = targets[-1].point
            ball((p.x, p.y, p.z), 0.04, (0.95, 0.25, 0.35, 1))

        # the camera looks at the arm from ahead of the vehicle and to one side, a little above
        tip = in_world(edges, "tool_tip")[:3, 3]
        centre = 0.3 * base[:3, 3] + 0.7 * tip
        ahead = np.array([base[0, 0], base[1, 0], 0.0]) / np.hypot(base[0, 0], base[1, 0])
        side = np.array([-ahead[1], ahead[0], 0.0])
        eye = centre + camera[0] * ahead + camera[1] * side + np.array([0.0, 0.0, camera[2]])
        view = pb.computeViewMatrix(eye.tolist(), centre.tolist(), [0.0, 0.0, 1.0])
        proj = pb.computeProjectionMatrixFOV(fov=45.0, aspect=width / height, nearVal=0.05, farVal=50.0)
        _, _, rgba, _, seg = pb.getCameraImage(
            width, height, viewMatrix=view, projectionMatrix=proj, renderer=pybullet.ER_TINY_RENDERER
        )
    finally:
        pb.close()
    img = np.reshape(np.asarray(rgba, dtype=np.uint8), (height, width, 4))[:, :, :3].copy()
    img[np.reshape(np.asarray(seg), (height, width)) < 0] = BACKGROUND
    buf = io.BytesIO()
    plt.imsave(buf, img, format="png")
    write_bytes(out, buf.getvalue(), overwrite=True, is_ours=is_png_file)
    return {"t_s": (ns - t0) * 1e-9, "max_link_error_m": worst, "frames": float(len(edges))}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("mcap", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("--at", type=float, help="seconds from the first message (default: 3 s into manipulation)")
    p.add_argument("--size", default="1000x620", help="WIDTHxHEIGHT in pixels")
    p.add_argument(
        "--camera",
        default="1.3,1.2,0.55",
        help="AHEAD,SIDE,UP: where the camera is from the arm, m, along the vehicle's heading, to port, up",
    )
    args = p.parse_args(argv)
    w, h = (int(v) for v in args.size.lower().split("x"))
    ahead, side, up = (float(v) for v in args.camera.split(","))
    res = render(args.mcap, args.out, args.at, w, h, (ahead, side, up))
    print(
        f"wrote {args.out}: t = {res['t_s']:.1f} s, {res['frames']:.0f} frames, "
        f"PyBullet's links within {res['max_link_error_m']:.1e} m of the tf tree",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
