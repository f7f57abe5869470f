"""Body plans (Parsley 2018) expanded into skeleton genome rows, and random body plans.

The creature faces +Z with +Y up, so its left is +X. Every length is in "sections" `s`
(`section_length * scale` metres). The expansion follows the seed:
- the spine runs from the pelvis forward to the chest; each leg pair beyond the second
  extends it backwards (with one pair, or with arms, the second pair's room too);
- the legs then go where the creature can stand (not in the seed, which hung them all from
  the pelvis and behind it): the centre of mass, from the volumes of the bones' round cones,
  must lie inside the polygon of the feet with a margin. The front pair goes to the spine
  joint nearest ahead of it, the rear pair to the one nearest behind it (with one pair:
  under it) and the others evenly between, never on a joint that carries arms nor within
  FRONT_GAP of the last shoulder or a fan of necks; what the spine cannot give, the legs
  take up by raking forward or back (`stand`);
- mammal legs go nearly straight down with a bend, insect legs slope up, then down;
- arms hang from shoulder sections at the front of the torso and end in three claws;
- necks and tails fan out at theta = pi (n + 1) / (tot + 1) in the plane across the body;
- monkey and cat tails curl on an Archimedean spiral r = a + b theta^(1/c), forwards for
  monkeys (ending behind the rump) and backwards for cats, a fan's curls turned out along
  their fan angles; wide fans of tails are thinner; horse tails hang, dog tails rise;
- necks grow until several heads no longer clip.
"""

from __future__ import annotations

import math

import numpy as np

from bestiary.genome.anatomy import BROW, BROWED, EARS, Shape, leg_joints, shape_of, sole_ahead

SPINE_STEP = 1.2        # sections between spine joints
HEAD_RADIUS = 1.1       # sections
SNOUT = (0.0, -0.1, 1.45)          # the muzzle, from the head's centre, in sections
SNOUT_RADIUS = 0.58
JAW = (0.0, -0.95, 1.1)            # the lower jaw: its tip below the muzzle's makes the mouth
JAW_RADIUS = 0.34
# an anatomical mammal's jaw closes up under the muzzle (at JAW it hung below it, a puppet's
# mouth, a blind review said): the mouth is the seam between the two, painted as a line
JAW_CLOSED = (0.0, -0.78, 1.15)
JAW_CLOSED_RADIUS = 0.38
# ... and on a long face runs on under the nose to a chin (from the jaw, z by the muzzle's
# reach): a short jaw under a long muzzle read as a hanging flap
JAW_TIP = (0.0, 0.05, 0.75)
JAW_TIP_RADIUS = 0.24
LONG_MUZZLE = 0.85                 # muzzles from this reach on taper to a nose (NOSE)
NOSE = (0.0, -0.12, 1.3)           # from the snout, z scaled by the muzzle's reach over 0.4
NOSE_RADIUS = 0.34
NOSE_PAD = (0.0, 0.1, 0.48)        # a short face's nose, from the snout (sections at HEAD_RADIUS)
NOSE_PAD_RADIUS = 0.2
WHISKER_PAD = (0.27, -0.24, 1.5)   # from the head's centre, z scaled by the muzzle's reach
WHISKER_PAD_RADIUS = 0.34
WEDGE_CRANIUM = 0.85    # a wedge skull's cranium, of the head's radius: low between its cheeks
# an anatomical fan of necks splays sideways (the outer heads of two or three 49-58 degrees
# out from the chest, a V; at Parsley's 1.1 two heads side by side read as "a second head
# growing out of the shoulder") and rises steeply (50-58 degrees up), a crown of heads over
# the chest: splayed wider and lower (2.0, 1.1) the near neck of three still read as "a head
# on the shoulder" in the 3/4 view of two blind reviews
FAN_SPREAD = 1.5
FAN_RISE = 1.6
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


