"""Body plans (Parsley 2018) expanded into skeleton genome rows, and random body plans.

The creature faces +Z with +Y up, so its left is +X. Every length is in "sections" `s`
(`section_length * scale` metres). The expansion follows the seed:
- the first leg pair sits at the pelvis; each further pair extends the spine backwards
  (with no arms, the first pair moves to the chest so a two-pair creature is a quadruped);
- mammal legs go nearly straight down with a bend, insect legs slope up, then down;
- arms hang from shoulder sections at the front of the torso and end in three claws;
- necks and tails fan out at theta = pi (n + 1) / (tot + 1) in the plane across the body;
- monkey and cat tails curl on an Archimedean spiral r = a + b theta^(1/c), forwards for
  monkeys and backwards for cats; horse tails hang, dog tails rise;
- necks grow until several heads no longer clip.
"""

from __future__ import annotations

import math

import numpy as np

LEG_HEIGHT = {"mammal": 6.0, "insect": 4.0}  # spine height above the ground, in sections
SPINE_STEP = 1.2        # sections between spine joints
HEAD_RADIUS = 1.1       # sections
SNOUT = (0.0, -0.25, 1.3)
HEAD_CLEARANCE = 2.3    # head centres at least this many head radii apart


class _Rows:
    """Accumulates genome joint rows."""

    def __init__(self, s: float):
        self.s = s
        self.rows: list[dict] = []

    def add(self, name, parent, offset, radius, roles, mirror=False) -> str:
        row = {"name": name, "offset": [float(v) * self.s for v in offset],
               "radius": float(radius) * self.s, "roles": list(roles)}
        if parent is not None:
            row["parent"] = parent
        if mirror:
            row["mirror"] = True
        self.rows.append(row)
        return name


def fan_angle(n: int, total: int) -> float:
    """Parsley's fan angle for part n (0-based) of `total`: pi (n + 1) / (total + 1)."""
    return math.pi * (n + 1) / (total + 1)


def neck_direction(n: int, total: int) -> np.ndarray:
    """Unit direction of neck n: forward and up, fanned sideways when there are several."""
    theta = fan_angle(n, total)
    spread = 1.1 if total > 1 else 0.0
    d = np.array([spread * math.cos(theta), 0.45 + 0.35 * math.sin(theta), 1.0])
    return d / np.linalg.norm(d)


def min_neck_sections(heads: int) -> int:
    """The fewest neck sections at which `heads` heads keep HEAD_CLEARANCE radii apart."""
    if heads <= 1:
        return 0
    dirs = np.array([neck_direction(n, heads) for n in range(heads)])
    gaps = np.linalg.norm(dirs[1:] - dirs[:-1], axis=1).min()  # chord per unit neck length
    reach = HEAD_CLEARANCE * HEAD_RADIUS / gaps                 # neck length needed, sections
    return max(0, math.ceil(reach - 1.4))


