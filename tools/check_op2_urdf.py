#!/usr/bin/env python3
"""Check assets/op2/op2_arms.urdf against the OP2 reference facts (op2_arm_kinematics.json).

    python3 tools/check_op2_urdf.py [--urdf PATH] [--ref PATH] [--samples N] [--tol 1e-6]

Standard library only. What it checks:
  * structure: links, the six arm joints (names, types, parent/child), the two hand-tip frames;
  * every joint's origin, axis, limits (position: Webots mechanical range; effort and velocity:
    MX-28 at 12 V) and dynamics against the JSON;
  * every link's mass, centre of mass and inertia tensor against the JSON, and that each tensor
    is physically valid;
  * every collision primitive against the JSON's suggested primitive (capsules are written as
    cylinders, see assets/op2/README.md);
  * forward kinematics: the URDF chain against a chain built from the JSON joint table, for the
    fixture poses, a grid over the joint limits and random angles (hand tips, every link frame's
    origin and orientation; limit --tol, default 1e-6 m);
  * the JSON fixtures (fk_check poses, body_frame points, end-effector points). These are printed
    to 4 decimals in the JSON, so they are compared with the URDF after allowing for that
    rounding: what is left must be under --tol; the raw difference is printed too;
  * the torso-frame convention (origin centred between the shoulder-pitch axes, at their height);
  * no overlap between non-adjacent collision shapes in the zero pose.

Exit status: 0 all checks pass, 1 a check failed, 2 a file is missing or unreadable.
The reference JSON is looked for at --ref, $OP2_REFERENCE_JSON, <repo>/shared/reference/op2/ and
<repo>/../shared/reference/op2/.
"""
import argparse
import json
import math
import os
import random
import sys
import xml.etree.ElementTree as ET

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_URDF = os.path.join(REPO, "assets", "op2", "op2_arms.urdf")
REF_NAME = os.path.join("shared", "reference", "op2", "op2_arm_kinematics.json")

ROOT = "body_link"
ARM_JOINTS = ["l_sho_pitch", "l_sho_roll", "l_el", "r_sho_pitch", "r_sho_roll", "r_el"]
SIDES = {"left": "l", "right": "r"}
TIP_LINK = {"left": "l_hand_tip", "right": "r_hand_tip"}
TIP_JOINT = {"left": "l_hand_tip_joint", "right": "r_hand_tip_joint"}
SUPPLY_VOLTAGE = 12.0  # MX-28 rating used for effort and velocity (see assets/op2/README.md)
EXACT = 1e-12  # for numbers the URDF copies from the JSON


# ----------------------------------------------------------------------------- small maths
def mat_mul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def mat_vec(a, v):
    return [sum(a[i][k] * v[k] for k in range(3)) for i in range(3)]


def transpose(a):
    return [[a[j][i] for j in range(3)] for i in range(3)]


def add(a, b):
    return [a[i] + b[i] for i in range(3)]


def sub(a, b):
    return [a[i] - b[i] for i in range(3)]


def scale(v, s):
    return [x * s for x in v]


def dot(a, b):
    return sum(a[i] * b[i] for i in range(3))


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def norm(v):
    return math.sqrt(dot(v, v))


def identity():
    return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]


def rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]