def neck_direction(n: int, total: int, pitch: float = 0.0,
                   spread: float = 1.1, rise: float = 0.45, lone: float = 0.45) -> np.ndarray:
    """Unit direction of neck n: forward and up (`rise`), fanned sideways when there are
    several (`spread`: Parsley's 1.1, about 29 degrees out for two; an anatomical plan's
    FAN_SPREAD and FAN_RISE), raised `pitch` degrees (the whole fan turns rigidly, so the
    heads keep their spacing). A lone neck rises `lone` (up over forward: 0.45 is 24
    degrees)."""
    theta = fan_angle(n, total)
    spread = spread if total > 1 else 0.0
    rise = rise if total > 1 else lone
    d = np.array([spread * math.cos(theta), rise + 0.35 * math.sin(theta), 1.0])
    a = math.radians(pitch)
    d = np.array([d[0], d[1] * math.cos(a) + d[2] * math.sin(a),
                  d[2] * math.cos(a) - d[1] * math.sin(a)])
    return d / np.linalg.norm(d)


def min_neck_sections(heads: int) -> int:
    """The fewest neck sections at which `heads` heads keep HEAD_CLEARANCE radii apart."""
    if heads <= 1:
        return 0
    dirs = np.array([neck_direction(n, heads) for n in range(heads)])
    gaps = np.linalg.norm(dirs[1:] - dirs[:-1], axis=1).min()  # chord per unit neck length
    reach = HEAD_CLEARANCE * HEAD_RADIUS / gaps                 # neck length needed, sections
    return max(0, math.ceil(reach - 1.4))


# necks raised this far (degrees) in turn until the creature can stand on its legs
NECK_PITCHES = (0.0, 15.0, 30.0, 45.0, 60.0, 75.0)


def expand_bodyplan(plan: dict, section_length: float = 0.1) -> list[dict]:
    """Skeleton genome rows (with `mirror` marks) for a checked body plan document: the
    first posture, necks raised through NECK_PITCHES, in which it stands with its front legs
    FRONT_GAP clear of the arms and necks; else the same with the torso grown a section at
    a time, up to TORSO_GROWTH; else the first in which it stands at all (the last one
    tried when none does)."""
    tries = [(FRONT_GAP, grown) for grown in range(TORSO_GROWTH + 1)] + [(0.0, 0)]
    for front_gap, grown in tries:   # the legs clear of the arms, unless it cannot stand
        for pitch in NECK_PITCHES:
            rows, standing = _expand(plan, section_length, pitch, front_gap, grown)
            if standing:
                return rows
    return rows


# sections the torso may grow by so the legs can stand FRONT_GAP clear of the arms: a heavy
# front (four arm pairs, a fan of long necks) on one or two insect leg pairs puts the centre
# of mass among the shoulders, and each section moves the shoulders on by more than it
# moves the centre of mass (the legs stand under the rest of the body too)
TORSO_GROWTH = 6


