"""pegrl's contact against MuJoCo's on the same scene (issue 28, docs/model.md §2).

`pegrl scene` writes the resolved configuration's peg and hole as MJCF and pegrl's contact
points at a poses file; this script draws the poses, runs MuJoCo's `mj_collision` on each,
and compares, pose by pose:

- the contact class: none, one, or two or more regions (contacts whose normals are within
  45° of each other form one region: a wall, the floor, the mouth edge; so a line or face
  contact, or a touch of two neighbouring staves at a polygon corner, is one region, and
  Whitney's two-point contact or a wall and the floor are two);
- the deepest penetration, to 0.01 mm;
- the contact points, to 0.1 mm: in each region, MuJoCo's deepest point lies within 0.1 mm
  of pegrl's deepest patch (its points within 0.01 mm of its deepest, and the segments and
  triangles between them), or pegrl's deepest point within 0.1 mm of MuJoCo's. A line or
  face contact ties in depth along the patch, and either engine may report any point of it.

Then the force law at the pressed poses, Whitney's two-point depth in both engines, and the
benchmark's pose sets (written for examples/bench_mujoco.rs). Stiffness, friction and
geometry are read from the MJCF that `pegrl scene` writes from pegrl's resolved
configuration (its <custom> numerics), never assumed here.

    python crosscheck.py --pegrl target/release/pegrl --poses 2000 --out results/crosscheck
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

# The agreement tolerances and targets of issue 28.
PENETRATION_TOL_MM = 0.01
POINT_TOL_MM = 0.1
TARGET = 0.99
# Normals within this angle are one contact region.
REGION_ANGLE_DEG = 45.0
# Whitney's check: how far the upper rim corner is pressed into the -x wall, mm.
WHITNEY_PRESS_MM = 0.005
# Stiffnesses the force law is checked at besides the resolved default's, N/mm: the ends
# of the range the lead's rewrite may settle in.
FORCE_LAW_STIFFNESSES = (2.0, 20.0)


@dataclass
class Contact:
    point: np.ndarray  # mm, hole frame
    normal: np.ndarray  # unit, from the peg towards the hole part
    depth: float  # penetration, mm (> 0)
    force: float = 0.0  # normal force, N
    weight: float = 1.0  # pegrl: the point's share of its part's stiffness


@dataclass
class Pose:
    category: str
    tip: np.ndarray  # mm
    rot: np.ndarray  # 3x3, peg frame -> hole frame

    @property
    def quat(self) -> np.ndarray:
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, self.rot.flatten())
        return q / np.linalg.norm(q)

    @property
    def tilt_deg(self) -> float:
        return math.degrees(math.acos(max(-1.0, min(1.0, self.rot[2, 2]))))


@dataclass
class Scene:
    """What the MJCF says of pegrl's configuration."""

    path: Path
    model: mujoco.MjModel
    data: mujoco.MjData
    numeric: dict[str, float] = field(default_factory=dict)

    @classmethod
    def load(cls, path: Path) -> "Scene":
        model = mujoco.MjModel.from_xml_path(str(path))
        numeric = {}
        for i in range(model.nnumeric):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_NUMERIC, i)
            numeric[name] = float(model.numeric_data[model.numeric_adr[i]])
        return cls(path, model, mujoco.MjData(model), numeric)

    def k(self) -> float:
        return self.numeric["pegrl_stiffness_n_per_mm"]

    def set_pose(self, pose: Pose) -> None:
        d = self.data
        d.qpos[:3] = pose.tip * 1e-3
        d.qpos[3:7] = pose.quat
        d.qvel[:] = 0.0
        d.qacc[:] = 0.0

    def contacts(self, pose: Pose) -> list[Contact]:
        self.set_pose(pose)
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_collision(self.model, self.data)
        out = []
        for c in self.data.contact[: self.data.ncon]:
            if c.dist < 0.0:
                out.append(Contact(c.pos * 1e3, np.array(c.frame[:3]), -c.dist * 1e3))
        return out

    def static_forces(self, pose: Pose) -> list[Contact]:
        """Contacts with the normal force that holds the peg at rest at `pose` (inverse
        dynamics at qacc = 0, qvel = 0: the force of MuJoCo's soft constraint on a peg that
        a robot holds still, as pegrl's quasi-static penalty is)."""
        self.set_pose(pose)
        m, d = self.model, self.data
        mujoco.mj_fwdPosition(m, d)
        d.qacc[:] = 0.0
        mujoco.mj_inverse(m, d)
        out = []
        f = np.zeros(6)
        for i, c in enumerate(d.contact[: d.ncon]):
            if c.dist < 0.0:
                mujoco.mj_contactForce(m, d, i, f)
                out.append(Contact(c.pos * 1e3, np.array(c.frame[:3]), -c.dist * 1e3, f[0]))
        return out


