"""The shape of a body plan: radii along the spine, tapering limbs, necks and tails, and head
proportions (issue 41). No pxr.

A body plan without anatomy keys keeps Parsley's tubes (`Shape.parsley`, the numbers the
expansion always used, so wild plans and the hydra example expand to the same rows). A plan
drawn from an archetype (`bestiary random`, configs/prior.toml) carries them:
- `body_radii` [haunch, waist, chest] in sections: the spine's radius from the pelvis through
  the belly to the chest, so the skin has a chest, a waist and haunches;
- `leg_length` (the spine's height, sections), `leg_radius` (the thigh) and `leg_taper`
  (thigh over ankle): legs keep femur : tibia : metatarsus near 1 : 1.1 : 0.5 (Alexander),
  with a thick thigh narrowing to the knee, the hock a landmark above a thin metatarsus;
- `neck_radius` and `tail_radius` (where they leave the body; both taper along their length
  to the head and to a tip), `head_radius` and `muzzle` (the snout's reach, in head radii),
  `ears` (none, pointed or round: a mirrored pair on the cranium, and a brow ridge over
  each eye, BROW; or antennae, an insect's pair of thin rods forward and up), `skull` (the
  head's build, SKULLS: a mammal's dome and muzzle, a reptile's flat wedge, a bird's beak or
  an arthropod's mandibles). An insect's or a spider's tail (insect legs, at most four
  pairs) is its abdomen: a narrow petiole, then a fat oval (Shape.tail_radius).
Every length is in sections (`section_length * scale` metres).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

ANATOMY_KEYS = ("body_radii", "leg_length", "leg_radius", "leg_taper", "neck_radius",
                "tail_radius", "head_radius", "muzzle", "arm_scale", "ears", "skull",
                "neck_rise")
# a mammal's ears, as (base offset from the head's centre, base radius, tip offset from the
# base, tip radius), all in head radii: the base half sunk into the cranium behind the eyes
EARS = {"pointed": ((0.5, 0.72, -0.3), 0.3, (0.12, 0.62, -0.12), 0.09),
        "round": ((0.6, 0.68, -0.28), 0.3, (0.1, 0.2, -0.05), 0.22),
        # a deer's: large, reaching out to the side and a little up and back (a blind
        # review: "deer need large ears set out to the sides")
        "wide": ((0.55, 0.66, -0.3), 0.28, (1.0, 0.5, -0.25), 0.17),
        # an insect's antennae: thin rods from the top of the head, forward and up (no brow)
        "antennae": ((0.4, 0.75, 0.45), 0.18, (1.0, 1.1, 1.7), 0.11)}
# the kinds of skull (plan key `skull`): what shapes a head besides its cranium
# - mammal: a round cranium, a snout with a lower jaw, a nose on a long face (as always);
# - wedge: a reptile's or a serpent's low, flat head, widest at the jaws' hinge, narrowing
#   to a flat snout (mirrored pairs of spheres side by side make it wider than tall);
# - beak: a bird's round cranium and a beak tapering to a point over a thin lower bill;
# - mandibles: an arthropod's face plate and a pair of mandibles closing in ahead of it.
SKULLS = ("mammal", "wedge", "beak", "mandibles")
BROWED = ("pointed", "round", "wide")     # the ears of heads that get a brow (mammals)
# a brow over each eye, for heads with a mammal's ears (BROWED): (centre from the head's
# centre, radius), in head radii. It lies 29 degrees above the eyes' line of sight
# (eyes.EYE_DIRECTION), clear of the ray that places an eye, and its 21 degrees overhang
# the eyeball's top: a hooded socket, not a ball on the skin
BROW = ((0.30, 0.70, 0.37), 0.30)
# an abdomen's petiole (its root joint, of the abdomen's widest radius) and where along it
# the abdomen is widest: an ant's or a wasp's waist, a spider's pedicel
PETIOLE = 0.45
ABDOMEN_WIDEST = 0.35
LEG_HEIGHT = {"mammal": 6.0, "insect": 4.0, "reptile": 2.6}   # default spine heights
# the share of a leg's drop (hip to sole) each segment takes: femur, tibia, metatarsus
LEG_SHARES = (0.38, 0.42, 0.20)


@dataclass(frozen=True)
class Shape:
    """Radii (sections) and proportions of one body plan's parts."""

    anatomical: bool         # False: Parsley's tubes, exactly as before
    height: float            # the spine's height over the ground
    haunch: float            # the spine's radius at the pelvis
    waist: float             # ... at the middle of the torso (the belly)
    chest: float             # ... at the chest
    back: float              # spine joints behind the pelvis (extra leg pairs)
    thigh: float             # a leg's radius at the hip
    taper: float             # thigh radius over ankle radius
    neck: float              # a neck's radius where it leaves the chest
    neck_end: float          # ... where it meets the head
    head: float              # the head's radius
    muzzle: float            # the snout's reach, as a share of Parsley's
    tail: float              # a tail's radius at its root
    tail_tip: float          # the tip's radius over the root's
    arm_scale: float         # arms' lengths and radii over Parsley's
    ears: str = "none"       # none | pointed | round | wide | antennae (EARS)
    skull: str = "mammal"    # SKULLS
    abdomen: bool = False    # an insect's or a spider's tail: a petiole, then a fat abdomen
    neck_rise: float | None = None   # a lone neck's angle over level, degrees (None: 24)

    def tail_radius(self, k: int, count: int, thickness: float = 1.0) -> float:
        """The radius of tail joint k of count (0 at the root): tapering from the root to
        the tip; an abdomen (three joints or more) leaves the thorax by a narrow petiole,
        swells to its widest a third of the way along and tapers to the tip."""
        t = k / max(count - 1, 1)
        root = self.tail * thickness
        if not (self.abdomen and count >= 3):
            return root * (1.0 - (1.0 - self.tail_tip) * t)
        if t <= ABDOMEN_WIDEST:
            u = t / ABDOMEN_WIDEST
            return root * (PETIOLE + (1.0 - PETIOLE) * math.sin(0.5 * math.pi * u))
        u = (t - ABDOMEN_WIDEST) / (1.0 - ABDOMEN_WIDEST)
        return root * (1.0 - (1.0 - self.tail_tip) * u ** 1.5)

    def spine_radius(self, k: int, count: int) -> float:
        """The radius of spine joint k of count (0 the pelvis, count - 1 the chest): the
        haunch, down to the waist a little behind the middle, up to the chest."""
        if not self.anatomical:
            return 1.1 if k == 0 else 1.2 if k == count - 1 else 1.15
        t = k / max(count - 1, 1)
        low = 0.42                               # the waist, a little behind the middle
        if t <= low:
            u = t / low
            return self.haunch + (self.waist - self.haunch) * (3 * u * u - 2 * u ** 3)
        u = (t - low) / (1.0 - low)
        return self.waist + (self.chest - self.waist) * (3 * u * u - 2 * u ** 3)