def _expand(plan: dict, section_length: float, pitch: float, front_gap: float,
            torso_grown: int = 0) -> tuple[list[dict], bool]:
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
    shape = shape_of(plan)
    height = shape.height
    legs_at_chest = arm_pairs == 0 and leg_pairs >= 2
    if legs_at_chest:
        torso_len = max(torso_len, 2)   # keep the front legs clear of the back legs
    if leg_type == "insect" and arm_pairs:
        torso_len = max(torso_len, 3)   # keep arms clear of the insect legs (Parsley)
    if heads > 1 and not arm_pairs:    # the front legs FRONT_GAP behind the necks' fan
        torso_len = max(torso_len, 3 if legs_at_chest else 1)
    torso_len += torso_grown
    # a spine joint for each arm pair, and room for the front legs FRONT_GAP behind the last
    front_sections = max(torso_len, arm_pairs)

    # Spine: pelvis (root) forward to the chest.
    count = front_sections + 2
    spine = [out.add("pelvis", None, (0, height, 0), shape.spine_radius(0, count),
                     ("spine",))]
    for k in range(front_sections):
        spine.append(out.add(f"spine{k + 1}", spine[-1], (0, 0.05, SPINE_STEP),
                             shape.spine_radius(k + 1, count), ("spine",)))
    chest = out.add("chest", spine[-1], (0, 0.05, SPINE_STEP),
                    shape.spine_radius(count - 1, count), ("spine",))
    spine.append(chest)

    # Spine extensions backwards, one per leg pair beyond the room the torso gives.
    rear, step_back = "pelvis", 3.6 if leg_type == "mammal" else 4.8
    if shape.anatomical and leg_type != "mammal":
        step_back = 3.0          # short-legged segments: hips HIP_GAP apart and some room
    back = []
    for pair in range(2 if legs_at_chest else 1, leg_pairs):
        for k in range(3):
            rear = out.add(f"back{pair}_{k + 1}", rear, (0, 0, -step_back / 3), shape.back,
                           ("spine",))
            back.append(rear)

    for pair in range(arm_pairs):
        _arm(out, pair + 1, spine[-1 - pair], shape.arm_scale)
    for n in range(heads):
        _neck_and_head(out, n, heads, chest, neck_len, pitch, shape)
    for n in range(tails):
        _tail(out, n, tails, rear, tail_len, tail_type, form=shape)
    if leg_pairs == 0:          # a serpent: the body lies on the ground
        return out.rows, True
    # the spine joints a leg pair may hang from, rear to front: not those with arms, nor
    # those FRONT_GAP short of the last shoulder (or of the chest under a fan of necks)
    free = [*back[::-1], *spine[:len(spine) - arm_pairs]] or [spine[0]]
    taken = spine[-arm_pairs] if arm_pairs else (chest if heads > 1 else None)
    if taken is not None:
        z, _ = body_z(out.rows)
        free = [j for j in free if z[taken] - z[j] >= front_gap * s - 1e-9] or free
    sole = sole_ahead(shape, leg_type, biped=leg_pairs == 1)
    # (Parsley's plans measure sections by the pelvis, as they always did: the same rows)
    unit = s if shape.anatomical else None
    placed = stand(out.rows, free, leg_pairs, leg_type, s=unit, sole=sole)
    heights = joint_heights(out.rows)
    body = list(out.rows)

    def with_legs(placements) -> list[dict]:
        out.rows = list(body)
        for pair, (root, rake) in enumerate(placements, 1):
            # the spine rises a little towards the chest: the legs reach down from there
            _leg(out, pair, root, leg_type, heights[root] / s, rake, shape,
                 biped=leg_pairs == 1)
        return out.rows

    rows = with_legs(placed)
    if leg_pairs == 1:
        # the legs' own mass moves the centre: settle the sole under it
        z, _ = body_z(body)
        for _ in range(6):
            _, com = body_z(rows)
            root, rake = placed[0]
            at = z[root] / s + rake + sole
            rake = float(np.clip(rake + com / s - at, -MAX_RAKE, MAX_RAKE))
            placed = [(root, rake)]
            rows = with_legs(placed)
    return rows, stands(rows, placed, leg_type, s=unit, sole=sole)


def stands(rows: list[dict], placed: list[tuple[str, float]], leg_type: str, *,
           s: float | None = None, sole: float | None = None) -> bool:
    """Whether the soles of the leg pairs `placed` (stand's answer) lie around the centre of
    mass of `rows` (the whole body, legs included), front to back: half STAND_MARGIN
    ahead of it and behind it (one pair: under it). s: metres per section (default: from
    Parsley's pelvis radius); sole: sections from a hip ahead to its sole."""
    s = s or rows[0]["radius"] / 1.1
    sole = SOLE_AHEAD[leg_type] if sole is None else sole
    z, centre = body_z(rows)
    com = centre / s
    feet = [z[root] / s + rake + sole for root, rake in placed]
    if len(feet) == 1:
        return abs(feet[0] - com) < 0.15
    return feet[0] >= com + 0.5 * STAND_MARGIN and feet[-1] <= com - 0.5 * STAND_MARGIN


STAND_MARGIN = 1.0      # sections the centre of mass keeps inside the feet's polygon
# sections from the hip ahead to the middle of the sole, unraked (a mammal's toe reaches on)
SOLE_AHEAD = {"mammal": 0.55, "insect": 0.3}
MAX_RAKE = 3.0          # sections a foot may sit ahead or behind its hip
HIP_GAP = 2.0           # sections between neighbouring hips on one side, front to back
# sections from the front legs' hips back from the last shoulder, or from the chest where a
# fan of necks leaves it: the thigh swings forward in the run as the upper arm swings back
FRONT_GAP = 2.4