def rot_rpy(rpy):
    """URDF fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return mat_mul(rot_z(rpy[2]), mat_mul(rot_y(rpy[1]), rot_x(rpy[0])))


def rot_axis(axis, q):
    """Rotation by q about a unit axis (Rodrigues)."""
    n = norm(axis)
    x, y, z = (a / n for a in axis)
    c, s, t = math.cos(q), math.sin(q), 1.0 - math.cos(q)
    return [
        [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
        [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
        [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
    ]


def compose(t1, t2):
    """(R1, p1) * (R2, p2)."""
    r1, p1 = t1
    r2, p2 = t2
    return (mat_mul(r1, r2), add(mat_vec(r1, p2), p1))


def apply(t, p):
    return add(mat_vec(t[0], p), t[1])


def max_abs(a, b):
    return max(abs(x - y) for x, y in zip(a, b))


def mat_max_abs(a, b):
    return max(abs(a[i][j] - b[i][j]) for i in range(3) for j in range(3))


def sym_eigenvalues(m):
    """Eigenvalues of a symmetric 3x3 matrix (trigonometric method), ascending."""
    p1 = m[0][1] ** 2 + m[0][2] ** 2 + m[1][2] ** 2
    q = (m[0][0] + m[1][1] + m[2][2]) / 3.0
    if p1 == 0.0:
        return sorted([m[0][0], m[1][1], m[2][2]])
    p2 = sum((m[i][i] - q) ** 2 for i in range(3)) + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    b = [[(m[i][j] - (q if i == j else 0.0)) / p for j in range(3)] for i in range(3)]
    det_b = (b[0][0] * (b[1][1] * b[2][2] - b[1][2] * b[2][1])
             - b[0][1] * (b[1][0] * b[2][2] - b[1][2] * b[2][0])
             + b[0][2] * (b[1][0] * b[2][1] - b[1][1] * b[2][0]))
    r = max(-1.0, min(1.0, det_b / 2.0))
    phi = math.acos(r) / 3.0
    e1 = q + 2.0 * p * math.cos(phi)
    e3 = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    e2 = 3.0 * q - e1 - e3
    return sorted([e1, e2, e3])


# ----------------------------------------------------------------------------- JSON with decimals
class Num(float):
    """A float that remembers how many decimals the JSON printed it with."""

    def __new__(cls, text):
        obj = float.__new__(cls, text)
        mant = text.lower().split("e")[0]
        dp = len(mant.split(".")[1]) if "." in mant else 0
        if "e" in text.lower():
            dp -= int(text.lower().split("e")[1])
        obj.dp = max(dp, 0)
        return obj


def max_decimals(node):
    if isinstance(node, Num):
        return node.dp
    if isinstance(node, dict):
        return max([max_decimals(v) for v in node.values()] + [0])
    if isinstance(node, list):
        return max([max_decimals(v) for v in node] + [0])
    return 0


def vec(v):
    return [float(x) for x in v]


# ----------------------------------------------------------------------------- URDF model
def floats(text, n, what):
    parts = (text or "").split()
    if len(parts) != n:
        raise ValueError("%s: expected %d numbers, got %r" % (what, n, text))
    return [float(x) for x in parts]


def parse_origin(el, what):
    o = el.find("origin")
    if o is None:
        return [0.0] * 3, [0.0] * 3
    return (floats(o.get("xyz", "0 0 0"), 3, what + " origin xyz"),
            floats(o.get("rpy", "0 0 0"), 3, what + " origin rpy"))


def parse_urdf(path):
    root = ET.parse(path).getroot()
    if root.tag != "robot":
        raise ValueError("root element is <%s>, not <robot>" % root.tag)
    links, joints = {}, {}
    for le in root.findall("link"):
        name = le.get("name")
        if name in links:
            raise ValueError("duplicate link %s" % name)
        link = {"name": name, "inertial": None, "collisions": [], "visuals": len(le.findall("visual"))}
        ie = le.find("inertial")
        if ie is not None:
            xyz, rpy = parse_origin(ie, name + " inertial")
            ine = ie.find("inertia")
            link["inertial"] = {
                "xyz": xyz, "rpy": rpy, "mass": float(ie.find("mass").get("value")),
                "I": {k: float(ine.get(k)) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")},
            }
        for ce in le.findall("collision"):
            xyz, rpy = parse_origin(ce, name + " collision")
            g = list(ce.find("geometry"))[0]
            if g.tag == "box":
                geom = {"type": "box", "size": floats(g.get("size"), 3, name + " box size")}
            elif g.tag == "cylinder":
                geom = {"type": "cylinder", "radius": float(g.get("radius")), "length": float(g.get("length"))}
            elif g.tag == "sphere":
                geom = {"type": "sphere", "radius": float(g.get("radius"))}
            else:
                geom = {"type": g.tag}
            link["collisions"].append({"name": ce.get("name"), "xyz": xyz, "rpy": rpy, "geom": geom})
        links[name] = link
    for je in root.findall("joint"):
        name = je.get("name")
        if name in joints:
            raise ValueError("duplicate joint %s" % name)
        xyz, rpy = parse_origin(je, name)
        ax = je.find("axis")
        lim = je.find("limit")
        dyn = je.find("dynamics")
        joints[name] = {
            "name": name, "type": je.get("type"),
            "parent": je.find("parent").get("link"), "child": je.find("child").get("link"),
            "xyz": xyz, "rpy": rpy,
            "axis": floats(ax.get("xyz"), 3, name + " axis") if ax is not None else [1.0, 0.0, 0.0],
            "limit": None if lim is None else {k: float(lim.get(k)) for k in ("lower", "upper", "effort", "velocity")
                                               if lim.get(k) is not None},
            "dynamics": None if dyn is None else {k: float(dyn.get(k)) for k in ("damping", "friction")
                                                  if dyn.get(k) is not None},
        }
    return links, joints


class Chain:
    """Forward kinematics over a tree of joints (URDF semantics)."""

    def __init__(self, joints, root):
        self.root = root
        self.by_child = {j["child"]: j for j in joints.values()}
        self.joints = joints

    def joint_transform(self, j, q):
        t = (rot_rpy(j["rpy"]), list(j["xyz"]))
        if j["type"] in ("revolute", "continuous"):
            t = compose(t, (rot_axis(j["axis"], q.get(j["name"], 0.0)), [0.0, 0.0, 0.0]))
        return t

    def frame(self, link, q):
        path = []
        while link != self.root:
            j = self.by_child[link]
            path.append(j)
            link = j["parent"]
        t = (identity(), [0.0, 0.0, 0.0])
        for j in reversed(path):
            t = compose(t, self.joint_transform(j, q))
        return t


def json_joint_dicts(ref):
    out = {}
    for j in ref["joints"]:
        out[j["name"]] = {"name": j["name"], "type": j["type"], "parent": j["parent"], "child": j["child"],
                          "xyz": vec(j["origin_xyz"]), "rpy": vec(j["origin_rpy"]), "axis": vec(j["axis"])}
    for side, s in SIDES.items():
        ee = ref["end_effectors"][side]
        out[TIP_JOINT[side]] = {"name": TIP_JOINT[side], "type": "fixed", "parent": ee["link"],
                                "child": TIP_LINK[side], "xyz": vec(ee["point"]), "rpy": [0.0, 0.0, 0.0],
                                "axis": [1.0, 0.0, 0.0]}
    return out


# ----------------------------------------------------------------------------- collision distance
def segment_segment_distance(p1, q1, p2, q2):
    """Closest distance between segments p1q1 and p2q2 (Ericson, Real-Time Collision Detection)."""
    d1, d2, r = sub(q1, p1), sub(q2, p2), sub(p1, p2)
    a, e, f = dot(d1, d1), dot(d2, d2), dot(d2, r)
    if a <= 1e-18 and e <= 1e-18:
        return norm(r)
    if a <= 1e-18:
        s, t = 0.0, min(max(f / e, 0.0), 1.0)
    else:
        c = dot(d1, r)
        if e <= 1e-18:
            t, s = 0.0, min(max(-c / a, 0.0), 1.0)
        else:
            b = dot(d1, d2)
            den = a * e - b * b
            s = min(max((b * f - c * e) / den, 0.0), 1.0) if den > 1e-18 else 0.0
            t = (b * s + f) / e
            if t < 0.0:
                t, s = 0.0, min(max(-c / a, 0.0), 1.0)
            elif t > 1.0:
                t, s = 1.0, min(max((b - c) / a, 0.0), 1.0)
    return norm(sub(add(p1, scale(d1, s)), add(p2, scale(d2, t))))


def point_box_distance(p, box):
    local = mat_vec(transpose(box["R"]), sub(p, box["c"]))
    d = [max(abs(local[i]) - box["h"][i], 0.0) for i in range(3)]
    return norm(d)


def segment_box_distance(a, b, box):
    """Distance from a segment to a box: convex in the segment parameter, so ternary search."""
    lo, hi = 0.0, 1.0
    f = lambda t: point_box_distance(add(a, scale(sub(b, a), t)), box)
    for _ in range(200):
        m1, m2 = lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0
        if f(m1) <= f(m2):
            hi = m2
        else:
            lo = m1
    return min(f(0.0), f(1.0), f((lo + hi) / 2.0))


def box_box_gap(b1, b2):
    """Largest separating-axis gap (a lower bound on the distance; <= 0 means overlap)."""
    u1 = [[b1["R"][r][c] for r in range(3)] for c in range(3)]
    u2 = [[b2["R"][r][c] for r in range(3)] for c in range(3)]
    axes = u1 + u2 + [cross(a, b) for a in u1 for b in u2]
    best = -math.inf
    for ax in axes:
        n = norm(ax)
        if n < 1e-9:
            continue
        ax = scale(ax, 1.0 / n)
        r1 = sum(b1["h"][i] * abs(dot(ax, u1[i])) for i in range(3))
        r2 = sum(b2["h"][i] * abs(dot(ax, u2[i])) for i in range(3))
        gap = abs(dot(sub(b2["c"], b1["c"]), ax)) - r1 - r2
        best = max(best, gap)
    return best


def world_shapes(links, chain, q):
    shapes = []
    for name, link in links.items():
        t_link = chain.frame(name, q)
        for c in link["collisions"]:
            t = compose(t_link, (rot_rpy(c["rpy"]), c["xyz"]))
            g = c["geom"]
            if g["type"] == "box":
                shapes.append({"link": name, "name": c["name"], "kind": "box", "R": t[0], "c": t[1],
                               "h": [s / 2.0 for s in g["size"]]})
            elif g["type"] == "cylinder" and (c["name"] or "").endswith("_capsule"):
                half = g["length"] / 2.0 - g["radius"]
                zaxis = [t[0][0][2], t[0][1][2], t[0][2][2]]
                shapes.append({"link": name, "name": c["name"], "kind": "capsule", "r": g["radius"],
                               "a": add(t[1], scale(zaxis, half)), "b": sub(t[1], scale(zaxis, half))})
            else:
                shapes.append({"link": name, "name": c["name"], "kind": g["type"]})
    return shapes


def shape_distance(s1, s2):
    kinds = (s1["kind"], s2["kind"])
    if kinds == ("capsule", "capsule"):
        return segment_segment_distance(s1["a"], s1["b"], s2["a"], s2["b"]) - s1["r"] - s2["r"]
    if kinds == ("capsule", "box"):
        return segment_box_distance(s1["a"], s1["b"], s2) - s1["r"]
    if kinds == ("box", "capsule"):
        return segment_box_distance(s2["a"], s2["b"], s1) - s2["r"]
    if kinds == ("box", "box"):
        return box_box_gap(s1, s2)
    return None


# ----------------------------------------------------------------------------- checks
class Report:
    def __init__(self):
        self.failures = []

    def check(self, ok, what):
        if not ok:
            self.failures.append(what)
        return ok

    def close(self, got, want, tol, what):
        ok = all(abs(g - w) <= tol for g, w in zip(got, want)) and len(got) == len(want)
        return self.check(ok, "%s: got %s, want %s (tol %g)" % (what, list(got), list(want), tol))


def find_ref(arg):
    if arg:
        return arg if os.path.isfile(arg) else None
    cands = []
    if os.environ.get("OP2_REFERENCE_JSON"):
        cands.append(os.environ["OP2_REFERENCE_JSON"])
    cands += [os.path.join(REPO, REF_NAME), os.path.join(os.path.dirname(REPO), REF_NAME)]
    for c in cands:
        if c and os.path.isfile(c):
            return c
    return None


def check_structure(rep, links, joints, ref):
    expected_links = {ROOT, TIP_LINK["left"], TIP_LINK["right"]} | {j["child"] for j in ref["joints"]}
    rep.check(set(links) == expected_links,
              "links: got %s, want %s" % (sorted(links), sorted(expected_links)))
    expected_joints = set(ARM_JOINTS) | set(TIP_JOINT.values())
    rep.check(set(joints) == expected_joints,
              "joints: got %s, want %s" % (sorted(joints), sorted(expected_joints)))
    rep.check(set(j["name"] for j in ref["joints"]) == set(ARM_JOINTS),
              "JSON joint names differ from %s" % ARM_JOINTS)
    children = [j["child"] for j in joints.values()]
    rep.check(len(children) == len(set(children)), "a link has two parent joints")
    rep.check(ROOT not in children, "%s must be the root (it is a joint's child)" % ROOT)
    roots = [l for l in links if l not in children]
    rep.check(roots == [ROOT], "the tree must have exactly one root, %s; roots: %s" % (ROOT, roots))
    for j in joints.values():
        rep.check(j["parent"] in links and j["child"] in links, "joint %s names a missing link" % j["name"])
    for side in SIDES:
        tip = links.get(TIP_LINK[side])
        if tip is not None:
            rep.check(tip["inertial"] is None and not tip["collisions"] and not tip["visuals"],
                      "%s must be an empty frame link" % TIP_LINK[side])


def check_joints(rep, joints, ref):
    stall = {float(s["voltage"]): float(s["torque"]) for s in ref["servo"]["stall_torque"]}
    speed = {float(s["voltage"]): s for s in ref["servo"]["no_load_speed"]}
    effort = stall[SUPPLY_VOLTAGE]
    velocity = float(speed[SUPPLY_VOLTAGE]["rad_s"])
    rep.check(abs(velocity - float(speed[SUPPLY_VOLTAGE]["rpm"]) * 2.0 * math.pi / 60.0) < 1e-4,
              "JSON no-load speed at %g V: rad_s disagrees with rpm" % SUPPLY_VOLTAGE)
    rpy_dp = max_decimals([j["origin_rpy"] for j in ref["joints"]])
    rpy_tol = 0.5 * 10.0 ** -rpy_dp + 1e-12
    for jr in ref["joints"]:
        name = jr["name"]
        j = joints.get(name)
        if not rep.check(j is not None, "joint %s missing" % name):
            continue
        rep.check(j["type"] == jr["type"] == "revolute", "%s: type %s, want revolute" % (name, j["type"]))
        rep.check(j["parent"] == jr["parent"] and j["child"] == jr["child"],
                  "%s: %s -> %s, want %s -> %s" % (name, j["parent"], j["child"], jr["parent"], jr["child"]))
        rep.close(j["xyz"], vec(jr["origin_xyz"]), EXACT, name + " origin xyz")
        # The JSON prints rpy rounded to 6 decimals; the URDF writes the exact multiple of pi/4.
        rep.close(j["rpy"], vec(jr["origin_rpy"]), rpy_tol, name + " origin rpy")
        for a in j["rpy"]:
            k = a / (math.pi / 4.0)
            rep.check(abs(k - round(k)) < 1e-15, "%s: rpy %r is not a double-precision multiple of pi/4" % (name, a))
        rep.close(j["axis"], vec(jr["axis"]), EXACT, name + " axis")
        rep.check(abs(norm(j["axis"]) - 1.0) < EXACT, "%s: axis is not a unit vector" % name)
        lim, mech = j["limit"] or {}, jr["limits_webots_mechanical"]
        for key, want in (("lower", mech["lower"]), ("upper", mech["upper"]),
                          ("effort", effort), ("velocity", velocity)):
            rep.check(key in lim and abs(lim[key] - float(want)) <= EXACT,
                      "%s: limit %s = %s, want %s" % (name, key, lim.get(key), want))
        rep.check(lim.get("lower", 1) < 0.0 < lim.get("upper", -1), "%s: the zero pose is outside the limits" % name)
        dyn = j["dynamics"] or {}
        for key, want in (("damping", mech["damping_constant"]), ("friction", mech["static_friction"])):
            rep.check(key in dyn and abs(dyn[key] - float(want)) <= EXACT,
                      "%s: dynamics %s = %s, want %s" % (name, key, dyn.get(key), want))
    for side in SIDES:
        j = joints.get(TIP_JOINT[side])
        ee = ref["end_effectors"][side]
        if not rep.check(j is not None, "%s missing" % TIP_JOINT[side]):
            continue
        rep.check(j["type"] == "fixed" and j["parent"] == ee["link"] and j["child"] == TIP_LINK[side],
                  "%s: must be fixed, %s -> %s" % (TIP_JOINT[side], ee["link"], TIP_LINK[side]))
        rep.close(j["xyz"], vec(ee["point"]), EXACT, TIP_JOINT[side] + " origin (hand-tip point)")
        rep.close(j["rpy"], [0.0, 0.0, 0.0], EXACT, TIP_JOINT[side] + " rpy")
    return effort, velocity


def check_inertials(rep, links, ref):
    for lr in ref["links"]:
        name = lr["name"]
        link = links.get(name)
        if not rep.check(link is not None and link["inertial"] is not None, "link %s or its inertial missing" % name):
            continue
        ine = link["inertial"]
        if name == ROOT:
            # Webots' torso COM/inertia look like placeholders (README); use the uniform box.
            alt = lr["alt_inertia_box_robotis_op_common"]
            want_mass, want_com = float(alt["mass"]), vec(alt["box_center"])
            want_i = {"ixx": alt["ixx"], "iyy": alt["iyy"], "izz": alt["izz"], "ixy": 0.0, "ixz": 0.0, "iyz": 0.0}
            sx, sy, sz = vec(alt["box_size"])
            m = want_mass
            box = {"ixx": m * (sy * sy + sz * sz) / 12.0, "iyy": m * (sx * sx + sz * sz) / 12.0,
                   "izz": m * (sx * sx + sy * sy) / 12.0}
            for k, v in box.items():
                rep.check(abs(ine["I"][k] - v) <= 1e-9 * v, "%s %s = %r is not the box inertia %r" % (name, k, ine["I"][k], v))
            rep.check(abs(want_mass - float(lr["mass_kg"])) < 1e-6, "torso masses in the JSON disagree")
        else:
            want_mass, want_com = float(lr["mass_kg"]), vec(lr["com_xyz"])
            want_i = lr["inertia_about_com_kg_m2"]
        rep.check(abs(ine["mass"] - want_mass) <= EXACT, "%s mass %r, want %r" % (name, ine["mass"], want_mass))
        rep.check(abs(ine["mass"] - float(lr["mass_robotis_urdf_kg"])) <= 0.01 * ine["mass"],
                  "%s mass %r disagrees with the ROBOTIS URDF mass %r by over 1%%" % (name, ine["mass"], lr["mass_robotis_urdf_kg"]))
        rep.close(ine["xyz"], want_com, EXACT, name + " centre of mass")
        rep.close(ine["rpy"], [0.0, 0.0, 0.0], EXACT, name + " inertial rpy")
        for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            rep.check(abs(ine["I"][k] - float(want_i[k])) <= EXACT, "%s %s = %r, want %r" % (name, k, ine["I"][k], want_i[k]))
        I = ine["I"]
        mat = [[I["ixx"], I["ixy"], I["ixz"]], [I["ixy"], I["iyy"], I["iyz"]], [I["ixz"], I["iyz"], I["izz"]]]
        ev = sym_eigenvalues(mat)
        rep.check(ev[0] > 0.0, "%s inertia is not positive definite: %s" % (name, ev))
        rep.check(ev[0] + ev[1] >= ev[2] * (1.0 - 1e-9), "%s principal moments break the triangle inequality: %s" % (name, ev))


def check_collisions(rep, links, ref):
    for lr in ref["links"]:
        name = lr["name"]
        link = links.get(name)
        prim = lr["collision_suggested_primitive"]
        if link is None:
            continue
        cols = link["collisions"]
        if not rep.check(len(cols) == 1, "%s: %d collision shapes, want 1" % (name, len(cols))):
            continue
        c = cols[0]
        g = c["geom"]
        if prim["shape"] == "box":
            rep.check(g["type"] == "box", "%s: collision is %s, want box" % (name, g["type"]))
            if g["type"] == "box":
                rep.close(g["size"], vec(prim["size"]), EXACT, name + " box size")
            rep.close(c["xyz"], vec(prim["center"]), EXACT, name + " box centre")
            rep.close(c["rpy"], [0.0, 0.0, 0.0], EXACT, name + " box rpy")
        elif prim["shape"] == "capsule":
            ok = g["type"] == "cylinder" and (c["name"] or "").endswith("_capsule")
            if not rep.check(ok, "%s: a capsule must be a cylinder whose collision name ends in _capsule" % name):
                continue
            a, b, r = vec(prim["segment_a"]), vec(prim["segment_b"]), float(prim["radius"])
            seg = sub(b, a)
            rep.check(abs(g["radius"] - r) <= EXACT, "%s capsule radius %r, want %r" % (name, g["radius"], r))
            rep.check(abs(g["length"] - (norm(seg) + 2.0 * r)) <= EXACT,
                      "%s cylinder length %r, want segment + 2r = %r" % (name, g["length"], norm(seg) + 2.0 * r))
            rep.close(c["xyz"], scale(add(a, b), 0.5), EXACT, name + " capsule centre")
            zaxis = [row[2] for row in rot_rpy(c["rpy"])]
            rep.check(norm(cross(zaxis, seg)) <= EXACT * norm(seg), "%s capsule axis is not along its segment" % name)
        else:
            rep.check(False, "%s: unknown suggested primitive %s" % (name, prim["shape"]))


def report_bbox_overhang(links, ref):
    """Informational: how far each primitive's box in link axes reaches past the mesh bounding box."""
    print("Collision primitives vs mesh bounding boxes (JSON links[].mesh), overhang beyond the bbox:")
    for lr in ref["links"]:
        link, mesh = links.get(lr["name"]), lr.get("mesh")
        if link is None or not mesh or len(link["collisions"]) != 1:
            continue
        c = link["collisions"][0]
        g = c["geom"]
        R = rot_rpy(c["rpy"])
        if g["type"] == "box":
            h = [sum(abs(R[i][k]) * g["size"][k] / 2.0 for k in range(3)) for i in range(3)]
        elif g["type"] == "cylinder" and (c["name"] or "").endswith("_capsule"):
            half = g["length"] / 2.0 - g["radius"]
            h = [abs(R[i][2]) * half + g["radius"] for i in range(3)]
        else:
            continue
        lo, hi = vec(mesh["bbox_min"]), vec(mesh["bbox_max"])
        over = []
        for i, axis in enumerate("xyz"):
            below, above = lo[i] - (c["xyz"][i] - h[i]), (c["xyz"][i] + h[i]) - hi[i]
            if below > 1e-9:
                over.append("%s- %.4f" % (axis, below))
            if above > 1e-9:
                over.append("%s+ %.4f" % (axis, above))
        print("  %-18s %-20s %s" % (lr["name"], c["name"], ", ".join(over) if over else "inside"))