def shape_of(plan: dict) -> Shape:
    """The Shape of a checked body plan."""
    leg_type = plan.get("leg_type", "mammal")
    if not any(key in plan for key in ANATOMY_KEYS) and leg_type != "reptile":
        thigh = 0.65 if leg_type == "mammal" else 0.55
        return Shape(False, LEG_HEIGHT.get(leg_type, 4.0), 1.1, 1.15, 1.2, 1.0, thigh,
                     thigh / (0.4 if leg_type == "mammal" else 0.38), 0.55, 0.55, 1.1, 1.0,
                     0.6, 0.5, 1.0)
    haunch, waist, chest = plan.get("body_radii", [1.1, 1.0, 1.2])
    neck = plan.get("neck_radius", 0.55)
    return Shape(True, plan.get("leg_length", LEG_HEIGHT[leg_type]), haunch, waist, chest,
                 0.85 * haunch, plan.get("leg_radius", 0.5), plan.get("leg_taper", 2.0),
                 neck, 0.7 * neck, plan.get("head_radius", 1.0), plan.get("muzzle", 1.0),
                 plan.get("tail_radius", 0.5), 0.3, plan.get("arm_scale", 1.0),
                 plan.get("ears", "none"), plan.get("skull", "mammal"),
                 leg_type == "insect" and plan.get("leg_pairs", 0) <= 4, plan.get("neck_rise"))