def stand(rows: list[dict], free: list[str], pairs: int, leg_type: str, *,
          s: float | None = None, sole: float | None = None) -> list[tuple[str, float]]:
    """(spine joint, rake in sections) for each leg pair, front pair first: feet spread so
    the centre of mass of the body `rows` (no legs yet) lies STAND_MARGIN inside them, front
    to back (one pair: under it), as far as the rakes reach (`stands` tells). `free` lists
    the spine joints legs may hang from, rear to front; s and sole as for `stands`."""
    s = s or rows[0]["radius"] / 1.1     # metres per section (Parsley's pelvis: 1.1 sections)
    sole = SOLE_AHEAD[leg_type] if sole is None else sole
    z, centre = body_z(rows)
    z_free = np.array([z[name] for name in free]) / s
    com = centre / s
    if pairs == 1:
        targets = np.array([com])
    else:
        # the feet spread over the spine the legs may hang from (a long base, as in
        # animals, with room for each leg's stride), the centre of mass well inside
        front = max(com + STAND_MARGIN, z_free.max() + sole)
        rear = min(com - STAND_MARGIN, z_free.min() + sole,
                   front - 2.0 * (pairs - 1))
        front = max(front, rear + 2.0 * (pairs - 1))     # pairs at least 2 sections apart
        targets = np.linspace(front, rear, pairs)
    hips = _hips_apart(z_free, targets - sole, MAX_RAKE)
    placed = []
    for target, choice in zip(targets, hips, strict=True):
        # the sole, not the hip, goes to the target
        rake = float(np.clip(target - z_free[choice] - sole,
                             -MAX_RAKE, MAX_RAKE))
        placed.append((free[choice], rake))
    return placed


def _hips_apart(z_free: np.ndarray, wanted: np.ndarray, max_rake: float) -> list[int]:
    """Indices into z_free (sections) for hips wanted at z (sections, front pair first):
    front to back, neighbours at least HIP_GAP apart so their thighs do not web together
    (any order kept, if the spine is too short for that), nearest to where they are wanted
    (a rake beyond max_rake costs ten times over). Dynamic programming over the joints."""
    order = np.argsort(-z_free, kind="stable")          # front to back
    z = z_free[order]
    miss = np.abs(z[None, :] - wanted[:, None])         # (pairs, joints)
    cost_of = miss + 9.0 * np.maximum(miss - max_rake, 0.0)
    for gap in (HIP_GAP, 1e-9):
        best = cost_of[0].copy()
        back = np.full((len(wanted), len(z)), -1)
        for k in range(1, len(wanted)):
            options = np.where(z[:, None] - z[None, :] >= gap - 1e-9, best[:, None], np.inf)
            back[k] = options.argmin(axis=0)
            best = options.min(axis=0) + cost_of[k]
        if np.isfinite(best.min()):
            chosen = [int(best.argmin())]
            for k in range(len(wanted) - 1, 0, -1):
                chosen.append(int(back[k][chosen[-1]]))
            return [int(order[i]) for i in chosen[::-1]]
    return [int(order[min(k, len(z) - 1)]) for k in range(len(wanted))]


def joint_heights(rows: list[dict]) -> dict[str, float]:
    """The height (y, metres) of every joint of rows in parent-first order."""
    y: dict[str, float] = {}
    for row in rows:
        parent = row.get("parent")
        y[row["name"]] = (y[parent] if parent else 0.0) + float(row["offset"][1])
    return y


def body_z(rows: list[dict]) -> tuple[dict[str, float], float]:
    """(z of every joint in metres, the z of the centre of mass of the bones' round cones
    (frusta), the root's sphere included), for rows in parent-first order; mirrored
    subtrees count twice (they have a twin)."""
    z, position, weight, radius = {}, {}, {}, {}
    masses, centres = [], []
    for row in rows:
        offset = np.array(row["offset"], dtype=np.float64)
        parent = row.get("parent")
        here = position[parent] + offset if parent else offset
        position[row["name"]], z[row["name"]] = here, float(here[2])
        twin = 2.0 if row.get("mirror") or (parent and weight[parent] == 2.0) else 1.0
        weight[row["name"]] = twin
        r = radius[row["name"]] = row["radius"]
        if parent is None:
            masses.append(4.0 / 3.0 * np.pi * r ** 3)
            centres.append(here[2])
            continue
        rp, length = radius[parent], float(np.linalg.norm(offset))
        volume = np.pi * length * (rp * rp + rp * r + r * r) / 3.0
        t = (rp * rp + 2 * rp * r + 3 * r * r) / (4 * (rp * rp + rp * r + r * r))
        masses.append(twin * volume)
        centres.append(position[parent][2] + t * offset[2])
    masses, centres = np.array(masses), np.array(centres)
    return z, float((masses * centres).sum() / masses.sum())