def sample_poses(ref, n_random, seed=20240611):
    lims = {j["name"]: j["limits_webots_mechanical"] for j in ref["joints"]}
    poses = [("zero", {})]
    for name, p in ref["fk_check"]["poses"].items():
        poses.append(("fixture " + name, {k: float(v) for k, v in p["q"].items()}))
    grid = []
    for side in ("l", "r"):
        names = [side + "_sho_pitch", side + "_sho_roll", side + "_el"]
        vals = [[float(lims[n]["lower"]), float(lims[n]["lower"]) / 2.0, 0.0,
                 float(lims[n]["upper"]) / 2.0, float(lims[n]["upper"])] for n in names]
        grid.append([dict(zip(names, (a, b, c))) for a in vals[0] for b in vals[1] for c in vals[2]])
    for i, (lq, rq) in enumerate(zip(grid[0], grid[1])):
        poses.append(("limit grid %d" % i, dict(lq, **rq)))
    rng = random.Random(seed)
    for i in range(n_random):
        if i % 2 == 0:  # inside the limits
            q = {n: rng.uniform(float(lims[n]["lower"]), float(lims[n]["upper"])) for n in ARM_JOINTS}
        else:  # FK must agree for any angle, not only reachable ones
            q = {n: rng.uniform(-2.0 * math.pi, 2.0 * math.pi) for n in ARM_JOINTS}
        poses.append(("random %d" % i, q))
    return poses


