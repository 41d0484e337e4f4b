"""Topology of the default HBE skeleton (docs/design.md, "The default body").

45 rigid bodies, each on a full SE(3) joint: 270 coordinates, 135 rotational (active,
muscle-driven) and 135 translational (passive visco-elastic; the root's three are free).
The spine is 26 SE(3) joints from the sacrococcygeal joint to C0/C1 (Ivancevic,
"Human–Robot Biodynamics", sec. 2.3: "a chain of 26 movable vertebral bodies").

This module holds names and parent links only; the numbers (segment masses, inertias, joint
placements, passive properties) come from :mod:`hbe_sym.body.subject`.
"""

from __future__ import annotations

__all__ = ["SKELETON", "SPINE_JOINTS", "LUMBAR", "THORACIC", "CERVICAL", "SIDES", "LIMB_CHAIN",
           "REGIONS", "JOINT_CHARTS", "SPINE_CHART", "body_names", "parent_of", "joint_of", "joint_region",
           "joint_charts"]

#: vertebral bodies, caudal to cranial
LUMBAR = ("L5", "L4", "L3", "L2", "L1")
THORACIC = tuple(f"T{k}" for k in range(12, 0, -1))
CERVICAL = tuple(f"C{k}" for k in range(7, 0, -1))
SIDES = ("l", "r")

#: per side: (body, parent, joint); the parent's "{s}" is filled with the side
LIMB_CHAIN = (
    ("clavicle", "T1", "sternoclavicular"),
    ("scapula", "clavicle_{s}", "acromioclavicular"),
    ("upper_arm", "scapula_{s}", "glenohumeral"),
    ("forearm", "upper_arm_{s}", "elbow"),
    ("hand", "forearm_{s}", "wrist"),
    ("thigh", "pelvis", "hip"),
    ("shank", "thigh_{s}", "knee"),
    ("foot", "shank_{s}", "ankle"),
    ("toes", "foot_{s}", "metatarsophalangeal"),
)


def _build():
    rows = [("pelvis", "world", "pelvis"), ("coccyx", "pelvis", "sacrococcygeal")]
    # lumbar: L5 on the sacrum (pelvis), then each level on the one below
    below = "pelvis"
    below_joint = "S1"
    for v in LUMBAR:
        rows.append((v, below, f"{v}_{below_joint}"))
        below, below_joint = v, v
    for v in THORACIC + CERVICAL:
        rows.append((v, below, f"{v}_{below_joint}"))
        below, below_joint = v, v
    rows.append(("head", "C1", "C0_C1"))
    # arms before legs, so that every subtree is a contiguous index range (depth-first order)
    for chain in (LIMB_CHAIN[:5], LIMB_CHAIN[5:]):
        for s in SIDES:
            for body, parent, joint in chain:
                rows.append((f"{body}_{s}", parent.format(s=s), f"{joint}_{s}"))
    return tuple(rows)


#: (body, parent, joint) rows in topological order
SKELETON = _build()
#: the 26 spinal joints, caudal to cranial
SPINE_JOINTS = tuple(j for b, p, j in SKELETON
                     if b in ("coccyx", "head") or b in LUMBAR + THORACIC + CERVICAL)


#: the body regions by the spinal segment that serves their muscles (reflex latencies grow with
#: the conduction distance): a joint's region is its moving vertebra's, or its limb's
REGIONS = ("cervical", "thoracic", "lumbar", "pelvis", "arm", "leg")


def joint_region(joint: str) -> str:
    """The region of a joint of the default skeleton (:data:`REGIONS`)."""
    body = {j: b for b, _, j in SKELETON}[joint]
    if body in ("pelvis", "coccyx"):
        return "pelvis"
    if body in CERVICAL or body == "head":
        return "cervical"
    if body in THORACIC:
        return "thoracic"
    if body in LUMBAR:
        return "lumbar"
    limb = body.rsplit("_", 1)[0]
    return "arm" if limb in [b for b, _, _ in LIMB_CHAIN[:5]] else "leg"


#: rotation sequence (chart) of each limb joint and the root, and a second chart ("": none), in
#: this project's axes (x forward, y left, z up): ISB joint coordinate systems (Wu et al. 2002,
#: J Biomech 35:543, hip, ankle, spine; Wu et al. 2005, J Biomech 38:981, shoulder, elbow, wrist;
#: Grood & Suntay 1983, J Biomech Eng 105:136, knee) put flexion (the medio-lateral axis, y here)
#: first, ab/adduction or lateral bending (x) on the floating middle axis and axial rotation (z)
#: last: "yxz", singular only at ±90° ab/adduction, outside those joints' ranges. The girdle
#: joints put elevation (x) first and protraction/retraction (z), their smallest range, in the
#: middle: "xzy". The glenohumeral joint puts axial rotation in the middle ("xzy": hanging and
#: overhead arms are regular, singular only at 90° of axial twist, at the external-rotation
#: limit) and switches to "xyz" (same first axis, regular there) past 60°. The free root puts
#: heading first ("zxy": upright, seated, supine and prone regular; singular lying on a side) and
#: switches to "zyx" (regular lying on a side). docs/charts.md has the table and margins.
JOINT_CHARTS = {
    "pelvis": ("zxy", "zyx"),
    "sternoclavicular": ("xzy", ""), "acromioclavicular": ("xzy", ""), "glenohumeral": ("xzy", "xyz"),
    "elbow": ("yxz", ""), "wrist": ("yxz", ""),
    "hip": ("yxz", ""), "knee": ("yxz", ""), "ankle": ("yxz", ""), "metatarsophalangeal": ("yxz", ""),
}
#: every spinal joint, sacrococcygeal to C0/C1: flexion, lateral bending, axial rotation
SPINE_CHART = ("yxz", "")


def joint_charts(joint: str) -> tuple:
    """(sequence, second chart or "") of a joint of the default skeleton (:data:`JOINT_CHARTS`)."""
    if joint in SPINE_JOINTS:
        return SPINE_CHART
    base = joint[:-2] if joint.endswith(("_l", "_r")) else joint
    return JOINT_CHARTS[base]


def body_names() -> tuple:
    return tuple(b for b, _, _ in SKELETON)


def parent_of(body: str) -> str:
    return {b: p for b, p, _ in SKELETON}[body]


def joint_of(body: str) -> str:
    return {b: j for b, _, j in SKELETON}[body]


assert len(SKELETON) == 45, len(SKELETON)
assert len(SPINE_JOINTS) == 26, len(SPINE_JOINTS)