def _leg(out: _Rows, pair: int, root: str, leg_type: str, height: float,
         rake: float = 0.0, shape: Shape | None = None, biped: bool = False) -> None:
    """One mirrored leg pair hanging from spine joint `root`; the feet end on the ground,
    `rake` sections ahead of where they would stand under the hip (behind when negative)."""
    p = f"leg{pair}"
    if shape is not None and shape.anatomical:
        hip_out = max(shape.haunch, shape.waist) - 0.35 * shape.thigh
        parent = root
        for k, (suffix, offset, radius, role) in enumerate(
                leg_joints(shape, leg_type, height, rake, hip_out, biped)):
            parent = out.add(f"{p}_{suffix}", parent, offset, radius, (role,), mirror=k == 0)
        return
    if leg_type == "mammal":
        hip = out.add(f"{p}_hip", root, (1.2, -0.4, 0), 0.65, ("leg",), mirror=True)
        knee = out.add(f"{p}_knee", hip, (0.2, -2.4, 0.5 + 0.5 * rake), 0.5, ("leg",))
        ankle = out.add(f"{p}_ankle", knee, (0, -2.2, -0.7 + 0.5 * rake), 0.4, ("leg",))
        foot_y = 0.45 - (height - 0.4 - 2.4 - 2.2)      # foot sphere rests on y = 0
        foot = out.add(f"{p}_foot", ankle, (0, foot_y, 0.4), 0.45, ("foot",))
        out.add(f"{p}_toe", foot, (0, -0.1, 0.75), 0.35, ("foot",))
    else:
        hip = out.add(f"{p}_hip", root, (1.2, 0, 0), 0.55, ("leg",), mirror=True)
        knee = out.add(f"{p}_knee", hip, (2.2, 1.6, 0.3 + 0.4 * rake), 0.45, ("leg",))
        ankle = out.add(f"{p}_ankle", knee, (1.0, -3.6, -0.2 + 0.6 * rake), 0.38, ("leg",))
        foot_y = 0.4 - (height + 1.6 - 3.6)
        foot = out.add(f"{p}_foot", ankle, (0.3, foot_y, 0.2), 0.4, ("foot",))
        # the tarsus: a claw ahead and out on the ground, so the foot meets it on a sole
        out.add(f"{p}_toe", foot, (0.3, -0.15, 0.45), 0.25, ("foot",))


SHOULDER_RADIUS = 0.5   # sections


def _arm(out: _Rows, pair: int, root: str, k: float = 1.0) -> None:
    """One mirrored arm pair from shoulder section `root`, bent, with three claws; k scales
    its lengths and radii (a theropod's small arms)."""
    p = f"arm{pair}"
    # the shoulders of neighbouring pairs (one spine step apart) keep a fifth of a section
    shoulder = out.add(f"{p}_shoulder", root, (1.3, 0.2, 0), SHOULDER_RADIUS * k, ("arm",),
                       mirror=True)
    elbow = out.add(f"{p}_elbow", shoulder, (1.2 * k, -1.4 * k, 0.3 * k), 0.45 * k, ("arm",))
    # the forearm hangs forward less than a spine step: the pair behind keeps off this elbow
    wrist = out.add(f"{p}_wrist", elbow, (0.3 * k, -1.4 * k, 0.55 * k), 0.4 * k * k, ("arm",))
    hand = out.add(f"{p}_hand", wrist, (0, -0.35 * k, 0.25 * k), 0.42 * k * k, ("hand",))
    for c in range(3):
        out.add(f"{p}_claw{c + 1}", hand, (0.5 * (c - 1) * k, -0.45 * k, 0.3 * k),
                0.18 * k * k, ("finger",))