def expand_bodyplan(plan: dict, section_length: float = 0.1) -> list[dict]:
    """Skeleton genome rows (with `mirror` marks) for a checked body plan document."""
    heads = plan.get("heads", 1)
    tails = plan.get("tails", 1)
    leg_pairs = plan.get("leg_pairs", 2)
    arm_pairs = plan.get("arm_pairs", 0)
    neck_len = max(plan.get("neck_length", 3), min_neck_sections(heads))
    torso_len = plan.get("torso_length", 4)
    tail_len = plan.get("tail_length", 5)
    leg_type = plan.get("leg_type", "mammal")
    tail_type = plan.get("tail_type", "dog")
    s = section_length * plan.get("scale", 1.0)
    out = _Rows(s)
    height = LEG_HEIGHT[leg_type]
    legs_at_chest = arm_pairs == 0 and leg_pairs >= 2
    if legs_at_chest:
        torso_len = max(torso_len, 2)   # keep the front legs clear of the back legs
    if leg_type == "insect" and arm_pairs:
        torso_len = max(torso_len, 3)   # keep arms clear of the insect legs (Parsley)
    front_sections = max(torso_len, arm_pairs - 1)

    # Spine: pelvis (root) forward to the chest.
    spine = [out.add("pelvis", None, (0, height, 0), 1.1, ("spine",))]
    for k in range(front_sections):
        spine.append(out.add(f"spine{k + 1}", spine[-1], (0, 0.05, SPINE_STEP), 1.15, ("spine",)))
    chest = out.add("chest", spine[-1], (0, 0.05, SPINE_STEP), 1.2, ("spine",))
    spine.append(chest)

    # Spine extensions backwards, one per extra leg pair.
    leg_roots = [chest] if legs_at_chest else ["pelvis"]
    rear, step_back = "pelvis", 3.6 if leg_type == "mammal" else 4.8
    for pair in range(1 if not legs_at_chest else 0, leg_pairs):
        if pair == 0:
            continue
        if legs_at_chest and pair == 1:
            leg_roots.append("pelvis")
            continue
        for k in range(3):
            rear = out.add(f"back{pair}_{k + 1}", rear, (0, 0, -step_back / 3), 1.0, ("spine",))
        leg_roots.append(rear)

    for pair, root in enumerate(leg_roots):
        _leg(out, pair + 1, root, leg_type, height)
    for pair in range(arm_pairs):
        _arm(out, pair + 1, spine[-1 - pair])
    for n in range(heads):
        _neck_and_head(out, n, heads, chest, neck_len)
    for n in range(tails):
        _tail(out, n, tails, rear, tail_len, tail_type)
    return out.rows


def _leg(out: _Rows, pair: int, root: str, leg_type: str, height: float) -> None:
    """One mirrored leg pair hanging from spine joint `root`; the feet end on the ground."""
    p = f"leg{pair}"
    if leg_type == "mammal":
        hip = out.add(f"{p}_hip", root, (1.2, -0.4, 0), 0.65, ("leg",), mirror=True)
        knee = out.add(f"{p}_knee", hip, (0.2, -2.4, 0.5), 0.5, ("leg",))
        ankle = out.add(f"{p}_ankle", knee, (0, -2.2, -0.7), 0.4, ("leg",))
        foot_y = 0.45 - (height - 0.4 - 2.4 - 2.2)      # foot sphere rests on y = 0
        foot = out.add(f"{p}_foot", ankle, (0, foot_y, 0.4), 0.45, ("foot",))
        out.add(f"{p}_toe", foot, (0, -0.1, 0.75), 0.35, ("foot",))
    else:
        hip = out.add(f"{p}_hip", root, (1.2, 0, 0), 0.55, ("leg",), mirror=True)
        knee = out.add(f"{p}_knee", hip, (2.2, 1.6, 0.3), 0.45, ("leg",))
        ankle = out.add(f"{p}_ankle", knee, (1.0, -3.6, -0.2), 0.38, ("leg",))
        foot_y = 0.4 - (height + 1.6 - 3.6)
        out.add(f"{p}_foot", ankle, (0.3, foot_y, 0.2), 0.4, ("foot",))


def _arm(out: _Rows, pair: int, root: str) -> None:
    """One mirrored arm pair from shoulder section `root`, bent, with three claws."""
    p = f"arm{pair}"
    shoulder = out.add(f"{p}_shoulder", root, (1.3, 0.2, 0), 0.6, ("arm",), mirror=True)
    elbow = out.add(f"{p}_elbow", shoulder, (1.2, -1.4, 0.3), 0.45, ("arm",))
    wrist = out.add(f"{p}_wrist", elbow, (0.3, -1.4, 0.8), 0.4, ("arm",))
    hand = out.add(f"{p}_hand", wrist, (0, -0.3, 0.55), 0.42, ("hand",))
    for c in range(3):
        out.add(f"{p}_claw{c + 1}", hand, (0.5 * (c - 1), -0.35, 0.6), 0.18, ("finger",))


def _neck_and_head(out: _Rows, n: int, total: int, chest: str, sections: int) -> None:
    """Neck n of `total` from the chest, fanned, with a head and snout at its end."""
    d = neck_direction(n, total)
    parent = chest
    first = 1.4
    for k in range(sections):
        step = d * (first if k == 0 else 1.0)
        parent = out.add(f"neck{n + 1}_{k + 1}", parent, step, 0.55, ("neck",))
    head = out.add(f"head{n + 1}", parent, d * (first if sections == 0 else 1.2), HEAD_RADIUS,
                   ("head",))
    out.add(f"snout{n + 1}", head, SNOUT, 0.6, ("head", "jaw"))