def rotation(tilt: float, azimuth: float, spin: float) -> np.ndarray:
    """A peg tilted by `tilt` towards `azimuth` and spun by `spin` about its axis (pegrl's
    tests' `tilted`): Rz(azimuth)·Ry(tilt)·Rz(spin − azimuth)."""

    def rz(a: float) -> np.ndarray:
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    c, s = math.cos(tilt), math.sin(tilt)
    ry = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return rz(azimuth) @ ry @ rz(spin - azimuth)


def whitney_pose(g: dict[str, float], theta: float, h: float, press: float, azimuth: float = 0.0,
                 spin: float = 0.0) -> Pose:
    """A peg tilted by `theta` (its top towards `azimuth`), the upper-side corner of its tip's
    rim `press` mm into the wall opposite `azimuth`, its lowest rim point `h` mm deep: the
    pose of pegrl's Whitney test (tests/physics.rs) turned by `azimuth` about the hole's
    axis, and the peg spun by `spin` about its own."""
    r = g["pegrl_peg_diameter_mm"] / 2.0
    radius = g["pegrl_hole_diameter_mm"] / 2.0
    tilt = rotation(theta, 0.0, 0.0)
    upper = tilt @ np.array([-r, 0.0, 0.0])
    lower = tilt @ np.array([r, 0.0, 0.0])
    tip = np.array([-radius - press - upper[0], 0.0, -h - lower[2]])
    turn = rotation(0.0, 0.0, azimuth)
    return Pose("whitney", turn @ tip, turn @ tilt @ rotation(0.0, 0.0, spin))


def _rim_lowest(rot: np.ndarray, r: float) -> np.ndarray:
    """The lowest point of the tip face's rim, relative to the tip."""
    axis = rot[:, 2]
    down = np.array([0.0, 0.0, -1.0])
    w = down - axis * (axis @ down)
    n = np.linalg.norm(w)
    return r * w / n if n > 0 else np.zeros(3)


def draw_poses(n: int, g: dict[str, float], rng: np.random.Generator) -> list[Pose]:
    """`n` poses covering free space, rim contact, one- and two-point wall contact and the
    floor: tilt 0–15°, offsets up to the clearance, tip depths 0–35 mm (and just past)."""
    r = g["pegrl_peg_diameter_mm"] / 2.0
    radius = g["pegrl_hole_diameter_mm"] / 2.0
    depth = g["pegrl_hole_depth_mm"]
    clearance = 2.0 * (radius - r)
    shares = {"random": 0.30, "free": 0.15, "rim": 0.15, "one-point": 0.15,
              "two-point": 0.10, "floor": 0.15}
    poses: list[Pose] = []
    for category, share in shares.items():
        for _ in range(max(1, round(n * share))):
            azimuth = rng.uniform(0, 2 * math.pi)
            spin = rng.uniform(0, 2 * math.pi)
            toward = rng.uniform(0, 2 * math.pi)
            u = np.array([math.cos(toward), math.sin(toward), 0.0])
            if category == "random":
                rot = rotation(math.radians(rng.uniform(0, 15)), azimuth, spin)
                tip = rng.uniform(0, clearance) * u + [0, 0, -rng.uniform(0, depth)]
            elif category == "free":
                rot = rotation(math.radians(rng.uniform(0, 2)), azimuth, spin)
                tip = rng.uniform(0, 0.3) * u + [0, 0, -rng.uniform(-3, depth - 2)]
            elif category == "rim":
                rot = rotation(math.radians(rng.uniform(0, 15)), azimuth, spin)
                tip = rng.uniform(radius - r, clearance) * u + [0, 0, -rng.uniform(-0.5, 1.0)]
            elif category == "one-point":
                theta = math.radians(rng.uniform(0.5, 15))
                l_star = (2 * radius - 2 * r * math.cos(theta)) / math.sin(theta)
                top = min(l_star * math.cos(theta) - 1.0, depth - 1.0)
                h = rng.uniform(1.0, max(1.5, top))
                poses.append(replace_category(
                    whitney_pose(g, theta, h, rng.uniform(0, 0.5), azimuth, spin), category))
                continue
            elif category == "two-point":
                theta = math.radians(rng.uniform(5.5, 15))
                l_star = (2 * radius - 2 * r * math.cos(theta)) / math.sin(theta)
                h = l_star * math.cos(theta) + rng.uniform(0.0, 0.4)
                if h > depth - 0.2:
                    h = depth - 0.2
                poses.append(replace_category(
                    whitney_pose(g, theta, h, rng.uniform(0, 0.3), azimuth, spin), category))
                continue
            else:  # floor: the tilts the hole leaves a peg on its floor (a 40 mm peg leans
                # 1.5 mm at the mouth at 2.5°), and a little more, into the walls
                rot = rotation(math.radians(rng.uniform(0, 4)), azimuth, spin)
                low = _rim_lowest(rot, r)
                press = rng.uniform(0.0, 0.5)
                tip = rng.uniform(0, radius - r) * u + [0, 0, -depth - press - low[2]]
            poses.append(Pose(category, np.asarray(tip, dtype=float), rot))
    return poses


