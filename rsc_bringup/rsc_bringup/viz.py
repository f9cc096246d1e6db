"""What the grasp looks like: contact points, normals, friction cones, the internal-force
increment alpha f0* as arrows, and the object (ROS-free; the node is ``grasp_viz_node.py``).

:func:`grasp_markers` turns a grasp model (contact positions and frames, palm frame), the
controller's profile and intensity and the object's pose into :class:`Shape` s, which
:mod:`rsc_bringup.grasp_viz_node` converts to ``visualization_msgs/MarkerArray`` and
:func:`render` draws with matplotlib (a frame for the README, from a recorded bag:
``python -m rsc_bringup.viz BAG --at 1.2 --png docs/grasp.png``).

The friction cones use an assumed coefficient (``friction``; the grasp model carries no
friction estimate): they show where the contact forces must stay, not a measurement.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: [m] drawn length of a contact normal; [m/N] of the internal-force arrows.
NORMAL_LENGTH = 0.015
FORCE_SCALE = 0.002
CONE_HEIGHT = 0.012


@dataclass
class Shape:
    """One marker: ``kind`` is sphere | arrow | triangles | cylinder | box (RViz types)."""

    ns: str
    id: int
    kind: str
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # arrow: (2, 3); triangles: (3k, 3)
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    orientation: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))  # x, y, z, w
    scale: np.ndarray = field(default_factory=lambda: np.ones(3))
    color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)


def _cone(apex: np.ndarray, axis: np.ndarray, half_angle: float, height: float, sides: int = 16) -> np.ndarray:
    """Triangle list of a cone's mantle, apex at the contact, opening along ``axis``."""
    axis = axis / np.linalg.norm(axis)
    u = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    r = height * math.tan(half_angle)
    ring = [apex + height * axis + r * (math.cos(a) * u + math.sin(a) * v)
            for a in np.linspace(0.0, 2 * math.pi, sides + 1)]
    tris = []
    for p, q in itertools.pairwise(ring):
        tris += [apex, p, q]
    return np.asarray(tris)


def grasp_markers(positions: np.ndarray, frames: np.ndarray, f0: np.ndarray | None = None, alpha: float = 0.0,
                  friction: float = 0.4, obj: dict | None = None) -> list[Shape]:
    """The markers of one moment.

    Parameters
    ----------
    positions : (n, 3) [m], frames : (n, 3, 3)
        Contact points and frames [n t1 t2] (columns; n into the object), palm frame.
    f0 : (3n,), optional
        Normalized internal-force profile in the contact frames (ControllerStatus.f0_star).
    alpha : float
        [N] force intensity applied.
    friction : float
        Assumed friction coefficient of the cones.
    obj : dict, optional
        ``{"shape": "cylinder" | "box", "position": (3,), "orientation": (x, y, z, w),
        "size": (3,) [m]}`` (cylinder: diameter, diameter, length along its z).
    """
    p = np.asarray(positions, float).reshape(-1, 3)
    R = np.asarray(frames, float).reshape(-1, 3, 3)
    out: list[Shape] = []
    for i, (pi, Ri) in enumerate(zip(p, R, strict=True)):
        n = Ri[:, 0]
        out.append(Shape("contacts", i, "sphere", position=pi, scale=np.full(3, 0.004), color=(1.0, 0.8, 0.1, 1.0)))
        out.append(Shape("normals", i, "arrow", points=np.array([pi, pi + NORMAL_LENGTH * n]),
                         scale=np.array([0.0008, 0.0016, 0.003]), color=(0.2, 0.6, 1.0, 1.0)))
        out.append(Shape("friction_cones", i, "triangles", points=_cone(pi, n, math.atan(friction), CONE_HEIGHT),
                         color=(0.2, 0.6, 1.0, 0.25)))
    if f0 is not None and alpha > 0.0 and len(f0) == 3 * len(p):
        f = np.asarray(f0, float).reshape(-1, 3)
        for i, (pi, Ri, fi) in enumerate(zip(p, R, f, strict=True)):
            force = alpha * (Ri @ fi)  # [N], palm frame
            out.append(Shape("internal_force", i, "arrow", points=np.array([pi, pi + FORCE_SCALE * force]),
                             scale=np.array([0.0012, 0.0024, 0.004]), color=(0.9, 0.15, 0.15, 1.0)))
    if obj is not None:
        kind = "cylinder" if obj.get("shape") == "cylinder" else "box"
        out.append(Shape("object", 0, kind, position=np.asarray(obj["position"], float),
                         orientation=np.asarray(obj["orientation"], float), scale=np.asarray(obj["size"], float),
                         color=(0.6, 0.6, 0.6, 0.35)))
    return out