def check_fk_against_table(rep, links, urdf_chain, ref_chain, poses, tol):
    frames = [l for l in links if l != ROOT]
    worst_tip = (0.0, None)
    worst_frame = (0.0, None)
    worst_rot = (0.0, None)
    for label, q in poses:
        for link in frames:
            tu, tr = urdf_chain.frame(link, q), ref_chain.frame(link, q)
            e = max_abs(tu[1], tr[1])
            er = mat_max_abs(tu[0], tr[0])
            if link in TIP_LINK.values():
                if e >= worst_tip[0]:
                    worst_tip = (e, "%s, %s" % (label, link))
            elif e >= worst_frame[0]:
                worst_frame = (e, "%s, %s" % (label, link))
            if er >= worst_rot[0]:
                worst_rot = (er, "%s, %s" % (label, link))
    print("FK vs JSON joint table (%d poses, every link frame):" % len(poses))
    print("  hand tips     max |error| %.3e m   (%s)" % worst_tip)
    print("  link origins  max |error| %.3e m   (%s)" % worst_frame)
    print("  orientations  max |error| %.3e     (%s)" % worst_rot)
    rep.check(worst_tip[0] <= tol, "FK hand-tip error vs JSON joint table %.3e m > %g m" % (worst_tip[0], tol))
    rep.check(worst_frame[0] <= tol, "FK link-origin error vs JSON joint table %.3e m > %g m" % (worst_frame[0], tol))
    rep.check(worst_rot[0] <= tol, "FK orientation error vs JSON joint table %.3e > %g" % (worst_rot[0], tol))
    return worst_tip[0]