def replace_category(pose: Pose, category: str) -> Pose:
    return Pose(category, pose.tip, pose.rot)


def write_poses(path: Path, poses: list[Pose]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["tip_x_mm", "tip_y_mm", "tip_z_mm", "qw", "qx", "qy", "qz"])
        for p in poses:
            w.writerow([repr(float(x)) for x in [*p.tip, *p.quat]])


def pegrl_scene(pegrl: str, mjcf: Path, overlay: Path | None = None,
                poses: list[Pose] | None = None) -> dict[int, list[Contact]]:
    """Run `pegrl scene`, returning pegrl's contacts per pose index."""
    cmd = [pegrl, "scene", "--mjcf", str(mjcf), "--force"]
    if overlay is not None:
        cmd += ["--config", str(overlay)]
    contacts: dict[int, list[Contact]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        if poses is not None:
            pose_file, out = Path(tmp) / "poses.csv", Path(tmp) / "contacts.csv"
            write_poses(pose_file, poses)
            cmd += ["--poses", str(pose_file), "--contacts", str(out)]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        if poses is not None:
            with open(out) as f:
                for row in csv.DictReader(f):
                    c = Contact(
                        np.array([float(row[k]) for k in ("x_mm", "y_mm", "z_mm")]),
                        np.array([float(row[k]) for k in ("normal_x", "normal_y", "normal_z")]),
                        float(row["penetration_mm"]),
                        float(row["normal_force_n"]),
                        float(row["weight"]),
                    )
                    contacts.setdefault(int(row["pose"]), []).append(c)
    return contacts


def regions(contacts: list[Contact]) -> list[list[Contact]]:
    """Single-linkage clusters of contacts whose normals are within REGION_ANGLE_DEG."""
    cos = math.cos(math.radians(REGION_ANGLE_DEG))
    groups: list[list[Contact]] = []
    for c in contacts:
        joined = [g for g in groups if any(c.normal @ o.normal > cos for o in g)]
        merged = [c] + [o for g in joined for o in g]
        groups = [g for g in groups if all(g is not j for j in joined)] + [merged]
    return groups


def klass(n: int) -> str:
    return ["none", "one", "two+"][min(n, 2)]


def hull_distance(q: np.ndarray, pts: list[np.ndarray]) -> float:
    """Distance from `q` to the convex hull of `pts`, exact for a hull that lies in a plane
    (a contact patch): the nearest of its points, segments and triangles."""
    p = [np.asarray(x, dtype=float) for x in pts]
    best = min(float(np.linalg.norm(q - a)) for a in p)
    for i in range(len(p)):
        for j in range(i + 1, len(p)):
            best = min(best, segment_distance(q, p[i], p[j]))
            for k in range(j + 1, len(p)):
                best = min(best, triangle_distance(q, p[i], p[j], p[k]))
    return best


def segment_distance(q: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = 0.0 if ab @ ab == 0 else min(1.0, max(0.0, float((q - a) @ ab / (ab @ ab))))
    return float(np.linalg.norm(q - (a + t * ab)))


def triangle_distance(q: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """Distance from `q` to the triangle abc: to its plane if the foot lies inside, else to
    its edges (which `hull_distance` also tries)."""
    n = np.cross(b - a, c - a)
    nn = float(n @ n)
    if nn < 1e-18:
        return math.inf
    foot = q - n * float((q - a) @ n) / nn
    # Barycentric signs: inside if the foot is on the same side of every edge.
    s = [float(np.cross(y - x, foot - x) @ n) for x, y in ((a, b), (b, c), (c, a))]
    if all(v >= 0 for v in s) or all(v <= 0 for v in s):
        return float(np.linalg.norm(q - foot))
    return math.inf


def deepest_patch(region: list[Contact]) -> tuple[np.ndarray, list[np.ndarray]]:
    top = max(c.depth for c in region)
    deepest = max(region, key=lambda c: c.depth).point
    return deepest, [c.point for c in region if c.depth >= top - PENETRATION_TOL_MM]


def match(a: list[list[Contact]], b: list[list[Contact]]) -> list[tuple[list[Contact], list[Contact]]]:
    """Pair regions by their mean normals (greedy, most aligned first)."""
    def mean_normal(g: list[Contact]) -> np.ndarray:
        n = sum(c.normal for c in g)
        return n / np.linalg.norm(n)

    pairs = sorted(((float(mean_normal(x) @ mean_normal(y)), i, j)
                    for i, x in enumerate(a) for j, y in enumerate(b)), reverse=True)
    used_a, used_b, out = set(), set(), []
    for _, i, j in pairs:
        if i not in used_a and j not in used_b:
            used_a.add(i)
            used_b.add(j)
            out.append((a[i], b[j]))
    return out


def point_distance(pg: list[list[Contact]], mj: list[list[Contact]]) -> float:
    """The worst region's point disagreement, mm (0 without contact; inf if unmatched)."""
    if len(pg) != len(mj):
        return math.inf
    worst = 0.0
    for a, b in match(pg, mj):
        qa, patch_a = deepest_patch(a)
        qb, patch_b = deepest_patch(b)
        worst = max(worst, min(hull_distance(qb, patch_a), hull_distance(qa, patch_b)))
    return worst


def explain(pose: Pose, pg: list[Contact], mj: list[Contact], g: dict[str, float]) -> str:
    """Why the engines differ at `pose`, from where the differing contact lies."""
    radius = g["pegrl_hole_diameter_mm"] / 2.0
    staves = int(g["pegrl_wall_staves"])
    reasons = []
    every = pg + mj
    shallow = [c for c in every if c.depth < 1e-3]
    if shallow:
        reasons.append("a grazing touch (< 1 µm) that one engine counts: MuJoCo keeps contacts "
                       "with dist < margin = 0, pegrl those its GJK finds touching")
    if any(c.point[2] > -0.1 for c in every) and any(abs(c.normal[2]) > 0.05 for c in every):
        reasons.append("a stave's top edge (the mouth): an edge against the peg's side or rim")
    half = math.pi / staves
    for c in every:
        phi = math.atan2(c.point[1], c.point[0]) % (2 * half)
        if abs(phi - half) < math.radians(1.5) and math.hypot(c.point[0], c.point[1]) > radius - 0.2:
            reasons.append("the polygonal hole: near a corner where two staves meet")
            break
    r_peg = g["pegrl_peg_diameter_mm"] / 2.0
    pg_deep = max((c.depth for c in pg), default=0.0)
    mj_deep = max((c.depth for c in mj), default=0.0)
    short = r_peg * (1 - math.cos(math.pi / 4)) * math.sin(math.radians(pose.tilt_deg))
    if 0 < pg_deep - mj_deep <= short + 1e-6:
        reasons.insert(0, "MuJoCo's cylinder cap pressed on a face: its points are the corners "
                       "of a square in the cap, whose deepest misses the rim's lowest point by "
                       "up to r·(1 − cos 45°)·sin θ")
    if pg_deep > 2.0 or mj_deep > 2.0:
        reasons.insert(0, "deep (> 2 mm) through several staves: each box's own exit, past the "
                       "stave's 1.3 mm overhang at a corner through its buried side face")
    pg_r, mj_r = regions(pg), regions(mj)
    if any(len(deepest_patch(r)[1]) > 1 for r in pg_r + mj_r):
        reasons.append("a line or face contact: depth ties along the patch, each engine "
                       "reports its own points of it")
    if abs(len(pg) - len(mj)) > 0 and not reasons:
        reasons.append("different manifolds")
    return "; ".join(dict.fromkeys(reasons)) or "unexplained"


@dataclass
class Row:
    index: int
    pose: Pose
    pg: list[Contact]
    mj: list[Contact]

    def __post_init__(self) -> None:
        self.pg_regions = regions(self.pg)
        self.mj_regions = regions(self.mj)
        self.pg_depth = max((c.depth for c in self.pg), default=0.0)
        self.mj_depth = max((c.depth for c in self.mj), default=0.0)
        self.class_ok = klass(len(self.pg_regions)) == klass(len(self.mj_regions))
        self.depth_ok = abs(self.pg_depth - self.mj_depth) <= PENETRATION_TOL_MM
        self.points = point_distance(self.pg_regions, self.mj_regions)
        self.points_ok = self.points <= POINT_TOL_MM


def compare(pegrl: str, scene: Scene, poses: list[Pose], work: Path) -> list[Row]:
    contacts = pegrl_scene(pegrl, work / "scene.xml", None, poses)
    return [Row(i, p, contacts.get(i, []), scene.contacts(p)) for i, p in enumerate(poses)]


def force_law(pegrl: str, base: Scene, rows: list[Row], work: Path) -> list[dict]:
    """MuJoCo's static normal forces against k·δ at the pressed poses, for the resolved
    default's stiffness and FORCE_LAW_STIFFNESSES, frictionless, with friction (elliptic
    cone) and with MuJoCo's default pyramidal cone."""
    stiffnesses = sorted({base.k(), *FORCE_LAW_STIFFNESSES})
    pressed = [r for r in rows if r.mj and r.pg]
    out = []
    for k in stiffnesses:
        overlay = work / f"k{k}.toml"
        overlay.write_text(f"[contact]\nstiffness_n_per_mm = {k!r}\n")
        mjcf = work / f"scene-k{k}.xml"
        pegrl_scene(pegrl, mjcf, overlay)
        scene = Scene.load(mjcf)
        assert scene.k() == k, (scene.k(), k)
        mu = scene.numeric["pegrl_friction"]
        for mode in ("frictionless", "elliptic", "pyramidal"):
            m = scene.model
            m.geom_condim[:] = 1 if mode == "frictionless" else 3
            m.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC if mode == "elliptic" \
                else mujoco.mjtCone.mjCONE_PYRAMIDAL
            for r in pressed:
                mj = scene.static_forces(r.pose)
                for a, b in match(regions(r.pg), regions(mj)):
                    deepest = max(b, key=lambda c: c.depth)
                    out.append({
                        "k": k, "mode": mode, "mu": mu, "pose": r.index,
                        "mj_force": deepest.force, "mj_depth": deepest.depth,
                        "law": k * deepest.depth,
                        "pegrl_law": k * max(c.depth for c in a),
                        "pegrl_force": k * sum(c.depth * c.weight for c in a),
                        "mj_region_force": sum(c.force for c in b),
                    })
    return out


def whitney(pegrl: str, work: Path, tilts_deg: list[float]) -> list[dict]:
    """The first depth of two-point contact in both engines against l*, on a long peg in a
    deep hole (an overlay: at 3° l* ≈ 58 mm, past the default's 40 mm peg)."""
    overlay = work / "whitney.toml"
    # The depth of first two-point contact is geometry, so the contact stiffness is free
    # here; the default 40 N/mm would fail the torque loop's stability rule (model.md §3.1)
    # at the 100 mm peg's lever, which pegrl refuses to build.
    overlay.write_text(
        "[geometry]\npeg_length_mm = 100.0\nhole_depth_mm = 100.0\n[contact]\nstiffness_n_per_mm = 2.0\n"
    )
    mjcf = work / "whitney.xml"
    pegrl_scene(pegrl, mjcf, overlay)
    scene = Scene.load(mjcf)
    g = scene.numeric
    d_hole, d_peg = g["pegrl_hole_diameter_mm"], g["pegrl_peg_diameter_mm"]
    out = []
    for deg in tilts_deg:
        theta = math.radians(deg)
        l_star = (d_hole - d_peg * math.cos(theta)) / math.sin(theta)

        def two_point_mj(h: float) -> bool:
            return any(c.point[0] > 0 for c in scene.contacts(whitney_pose(g, theta, h, WHITNEY_PRESS_MM)))

        def first(two_point) -> float:
            lo, hi = 0.0, 0.0
            while not two_point(hi):
                lo, hi = hi, hi + 1.0
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if two_point(mid) else (mid, hi)
            return hi

        # pegrl: the same bisection, each probe one `pegrl scene` call would be slow, so the
        # probes are batched: a fine ladder of depths around l*, then one bisection step.
        h_mj = first(two_point_mj)
        ladder = [h_mj + (i - 200) * 1e-4 for i in range(401)]
        poses = [whitney_pose(g, theta, h, WHITNEY_PRESS_MM) for h in ladder]
        pg = pegrl_scene(pegrl, work / "whitney-pg.xml", overlay, poses)
        touched = [i for i in range(len(ladder)) if any(c.point[0] > 0 for c in pg.get(i, []))]
        h_pg = ladder[touched[0]] if touched else math.nan
        out.append({"tilt_deg": deg, "l_star": l_star, "l_mujoco": h_mj / math.cos(theta),
                    "l_pegrl": h_pg / math.cos(theta)})
    return out


def bench_sets(scene: Scene, rng: np.random.Generator, n: int) -> dict[str, list[Pose]]:
    """The benchmark's poses: bench_inner_cycle's two-point pose at 10° (the upper rim corner
    20 µm into the −x wall, 0.05 mm past the first two-point depth) jittered by a few µm and
    tens of µrad, and free poses in the hole."""
    g = scene.numeric
    theta = math.radians(10.0)
    h = 0.0
    # bench_inner_cycle's search: 5 µm steps down until the +x side is touched.
    while not any(c.point[0] > 0 for c in scene.contacts(whitney_pose(g, theta, h, 0.02))):
        h += 0.005
    base_h = h + 0.05
    two = []
    for _ in range(n):
        p = whitney_pose(g, theta + rng.uniform(-2e-5, 2e-5), base_h + rng.uniform(-0.004, 0.004), 0.02)
        two.append(Pose("bench two-point", p.tip + rng.uniform(-0.004, 0.004, 3) * [1, 1, 0], p.rot))
    free = []
    for _ in range(n):
        rot = rotation(math.radians(rng.uniform(0, 1)), rng.uniform(0, 2 * math.pi), rng.uniform(0, 2 * math.pi))
        free.append(Pose("bench free", np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), -rng.uniform(2, 25)]), rot))
    return {"two-point": two, "free": free}