def tail_points(n: int, total: int, sections: int, tail_type: str) -> np.ndarray:
    """(sections, 3) joint positions of tail n, in sections, relative to its root joint."""
    theta = fan_angle(n, total)
    lateral = 0.9 * math.cos(theta) if total > 1 else 0.0
    rise = math.sin(theta) if total > 1 else 1.0
    points, position = [], np.zeros(3)
    straight = sections if tail_type in ("horse", "dog") else max(1, math.ceil(sections / 2))
    for k in range(straight):
        t = (k + 1) / max(sections, 1)
        if tail_type == "horse":
            d = np.array([lateral * 0.6, 0.2 - 1.6 * t, -1.0 + 0.5 * t])
        elif tail_type == "dog":
            d = np.array([lateral, 0.35 + 0.6 * rise, -1.0])
        else:
            d = np.array([lateral * 0.8, 0.3 + 0.4 * rise, -1.0])
        position = position + d / np.linalg.norm(d) * 0.9
        points.append(position)
    curl = sections - straight
    if curl:
        # Archimedean spiral r = a + b theta^(1/c), walked inwards in the YZ plane; monkey tails
        # curl forwards over the back (+z), cat tails backwards (-z).
        sign = 1.0 if tail_type == "monkey" else -1.0
        a, b, c = 1.2, 0.9, 2.0
        angles = np.linspace(0.0, 1.6 * math.pi, curl + 1)
        radii = a + b * (angles[::-1] / (1.6 * math.pi)) ** (1 / c)
        spiral = np.stack([np.zeros_like(angles), radii * np.sin(angles),
                           -sign * radii * (np.cos(angles) - 1.0) * 0.8 - radii * 0.0], axis=1)
        start = position - spiral[0]
        for point in spiral[1:]:
            points.append(start + point + np.array([lateral * 0.3, 0, 0]))
    return np.array(points).reshape(-1, 3)


def _tail(out: _Rows, n: int, total: int, root: str, sections: int, tail_type: str) -> None:
    """Tail n of `total` from the rear-most spine joint, tapering towards its tip."""
    if sections == 0:
        return
    points = tail_points(n, total, sections, tail_type)
    start = np.array([0.0, 0.1, -0.9])  # leave the pelvis sphere at its rear
    previous, parent = -start, root
    for k, point in enumerate(points):
        here = point + start
        offset = here - (previous if k else np.zeros(3))
        radius = 0.6 - 0.3 * k / max(sections - 1, 1)
        parent = out.add(f"tail{n + 1}_{k + 1}", parent, offset, radius, ("tail",))
        previous = here


# ----------------------------------------------------------------------------- random plans
def random_bodyplan(rng: np.random.Generator, name: str) -> dict:
    """A random body plan within the seed's limits, with the anti-clipping conditions applied
    (necks long enough for several heads, torsos long enough for arms beside insect legs)."""
    plan = {
        "format": "bodyplan",
        "name": name,
        "seed": int(rng.integers(0, 2**31 - 1)),
        "heads": int(rng.integers(1, 6)),
        "tails": int(rng.integers(0, 8)),
        "leg_pairs": int(rng.integers(1, 5)),
        "arm_pairs": int(rng.integers(0, 5)),
        "neck_length": int(rng.integers(0, 21)),
        "torso_length": int(rng.integers(0, 21)),
        "tail_length": int(rng.integers(0, 21)),
        "leg_type": ("mammal", "insect")[int(rng.integers(0, 2))],
        "tail_type": ("horse", "dog", "monkey", "cat")[int(rng.integers(0, 4))],
        "scale": round(float(rng.uniform(0.6, 1.6)), 3),
    }
    plan["neck_length"] = max(plan["neck_length"], min(20, min_neck_sections(plan["heads"])))
    if plan["leg_type"] == "insect" and plan["arm_pairs"]:
        plan["torso_length"] = max(plan["torso_length"], 3)
    return plan