def _neck_and_head(out: _Rows, n: int, total: int, chest: str, sections: int,
                   pitch: float = 0.0, shape: Shape | None = None) -> None:
    """Neck n of `total` from the chest, fanned and raised `pitch` degrees, with a head at
    its end: a muzzle ahead and a lower jaw below it, whose tips part at the mouth."""
    shape = shape or shape_of({})
    lone = 0.45 if shape.neck_rise is None else math.tan(math.radians(shape.neck_rise))
    d = neck_direction(n, total, pitch, *((FAN_SPREAD, FAN_RISE) if shape.anatomical
                                          else (1.1, 0.45)), lone=lone)
    parent = chest
    first = 1.4
    root = fan_roots(total, NECK_ROOT_SPACING, rise=0.8)[n]   # a fan of necks leaves apart
    for k in range(sections):
        step = d * (first if k == 0 else 1.0) + (root if k == 0 else 0.0)
        # thick where it leaves the chest, tapering to the head
        t = k / max(sections - 1, 1)
        parent = out.add(f"neck{n + 1}_{k + 1}", parent, step,
                         shape.neck + (shape.neck_end - shape.neck) * t, ("neck",))
    head = out.add(f"head{n + 1}", parent,
                   d * (first if sections == 0 else 1.2) + (root if sections == 0 else 0.0),
                   shape.head * (WEDGE_CRANIUM if shape.skull == "wedge" else 1.0), ("head",))
    _skull(out, n, head, shape, pairs=total == 1)
    if shape.ears in EARS and total == 1:    # (a fan's heads are off the midline: no
        # mirrored pair of ears under one of them would mirror across the body)
        base, base_r, tip, tip_r = EARS[shape.ears]
        ear = out.add(f"ear{n + 1}", head, [v * shape.head for v in base],
                      base_r * shape.head, ("head",), mirror=True)
        out.add(f"ear{n + 1}_tip", ear, [v * shape.head for v in tip], tip_r * shape.head,
                ("head",))
        if shape.ears in BROWED:
            centre, radius = BROW
            out.add(f"brow{n + 1}", head, [v * shape.head for v in centre],
                    radius * shape.head, ("head",), mirror=True)


def _skull(out: _Rows, n: int, head: str, shape: Shape, pairs: bool) -> None:
    """The spheres of head n besides its cranium, by its skull (anatomy.SKULLS): in sections
    at HEAD_RADIUS, scaled by the head's radius over it, reaches ahead by the muzzle's.
    Mirrored pairs (cheeks, lips, mandibles) only where `pairs`: a fan's heads are off the
    midline, and a pair under one of them would mirror across the body, as ears would."""
    k, m = shape.head / HEAD_RADIUS, shape.muzzle

    def add(name, parent, offset, radius, roles=("head",), mirror=False, reach=True):
        x, y, z = offset
        return out.add(name.format(n + 1), parent, (x * k, y * k, z * k * (m if reach else 1.0)),
                       radius * k, roles, mirror)

    if shape.skull == "wedge":
        # the jaws' hinge wide behind the eyes, a flat snout of two lips side by side, a
        # tapering tip and a long lower jaw: wider than tall, as a lizard's or a snake's
        snout = add("snout{}", head, (0.0, -0.25, 1.35), 0.5)
        if pairs:
            add("cheek{}", head, (0.55, -0.3, -0.1), 0.62, mirror=True, reach=False)
            add("lip{}", head, (0.36, -0.36, 1.1), 0.42, mirror=True)
        add("nose{}", snout, (0.0, -0.05, 1.0), 0.34)
        add("jaw{}", head, (0.0, -0.62, 1.25), 0.4, ("head", "jaw"))
        return
    if shape.skull == "beak":
        # a bill tapering to a point ahead of a round cranium, a thin lower bill below it
        beak = add("snout{}", head, (0.0, -0.2, 1.0), 0.36)
        add("nose{}", beak, (0.0, -0.18, 0.95), 0.13)
        jaw = add("jaw{}", head, (0.0, -0.5, 1.0), 0.26, ("head", "jaw"))
        add("jaw{}_tip", jaw, (0.0, -0.05, 0.6), 0.14, ("head", "jaw"))
        return
    if shape.skull == "mandibles":
        # a face plate, a small mouth below it and a pair of mandibles closing in ahead
        add("snout{}", head, (0.0, -0.2, 0.9), 0.5)
        add("jaw{}", head, (0.0, -0.6, 0.8), 0.28, ("head", "jaw"))
        if pairs:
            # each a pincer from the cheek, down, forward and a little in (one bone: the
            # evolution gate lengthens bones under 2 cm, and a bent pair would cross)
            mandible = add("mandible{}", head, (0.5, -0.6, 0.75), 0.22, mirror=True,
                           reach=False)
            add("mandible{}_tip", mandible, (-0.1, -0.35, 0.3), 0.12, reach=False)
        return
    snout = add("snout{}", head, SNOUT, SNOUT_RADIUS)
    if shape.anatomical and m >= LONG_MUZZLE:
        # a long face (a dog's, a deer's, a beak) tapers to a nose ahead of the snout, so
        # the head is no round dome with a bulb in front of it
        out.add(f"nose{n + 1}", snout, (0.0, NOSE[1] * k, NOSE[2] * k * (m - 0.4)),
                NOSE_RADIUS * k, ("head",))
    elif shape.anatomical:
        # a short face (a cat's, some bears'): a nose pad on the snout's front, and where
        # there is one head, the two whisker pads either side of it that make a cat's muzzle
        add("nose{}", snout, NOSE_PAD, NOSE_PAD_RADIUS, reach=False)
        if pairs:
            add("whisker{}", head, WHISKER_PAD, WHISKER_PAD_RADIUS, mirror=True)
    jaw = add("jaw{}", head, *((JAW_CLOSED, JAW_CLOSED_RADIUS) if shape.anatomical else
                               (JAW, JAW_RADIUS)), ("head", "jaw"))
    if shape.anatomical and m >= LONG_MUZZLE:
        add("jaw{}_tip", jaw, JAW_TIP, JAW_TIP_RADIUS, ("head", "jaw"))