def fraction(rows: list[Row], attr: str) -> float:
    return sum(getattr(r, attr) for r in rows) / len(rows)


def write_results(out: Path, rows: list[Row], forces: list[dict], whit: list[dict],
                  bench: dict[str, list[Row]], scene: Scene, figure: bool) -> list[str]:
    out.mkdir(parents=True, exist_ok=True)
    g = scene.numeric
    lines = [
        "# pegrl's contact against MuJoCo's",
        "",
        f"MuJoCo {mujoco.__version__}, `mj_collision` on the MJCF of `pegrl scene` "
        f"(k_env = {scene.k():g} N/mm, μ = {g['pegrl_friction']:g}, "
        f"{int(g['pegrl_wall_staves'])} staves, hole {g['pegrl_hole_diameter_mm']:g} mm, "
        f"peg {g['pegrl_peg_diameter_mm']:g} × {g['pegrl_peg_length_mm']:g} mm). "
        f"{len(rows)} poses. Written by python/crosscheck/crosscheck.py.",
        "",
        "## Agreement",
        "",
        "| poses | n | class | penetration ≤ 0.01 mm | points ≤ 0.1 mm |",
        "|---|---|---|---|---|",
    ]
    bands = {"deepest ≤ 0.5 mm": (0.0, 0.5), "deepest 0.5–2 mm": (0.5, 2.0),
             "deepest > 2 mm": (2.0, math.inf)}
    cats = ["all"] + sorted({r.pose.category for r in rows}) + list(bands)
    for cat in cats:
        if cat in bands:
            lo, hi = bands[cat]
            sel = [r for r in rows if lo < max(r.pg_depth, r.mj_depth) <= hi
                   or (lo == 0.0 and max(r.pg_depth, r.mj_depth) == 0.0)]
        else:
            sel = [r for r in rows if cat == "all" or r.pose.category == cat]
        if not sel:
            continue
        lines.append(f"| {cat} | {len(sel)} | {100 * fraction(sel, 'class_ok'):.2f} % | "
                     f"{100 * fraction(sel, 'depth_ok'):.2f} % | {100 * fraction(sel, 'points_ok'):.2f} % |")
    classes = {}
    for r in rows:
        key = (klass(len(r.pg_regions)), klass(len(r.mj_regions)))
        classes[key] = classes.get(key, 0) + 1
    lines += ["", "Classes (pegrl → MuJoCo): " + ", ".join(
        f"{a} → {b}: {n}" for (a, b), n in sorted(classes.items())), ""]
    target_ok = all(fraction(rows, a) >= TARGET for a in ("class_ok", "depth_ok", "points_ok"))
    lines.append(f"Targets (≥ 99 % each): {'met' if target_ok else 'MISSED'}.")
    bad = [r for r in rows if not (r.class_ok and r.depth_ok and r.points_ok)]
    lines += ["", f"## Disagreements ({len(bad)}, every one; also disagreements.csv)", ""]
    lines.append("| pose | category | tilt ° | tip z mm | class pegrl/MuJoCo | depth pegrl/MuJoCo mm | points mm | why |")
    lines.append("|---|---|---|---|---|---|---|---|")
    with open(out / "disagreements.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["pose", "category", "tip_x_mm", "tip_y_mm", "tip_z_mm", "qw", "qx", "qy", "qz",
                    "class_pegrl", "class_mujoco", "depth_pegrl_mm", "depth_mujoco_mm",
                    "points_mm", "why"])
        for r in bad:
            why = explain(r.pose, r.pg, r.mj, g)
            w.writerow([r.index, r.pose.category, *[repr(float(x)) for x in [*r.pose.tip, *r.pose.quat]],
                        klass(len(r.pg_regions)), klass(len(r.mj_regions)),
                        f"{r.pg_depth:.6f}", f"{r.mj_depth:.6f}", f"{r.points:.4f}", why])
            lines.append(f"| {r.index} | {r.pose.category} | {r.pose.tilt_deg:.2f} | {r.pose.tip[2]:.3f} | "
                         f"{klass(len(r.pg_regions))}/{klass(len(r.mj_regions))} | "
                         f"{r.pg_depth:.4f}/{r.mj_depth:.4f} | {r.points:.3f} | {why} |")
    lines += ["", "## The force law (static normal force of the deepest contact of each region)", "",
              "MuJoCo: inverse dynamics at rest (qacc = 0) under the direct solref of `pegrl scene`; "
              "the law: k·δ at MuJoCo's own depth δ; pegrl: k·δ at pegrl's deepest point of the region, "
              "and pegrl's force on the region (its points share the part's stiffness).", "",
              "| k N/mm | MuJoCo cone | n | max \\|F_mj − kδ_mj\\| / kδ_mj | median F_mj / kδ_pegrl | "
              "predicted | median F_mj(region) / F_pegrl(region) |",
              "|---|---|---|---|---|---|---|"]
    for k in sorted({f["k"] for f in forces}):
        for mode in ("frictionless", "elliptic", "pyramidal"):
            sel = [f for f in forces if f["k"] == k and f["mode"] == mode and f["law"] > 0]
            if not sel:
                continue
            err = max(abs(f["mj_force"] - f["law"]) / f["law"] for f in sel)
            ratio = np.median([f["mj_force"] / f["pegrl_law"] for f in sel if f["pegrl_law"] > 0])
            share = np.median([f["mj_region_force"] / f["pegrl_force"] for f in sel if f["pegrl_force"] > 0])
            mu = sel[0]["mu"]
            predicted = 1.0 if mode != "pyramidal" else 2.0 / (mu * mu * (1 + mu * mu))
            lines.append(f"| {k:g} | {mode} | {len(sel)} | {err:.2e} | {ratio:.4f} | {predicted:.4f} | {share:.3f} |")
    lines += ["", "## Whitney's two-point depth (overlay: peg and hole 100 mm long)", "",
              "| tilt ° | l* mm | MuJoCo mm | pegrl mm | MuJoCo − pegrl mm |", "|---|---|---|---|---|"]
    for w_ in whit:
        lines.append(f"| {w_['tilt_deg']:g} | {w_['l_star']:.3f} | {w_['l_mujoco']:.3f} | "
                     f"{w_['l_pegrl']:.3f} | {w_['l_mujoco'] - w_['l_pegrl']:+.4f} |")
    lines += ["", "## The benchmark's pose sets (examples/bench_mujoco.rs)", "",
              "| set | n | class pegrl | class MuJoCo | class agreement |", "|---|---|---|---|---|"]
    for name, brows in bench.items():
        pc = sorted({klass(len(r.pg_regions)) for r in brows})
        mc = sorted({klass(len(r.mj_regions)) for r in brows})
        lines.append(f"| {name} | {len(brows)} | {'/'.join(pc)} | {'/'.join(mc)} | {100 * fraction(brows, 'class_ok'):.1f} % |")
    (out / "crosscheck.md").write_text("\n".join(lines) + "\n")
    if figure:
        draw(out / "crosscheck.png", rows, forces)
    return lines