def object_of_scenario(scenario: str) -> dict | None:
    """Shape and size of a scenario's object, or None (an unknown scenario)."""
    try:
        from rsc_sim_bridge.scenarios import load_scenario

        o = load_scenario(scenario, 0).data["object"]
    except Exception:  # noqa: BLE001 - visualization only: no object drawn
        return None
    if o.get("shape") == "cylinder":
        d = 2 * float(o["radius"])
        # The bench's object pose maps the body frame, whose z is the cylinder's length (as a
        # cylinder marker's), to the palm frame: no extra rotation.
        return {"shape": "cylinder", "size": (d, d, float(o["length"]))}
    size = o.get("size") or o.get("half_extents")
    if size is None:
        return None
    size = np.asarray(size, float) * (2.0 if "half_extents" in o else 1.0)
    return {"shape": "box", "size": tuple(size)}


def placed(spec: dict | None, pose) -> dict | None:
    """An object spec (:func:`object_of_scenario`) at a ``geometry_msgs/Pose`` (the bench's
    object pose, palm frame): the ``obj`` argument of :func:`grasp_markers`."""
    if spec is None:
        return None
    p, q = pose.position, pose.orientation
    return {**spec, "position": (p.x, p.y, p.z), "orientation": (q.x, q.y, q.z, q.w)}


def render(shapes: list[Shape], path: str, title: str = "") -> None:
    """Draw the shapes (matplotlib 3D, palm frame) into an image file."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = plt.figure(figsize=(6.4, 5.2), dpi=110)
    ax = fig.add_subplot(projection="3d")
    pts = []
    for s in shapes:
        if s.kind == "sphere":
            ax.scatter(*s.position, s=40, color=s.color[:3], depthshade=False)
            pts.append(s.position)
        elif s.kind == "arrow":
            a, b = s.points
            ax.quiver(*a, *(b - a), color=s.color[:3], linewidth=2 if s.ns == "internal_force" else 1,
                      arrow_length_ratio=0.25)
            pts += [a, b]
        elif s.kind == "triangles":
            tris = s.points.reshape(-1, 3, 3)
            ax.add_collection3d(Poly3DCollection(tris, facecolor=s.color[:3], alpha=s.color[3], edgecolor="none"))
        elif s.kind in ("cylinder", "box"):
            from scipy.spatial.transform import Rotation

            # The object as its axis (cylinder: its length along the marker's z), thick.
            half = 0.5 * float(s.scale[2]) * Rotation.from_quat(s.orientation).apply([0.0, 0.0, 1.0])
            seg = np.array([s.position - half, s.position + half])
            ax.plot(*seg.T, color=s.color[:3], alpha=0.5, linewidth=12, solid_capstyle="round")
    if pts:
        P = np.asarray(pts)
        c, r = P.mean(axis=0), max(float(np.ptp(P, axis=0).max()) / 2, 0.02)
        ax.set_xlim(c[0] - r, c[0] + r)
        ax.set_ylim(c[1] - r, c[1] + r)
        ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(title or "contacts, normals, friction cones, internal-force increment (red)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def frame_from_bag(bag: str, at: float, friction: float = 0.4) -> tuple[list[Shape], str]:
    """The markers of a recorded closed-loop bag at sim time ``at`` [s] (the newest grasp
    model, controller status and bench state stamped at or before it)."""
    from rsc_bag.reader import read_bag_rosbags

    from rsc_common.conversions import stamp_to_sec

    msgs = read_bag_rosbags(bag)

    def newest(topic: str):
        best = None
        for _, m in msgs.get(topic, []):
            t = stamp_to_sec(m.header.stamp)
            if t <= at and (best is None or t >= best[0]):
                best = (t, m)
        if best is None:
            raise ValueError(f"{bag}: no {topic} stamped at or before {at} s")
        return best[1]

    model, status = newest("/grasp/model"), newest("/controller/status")
    try:
        bench = newest("/bench/state")
        obj = placed(object_of_scenario(bench.scenario), bench.object_pose)
    except ValueError:
        obj = None
    f0 = np.asarray(status.f0_star) if status.num_contacts == model.num_contacts else None
    shapes = grasp_markers(np.asarray(model.contact_positions), np.asarray(model.contact_frames), f0,
                           float(status.alpha), friction, obj)
    return shapes, f"{Path(bag).name} at t = {at:.3f} s: alpha = {status.alpha:.2f} N, {model.num_contacts} contacts"


def main(argv: list[str] | None = None) -> int:
    """``python -m rsc_bringup.viz BAG --at T --png FILE``: a rendered frame of a bag."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m rsc_bringup.viz", description=main.__doc__)
    ap.add_argument("bag")
    ap.add_argument("--at", type=float, required=True, help="[s] sim time of the frame")
    ap.add_argument("--png", required=True, help="output image")
    ap.add_argument("--friction", type=float, default=0.4)
    a = ap.parse_args(argv)
    shapes, title = frame_from_bag(a.bag, a.at, a.friction)
    render(shapes, a.png, title)
    print(f"wrote {a.png} ({len(shapes)} shapes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