# the spiral's angle from one joint of a curl to the next: its squash and shrinking radius
# make a joint turn up to 1.5 times that, under 30 degrees
CURL_STEP = math.radians(19.0)
CURL_SMALLEST = 0.45    # the least size of a curl against its full loop (8.4 sections
# long): its inner turn (0.54 sections) still clears the tip's radius
CURL_BEHIND = 0.5       # sections a monkey's curl keeps behind its tail's root
CURL_DROP = 0.3         # sections a monkey's curl may come down below where it began


def tail_points(n: int, total: int, sections: int, tail_type: str) -> np.ndarray:
    """(k, 3) joint positions of tail n, in sections, relative to its root joint: one a
    section along the straight part, and a curl (monkey, cat) sampled every CURL_STEP at
    most, so k >= sections."""
    theta = fan_angle(n, total)
    lateral = 0.9 * math.cos(theta) if total > 1 else 0.0
    rise = math.sin(theta) if total > 1 else 1.0
    points, position = [], np.zeros(3)
    straight = sections if tail_type in ("horse", "dog", "level") else \
        max(1, math.ceil(sections / 2))
    for k in range(straight):
        t = (k + 1) / max(sections, 1)
        if tail_type == "level":        # a counterweight: back, rising a little, then down
            d = np.array([lateral, 0.15 - 0.35 * t, -1.0])
        elif tail_type == "horse":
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
        # walked in steps of at most CURL_STEP, so the curl bends smoothly however few
        # sections the plan gives it (each step a joint of its own)
        steps = max(curl, math.ceil(1.6 * math.pi / CURL_STEP))
        angles = np.linspace(0.0, 1.6 * math.pi, steps + 1)
        radii = a + b * (angles[::-1] / (1.6 * math.pi)) ** (1 / c)
        spiral = np.stack([np.zeros_like(angles), radii * np.sin(angles),
                           -sign * radii * (np.cos(angles) - 1.0) * 0.8], axis=1)
        if sign > 0:
            # a monkey's curl, which comes forward over the back, ends CURL_BEHIND behind
            # the tail's root, clear of the rump and the thighs beside it: a smaller loop
            # (down to CURL_SMALLEST), and where that is not enough, a hook that stops
            # short of the loop; and it stops before it comes down CURL_DROP past where it
            # began, onto the tail's own straight run
            room = -position[2] - CURL_BEHIND
            spiral *= float(np.clip(room / spiral[:, 2].max(), CURL_SMALLEST, 1.0))
            past = (spiral[:, 2] > room) | (spiral[:, 1] < -CURL_DROP)
            if past.any():
                spiral = spiral[:max(int(np.argmax(past)), curl + 1)]
        # a fan's curls turn out along their fan angles (the middle one straight up, the
        # outer ones out to the sides), so neighbouring loops part instead of lying side
        # by side a tail's width apart
        up = np.array([math.cos(theta), math.sin(theta)]) if total > 1 else np.array([0., 1.])
        spiral = np.stack([spiral[:, 1] * up[0], spiral[:, 1] * up[1], spiral[:, 2]], axis=1)
        start = position - spiral[0]
        for point in spiral[1:]:
            points.append(start + point + np.array([lateral * 0.3, 0, 0]))
    return np.array(points).reshape(-1, 3)