def check_fixtures(rep, ref, chain, lims, tol):
    fk = ref["fk_check"]
    # decimals the JSON prints its points with (the q angles are inputs, not counted)
    points = [v for pose in fk["poses"].values() for k, v in pose.items() if k != "q"]
    points += [ref["body_frame"][k] for k in ("shoulder_pitch_joint_origins", "shoulder_roll_axes_in_body")]
    points += [ref["end_effectors"][side]["point"] for side in SIDES]
    dp = max_decimals(points)
    rounding = 0.5 * 10.0 ** -dp
    suffix_link = {"shoulder_roll_origin": "{s}_sho_roll_link", "elbow_origin": "{s}_el_link",
                   "hand_tip": "{s}_hand_tip"}
    rows = []  # (label, got, want)
    for pname, pose in fk["poses"].items():
        q = {k: float(v) for k, v in pose["q"].items()}
        rep.check(set(q) <= set(ARM_JOINTS), "fixture %s names unknown joints %s" % (pname, sorted(set(q) - set(ARM_JOINTS))))
        outside = [k for k, v in q.items() if not (lims[k]["lower"] <= v <= lims[k]["upper"])]
        if outside:
            print("  note: fixture %-34s is outside the joint limits at %s (kinematic check only)" % (pname, ", ".join(sorted(outside))))
        for key, want in pose.items():
            if key == "q":
                continue
            side, _, what = key.partition("_")
            if not rep.check(side in SIDES and what in suffix_link, "fixture %s: unrecognised key %s" % (pname, key)):
                continue
            link = suffix_link[what].format(s=SIDES[side])
            rows.append(("%s %s" % (pname, key), chain.frame(link, q)[1], vec(want)))
    bf = ref["body_frame"]
    for side, s in SIDES.items():
        rows.append(("body_frame shoulder_pitch_joint_origins " + side,
                     chain.frame(s + "_sho_pitch_link", {})[1], vec(bf["shoulder_pitch_joint_origins"][side])))
        rows.append(("body_frame shoulder_roll_axes_in_body " + side,
                     chain.frame(s + "_sho_roll_link", {})[1], vec(bf["shoulder_roll_axes_in_body"][side])))
        ee = ref["end_effectors"][side]
        t_el = chain.frame(ee["link"], {})
        tip_in_el = apply((transpose(t_el[0]), scale(mat_vec(transpose(t_el[0]), t_el[1]), -1.0)),
                          chain.frame(TIP_LINK[side], {})[1])
        rows.append(("end_effectors %s point in %s" % (side, ee["link"]), tip_in_el, vec(ee["point"])))
    raw = max(max_abs(g, w) for _, g, w in rows)
    excess = 0.0
    worst = "none"
    for label, got, want in rows:
        e = max(max(abs(g - w) - rounding, 0.0) for g, w in zip(got, want))
        if e > excess:
            excess, worst = e, label
        rep.check(e <= tol, "fixture %s: got %s, want %s (beyond the JSON's %d-decimal rounding by %.3e m)"
                  % (label, ["%.6f" % x for x in got], want, dp, e))
    print("JSON fixtures (%d points: fk_check poses, body_frame, end_effectors), printed to %d decimals:" % (len(rows), dp))
    for label, got, want in rows:
        if label.endswith("_hand_tip"):
            print("  %-50s (%9.6f, %9.6f, %9.6f)  JSON %-26s |err| %.2e m"
                  % (label, got[0], got[1], got[2], "(%s)" % ", ".join("%g" % w for w in want), max_abs(got, want)))
    print("  raw max |error|                      %.3e m" % raw)
    print("  max |error| beyond the +-%.0e rounding %.3e m   (%s)" % (rounding, excess, worst))
    skipped = [k for k in ("head_pan_origin", "head_tilt_axis", "hip_yaw_origins") if k in bf]
    if skipped:
        print("  not modelled here (head, legs): body_frame " + ", ".join(skipped))
    return raw, excess