def draw(path: Path, rows: list[Row], forces: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.8))
    touched = [r for r in rows if r.pg or r.mj]
    ok = [r for r in touched if r.depth_ok]
    off = [r for r in touched if not r.depth_ok]
    a.scatter([r.mj_depth for r in ok], [r.pg_depth for r in ok], s=6, label=f"agree ({len(ok)})")
    a.scatter([r.mj_depth for r in off], [r.pg_depth for r in off], s=14, c="red",
              label=f"differ by > 0.01 mm ({len(off)})")
    top = max([r.mj_depth for r in touched] + [r.pg_depth for r in touched] + [0.1])
    a.plot([0, top], [0, top], "k-", lw=0.6)
    a.set_xlabel("MuJoCo deepest penetration (mm)")
    a.set_ylabel("pegrl deepest penetration (mm)")
    a.set_title(f"Penetration, {len(rows)} poses ({len(touched)} in contact)")
    a.legend(loc="upper left", fontsize=8)
    styles = {"frictionless": "o", "elliptic": "x", "pyramidal": "^"}
    for k in sorted({f["k"] for f in forces}):
        for mode, marker in styles.items():
            sel = [f for f in forces if f["k"] == k and f["mode"] == mode and f["pegrl_law"] > 0]
            b.scatter([f["pegrl_law"] for f in sel], [f["mj_force"] for f in sel], s=8,
                      marker=marker, label=f"k = {k:g} N/mm, {mode}")
    b.set_xscale("log")
    b.set_yscale("log")
    lo = min([f["pegrl_law"] for f in forces if f["pegrl_law"] > 0] + [1e-3])
    hi = max([f["mj_force"] for f in forces] + [1.0])
    b.plot([lo, hi], [lo, hi], "k-", lw=0.6)
    b.set_xlabel("pegrl k·δ at its deepest point of the region (N)")
    b.set_ylabel("MuJoCo static normal force (N)")
    b.set_title("Force law (direct solref, at rest)")
    b.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pegrl", default="target/release/pegrl", help="the pegrl binary")
    ap.add_argument("--poses", type=int, default=2000, help="poses of the cross-check (≥ 10)")
    ap.add_argument("--seed", type=int, default=28)
    ap.add_argument("--out", type=Path, required=True, help="folder of crosscheck.md, "
                    "disagreements.csv, crosscheck.png and the benchmark's pose sets")
    ap.add_argument("--bench-poses", type=int, default=512, help="poses of each benchmark set")
    ap.add_argument("--whitney", default="3,4,5,6,7,8,9,10,11,12", help="tilts, degrees")
    ap.add_argument("--no-figure", action="store_true")
    ap.add_argument("--check", action="store_true", help="exit 1 unless MuJoCo's static force "
                    "is k·δ to 1e-6 without friction and with the elliptic cone, and both "
                    "engines' Whitney depths agree within 1e-3 mm (the agreement fractions "
                    "are measured and reported, not asserted)")
    args = ap.parse_args(argv)
    if args.poses < 10:
        ap.error(f"--poses must be at least 10, got {args.poses}")
    if not os.access(args.pegrl, os.X_OK):
        ap.error(f"--pegrl {args.pegrl}: not an executable")
    rng = np.random.default_rng(args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        pegrl_scene(args.pegrl, work / "scene.xml")
        scene = Scene.load(work / "scene.xml")
        poses = draw_poses(args.poses, scene.numeric, rng)
        rows = compare(args.pegrl, scene, poses, work)
        forces = force_law(args.pegrl, scene, rows, work)
        whit = whitney(args.pegrl, work, [float(x) for x in args.whitney.split(",") if x])
        sets = bench_sets(scene, rng, args.bench_poses)
        bench = {name: compare(args.pegrl, scene, ps, work) for name, ps in sets.items()}
        args.out.mkdir(parents=True, exist_ok=True)
        for name, ps in sets.items():
            write_poses(args.out / f"bench-{name}.csv", ps)
        lines = write_results(args.out, rows, forces, whit, bench, scene, not args.no_figure)
    print("\n".join(lines))
    if args.check:
        law = [f for f in forces if f["mode"] != "pyramidal" and f["law"] > 0
               and abs(f["mj_force"] - f["law"]) > 1e-6 * f["law"]]
        apart = [w_ for w_ in whit if not abs(w_["l_mujoco"] - w_["l_pegrl"]) <= 1e-3]
        if law or apart or not forces:
            print(f"crosscheck: {len(law)} static forces off k·δ, Whitney apart at "
                  f"{[w_['tilt_deg'] for w_ in apart]}°", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