TAIL_CLEARANCE = 0.25   # sections a tail's spheres keep above the ground
TAIL_ROOT_SPACING = 1.35   # sections between neighbouring tails' first joints: past their
# radii (0.6 each) with room, so a fan of tails leaves the body apart, not webbed together


TAIL_RADIUS = 0.6       # sections, at a tail's root; half that at its tip
TAILS_ON_RUMP = 3       # a fan of more tails is thinner, so it still fits across the rump
TAIL_THINNEST = 0.6     # ... down to this share of TAIL_RADIUS (tips as thin as claws)


def tail_thickness(total: int) -> float:
    """The share of TAIL_RADIUS (and of TAIL_ROOT_SPACING) for a fan of `total` tails: a wide
    fan of full-width tails would leave the body three or four sections out to the sides,
    on bars of skin, right where the rear legs swing."""
    return float(np.clip(TAILS_ON_RUMP / max(total, 1), TAIL_THINNEST, 1.0))


def tail_root(n: int, total: int) -> np.ndarray:
    """(3,) where tail n of `total` leaves the pelvis, in sections from the root joint: its
    rear, and for a fan, spread across it (fan_roots)."""
    spacing = TAIL_ROOT_SPACING * tail_thickness(total)
    return np.array([0.0, 0.1, -0.9]) + fan_roots(total, spacing)[n]


NECK_ROOT_SPACING = 1.25   # sections between neighbouring necks' first joints (radii 0.55)


def fan_roots(total: int, spacing: float, rise: float = -0.5) -> np.ndarray:
    """(total, 3) offsets, in sections, that spread the roots of a fan of `total` chains
    (tails, necks) on a flattened arc across the body, each at its fan angle, just wide
    enough that neighbours are `spacing` apart (zeros for a single chain). rise: the arc's
    height over its width; negative, its sides come down from the middle (tails, round
    the rump); positive, its middle goes up (necks, clear of the shoulders below)."""
    if total <= 1:
        return np.zeros((max(total, 1), 3))
    angles = np.array([fan_angle(k, total) for k in range(total)])

    def arc(radius: float) -> np.ndarray:
        height = np.sin(angles) - 1.0 if rise < 0 else np.sin(angles)
        return np.stack([radius * np.cos(angles), abs(rise) * radius * height,
                         np.zeros(total)], axis=1)

    radius = spacing
    while np.linalg.norm(np.diff(arc(radius), axis=0), axis=1).min() < spacing:
        radius *= 1.05
    return arc(radius)


def _tail(out: _Rows, n: int, total: int, root: str, sections: int, tail_type: str,
          form: Shape | None = None) -> None:
    """Tail n of `total` from the rear-most spine joint, tapering towards its tip. A tail
    that would reach the ground (a long horse tail, a low curl) trails back along it
    instead, each segment keeping its length, so the creature never stands on its tail."""
    if sections == 0:
        return
    points = tail_points(n, total, sections, tail_type)
    start = tail_root(n, total)          # leave the pelvis sphere at its rear
    base = joint_heights(out.rows)[root] / out.s        # the root's height, sections
    shape = np.diff(np.vstack([np.zeros(3), points + start]), axis=0)   # segments (k, 3)
    if len(shape) == 1:
        # a stub gets a tip half a section on: a sway turns a joint's children, so a tail
        # of one joint cannot wag
        shape = np.array([shape[0], 0.5 * (points[0] / np.linalg.norm(points[0]))])
    position, parent = np.zeros(3), root
    form = shape_of({}) if form is None else form
    for k, segment in enumerate(shape):
        radius = form.tail_radius(k, len(shape), tail_thickness(total))
        lowest = radius + TAIL_CLEARANCE - base            # lowest height, from the root
        if position[1] + segment[1] < lowest:
            # re-aim the segment backwards along the ground, keeping its length
            length = float(np.linalg.norm(segment))
            rise = min(lowest - position[1], length)
            back = np.sqrt(max(length * length - rise * rise - segment[0] ** 2, 0.0))
            segment = np.array([segment[0], rise, -back])
        position = position + segment
        parent = out.add(f"tail{n + 1}_{k + 1}", parent, segment, radius, ("tail",))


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