def check_geometry_summary(rep, chain, ref):
    g = ref.get("arm_geometry_summary", {})
    # elbows straight, upper arms vertical (the arms_straight_down pose, exact angles)
    straight = {"l_sho_roll": math.pi / 4.0, "r_sho_roll": -math.pi / 4.0, "l_el": math.pi / 2.0, "r_el": -math.pi / 2.0}
    for side, s in SIDES.items():
        sign = 1.0 if side == "left" else -1.0
        roll = chain.frame(s + "_sho_roll_link", {})
        el_in_roll = chain.joint_transform(chain.joints[s + "_el"], {})[1]
        tip_in_el = chain.joints[TIP_JOINT[side]]["xyz"]
        t_roll = chain.frame(s + "_sho_roll_link", straight)
        tip = chain.frame(TIP_LINK[side], straight)
        tip_in_roll = mat_vec(transpose(t_roll[0]), sub(tip[1], t_roll[1]))
        pitch = chain.frame(s + "_sho_pitch_link", straight)
        tip_in_pitch = mat_vec(transpose(pitch[0]), sub(tip[1], pitch[1]))
        items = [
            ("shoulder_roll_axis_lateral_offset_from_centre", sign * roll[1][1]),
            ("shoulder_roll_axis_below_pitch_axis", -roll[1][2]),
            ("upper_arm_length_roll_axis_to_elbow_axis", -el_in_roll[2]),
            ("elbow_axis_forward_offset_from_roll_axis", el_in_roll[0]),
            ("lower_arm_length_elbow_axis_to_tip", -tip_in_el[2]),
            ("forearm_centreline_offset_from_elbow_axis", -tip_in_el[0]),
            ("straight_arm_reach_from_roll_axis", -tip_in_roll[2]),
            ("straight_arm_reach_from_pitch_axis", -tip_in_pitch[2]),
        ]
        for key, got in items:
            if key in g:
                rep.check(abs(got - float(g[key])) <= 1e-9, "arm_geometry_summary %s (%s): %r, want %r" % (key, side, got, g[key]))
        rep.check(abs(tip_in_roll[0]) <= 1e-9, "%s: with the elbow straight the tip is not on the roll-axis line" % side)