def leg_joints(shape: Shape, leg_type: str, height: float, rake: float, hip_out: float,
               biped: bool = False
               ) -> list[tuple[str, tuple[float, float, float], float, str]]:
    """The joints of one anatomical leg (the left one) as (suffix, offset, radius, role),
    hip first, from a spine joint `height` sections over the ground; the sole lands on the
    ground `rake` sections ahead of where it would stand. hip_out: the hip's sideways offset.
    A biped's foot is broader and its toes reach further (a bird's three forward toes), so
    one pair of feet holds it up."""
    thigh, ankle = shape.thigh, shape.thigh / shape.taper
    foot_r = max(1.1 * ankle, 0.5 * thigh) if biped else 1.1 * ankle
    toe = 2.4 * foot_r if biped else 1.5 * foot_r
    if leg_type == "mammal":
        # digitigrade: the femur forward to the knee, the tibia back to the hock, the
        # metatarsus down to the paw, the toes ahead on the ground
        drop = height - 0.3 * thigh - foot_r          # hip to the paw's centre
        femur, tibia, meta = (share * drop for share in LEG_SHARES)
        return [("hip", (hip_out, -0.3 * thigh, 0.0), thigh, "leg"),
                ("knee", (0.1 * thigh, -femur, 0.35 * femur + 0.5 * rake), 0.6 * thigh, "leg"),
                ("ankle", (0.0, -tibia, -0.4 * tibia + 0.5 * rake), 1.1 * ankle, "leg"),
                ("foot", (0.0, -meta, 0.1 * meta), foot_r, "foot"),
                ("toe", (0.0, -0.15 * foot_r, toe), 0.8 * foot_r, "foot")]
    # insects and reptiles: out to the knee, then down to the ground
    reach = height / LEG_HEIGHT[leg_type]
    if leg_type == "insect":
        up, out, down_out = 1.6 * reach, 2.2 * reach, 1.0 * reach
        knee_r = 0.7 * thigh
    else:
        # sprawling: the upper limb level out to the side (elbow and knee at the hip's
        # height), the lower limb down and on out, the feet planted wide of the body
        up, out, down_out = 0.0, 2.0 * reach, 0.55 * reach
        knee_r = 0.65 * thigh
    ankle_drop = height + up - foot_r - 0.3 * reach
    return [("hip", (hip_out, 0.0, 0.0), thigh, "leg"),
            ("knee", (out, up, 0.3 + 0.4 * rake), knee_r, "leg"),
            ("ankle", (down_out, -ankle_drop, -0.2 + 0.6 * rake), ankle, "leg"),
            ("foot", (0.2 * reach, -0.3 * reach, 0.2), foot_r, "foot"),
            ("toe", (0.3 * reach, -0.1 * foot_r, 0.45 + foot_r), 0.7 * foot_r, "foot")]


def sole_ahead(shape: Shape, leg_type: str, biped: bool = False) -> float:
    """Sections from the hip ahead to the middle of the sole, unraked."""
    if not shape.anatomical:
        return {"mammal": 0.55, "insect": 0.3}.get(leg_type, 0.3)
    joints = leg_joints(shape, leg_type, shape.height, 0.0, 1.0, biped)
    z = sum(offset[2] for _, offset, _, _ in joints[1:-1])     # hip to the foot
    return z + 0.5 * joints[-1][1][2]