def check_body_frame(rep, joints):
    l, r = joints.get("l_sho_pitch"), joints.get("r_sho_pitch")
    if l is None or r is None:
        return
    mid = scale(add(l["xyz"], r["xyz"]), 0.5)
    rep.close(mid, [0.0, 0.0, 0.0], EXACT, "body_link origin vs midpoint of the shoulder-pitch joint origins")
    for j in (l, r):
        axis_world = mat_vec(rot_rpy(j["rpy"]), j["axis"])
        rep.check(norm(cross(axis_world, [0.0, 1.0, 0.0])) <= EXACT, "%s axis is not along body y" % j["name"])
        # the axis line passes through the body origin: the origin's offset is along the axis
        rep.check(norm(cross(j["xyz"], [0.0, 1.0, 0.0])) <= EXACT,
                  "%s axis line does not pass through the body_link origin (height/forward offset)" % j["name"])
    print("Torso frame: body_link origin is on both shoulder-pitch axes, midway between them "
          "(offset 0 0 0 m; no extra root link needed)")


def check_zero_pose_clearance(rep, links, joints, chain):
    adjacent = {frozenset((j["parent"], j["child"])) for j in joints.values()}
    shapes = world_shapes(links, chain, {})
    worst = (math.inf, None)
    for i in range(len(shapes)):
        for k in range(i + 1, len(shapes)):
            a, b = shapes[i], shapes[k]
            if a["link"] == b["link"] or frozenset((a["link"], b["link"])) in adjacent:
                continue
            d = shape_distance(a, b)
            if not rep.check(d is not None, "no distance for %s vs %s" % (a["name"], b["name"])):
                continue
            if d < worst[0]:
                worst = (d, "%s vs %s" % (a["name"], b["name"]))
            rep.check(d > 0.0, "zero pose: %s and %s overlap (%.4f m)" % (a["name"], b["name"], d))
    print("Zero pose: smallest clearance between non-adjacent collision shapes %.4f m (%s)" % worst)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--urdf", default=DEFAULT_URDF)
    p.add_argument("--ref", default=None, help="op2_arm_kinematics.json")
    p.add_argument("--samples", type=int, default=2000, help="random joint vectors for the FK comparison")
    p.add_argument("--tol", type=float, default=1e-6, help="FK tolerance in m")
    a = p.parse_args()
    ref_path = find_ref(a.ref)
    if ref_path is None:
        print("error: op2_arm_kinematics.json not found (use --ref or OP2_REFERENCE_JSON)", file=sys.stderr)
        return 2
    try:
        with open(ref_path) as f:
            ref = json.load(f, parse_float=Num)
        links, joints = parse_urdf(a.urdf)
    except (OSError, ValueError, ET.ParseError, AttributeError, TypeError) as e:
        print("error: %s" % e, file=sys.stderr)
        return 2
    print("URDF      %s" % os.path.relpath(a.urdf))
    print("reference %s" % ref_path)
    rep = Report()
    check_structure(rep, links, joints, ref)
    if rep.failures:  # the rest assumes the tree is right
        for f in rep.failures:
            print("FAIL " + f)
        return 1
    effort, velocity = check_joints(rep, joints, ref)
    print("Joints: %s; limits = Webots mechanical ranges, effort %g N*m and velocity %g rad/s (MX-28 at %g V)"
          % (", ".join(ARM_JOINTS), effort, velocity, SUPPLY_VOLTAGE))
    check_inertials(rep, links, ref)
    check_collisions(rep, links, ref)
    report_bbox_overhang(links, ref)
    check_body_frame(rep, joints)
    urdf_chain = Chain(joints, ROOT)
    ref_chain = Chain(json_joint_dicts(ref), ROOT)
    lims = {j["name"]: {"lower": float(j["limits_webots_mechanical"]["lower"]),
                        "upper": float(j["limits_webots_mechanical"]["upper"])} for j in ref["joints"]}
    check_fk_against_table(rep, links, urdf_chain, ref_chain, sample_poses(ref, a.samples), a.tol)
    check_fixtures(rep, ref, urdf_chain, lims, a.tol)
    check_geometry_summary(rep, urdf_chain, ref)
    check_zero_pose_clearance(rep, links, joints, urdf_chain)
    for side in SIDES:
        tip = urdf_chain.frame(TIP_LINK[side], {})[1]
        print("Zero-pose %-5s hand tip in body_link: (%.6f, %.6f, %.6f) m" % ((side,) + tuple(tip)))
    if rep.failures:
        for f in rep.failures:
            print("FAIL " + f)
        print("%d check(s) failed" % len(rep.failures))
        return 1
    print("OK: all checks pass")
    return 0


if __name__ == "__main__":
    sys.exit(main())
