"""The body-plan prior (issue 41): random body plans drawn from archetypes of real animals,
and the plausibility test that says whether a skeleton reads as one. No pxr.

The archetypes, their chances and ranges live in configs/prior.toml (checked against
schemas/config/prior.schema.json); this module only turns a draw into body-plan keys:
- lengths given in torsos become sections through the plan's torso;
- allometry: thighs thicken and heads shrink with the plan's scale (Alexander), the neck's
  draw follows the legs' and the tail's the neck's (long necks on long legs, a heavy tail as
  counterweight), and several heads sit on short necks.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from bestiary.config import read_document, schema_problems
from bestiary.errors import ConfigError, InputError
from bestiary.genome.bodyplan import SPINE_STEP, min_neck_sections, random_bodyplan
from bestiary.genome.tree import mirror_rows, tree_from_rows

PRIORS = ("archetypes", "parsley")


@dataclass(frozen=True)
class Archetype:
    """One kind of animal: its weight and [low, high] ranges (see configs/prior.toml)."""

    name: str
    weight: float
    leg_type: str
    tail_types: tuple[str, ...]
    leg_pairs: tuple[int, int]
    torso_length: tuple[int, int]
    scale: tuple[float, float]
    leg_length: tuple[float, float]
    neck_length: tuple[float, float]
    tail_length: tuple[float, float]
    head_length: tuple[float, float]
    muzzle: tuple[float, float]
    chest: tuple[float, float]
    waist: tuple[float, float]
    haunch: tuple[float, float]
    thigh: tuple[float, float]
    leg_taper: tuple[float, float]
    neck_radius: tuple[float, float]
    tail_radius: tuple[float, float]
    heads: tuple[int, int] = (1, 1)
    tails: tuple[int, int] = (1, 1)
    arm_pairs: tuple[int, int] = (0, 0)
    arm_scale: tuple[float, float] = (1.0, 1.0)
    ears: tuple[str, ...] = ("none",)
    skull: str = "mammal"   # anatomy.SKULLS
    neck_rise: float | None = None   # degrees over level of a lone neck (None: 24)
    pupil: str | None = None         # round | slit | bar (None: the seed draws one)
    iris: str | None = None          # an iris colour (irises.IRIS_COLOURS; None: the seed's)
    looks: tuple[str, ...] = ("tiger", "hippo")   # the coats its plans wear (genome `looks`)


@dataclass(frozen=True)
class Allometry:
    reference_scale: float = 1.0
    leg_radius_exponent: float = 0.15
    head_exponent: float = -0.12
    neck_with_legs: float = 0.7
    tail_with_neck: float = 0.5
    many_heads_neck: float = 0.25


@dataclass(frozen=True)
class Prior:
    """The prior file: which prior `random` uses, the allometry and the archetypes."""

    prior: str
    allometry: Allometry
    archetypes: dict[str, Archetype]


def load_prior(path: Path | None = None) -> Prior:
    """configs/prior.toml (or `path`), schema-checked; ConfigError lists every problem."""
    from bestiary.paths import CONFIG_DIR

    path = Path(path) if path else CONFIG_DIR / "prior.toml"
    doc = read_document(path, error=ConfigError)
    problems = schema_problems(doc, "config/prior.schema.json", path)
    if not problems and not doc.get("archetypes"):
        problems.append(f"{path}: $.archetypes: no archetypes to draw from")
    for name, table in doc.get("archetypes", {}).items():
        for key in ("leg_pairs", "torso_length", "heads", "tails", "arm_pairs"):
            if key in table and any(v != int(v) for v in table[key]):
                problems.append(f"{path}: $.archetypes.{name}.{key}: counts are integers")
        for key, value in table.items():
            if isinstance(value, list) and len(value) == 2 and \
                    all(isinstance(v, (int, float)) for v in value) and value[0] > value[1]:
                problems.append(f"{path}: $.archetypes.{name}.{key}: low {value[0]} is above "
                                f"high {value[1]}")
    if problems:
        raise ConfigError(problems)
    names = {f.name for f in fields(Archetype)}
    archetypes = {
        name: Archetype(name=name, **{k: tuple(v) if isinstance(v, list) else v
                                      for k, v in table.items() if k in names})
        for name, table in doc["archetypes"].items()}
    return Prior(doc.get("random", {}).get("prior", "archetypes"),
                 Allometry(**doc.get("allometry", {})), archetypes)


def random_plan(rng: np.random.Generator, name: str, prior: Prior,
                archetype: str | None = None, wild: bool = False) -> dict:
    """A random body plan: from `archetype` when named, else Parsley's uniform ranges when
    `wild` (or the prior file says prior = "parsley"), else from an archetype drawn by
    weight."""
    if archetype is None and (wild or prior.prior == "parsley"):
        return random_bodyplan(rng, name)
    if archetype is None:
        kinds = list(prior.archetypes.values())
        weights = np.array([k.weight for k in kinds], dtype=np.float64)
        kind = kinds[int(rng.choice(len(kinds), p=weights / weights.sum()))]
    elif archetype in prior.archetypes:
        kind = prior.archetypes[archetype]
    else:
        raise InputError(f"--archetype: no archetype {archetype!r} (the prior has: "
                         f"{', '.join(prior.archetypes)})")
    return archetype_plan(rng, name, kind, prior.allometry)


def archetype_plan(rng: np.random.Generator, name: str, kind: Archetype,
                   allometry: Allometry) -> dict:
    """A body plan of one archetype (the anatomy keys of docs/genomes.md set)."""
    def count(span) -> int:
        return int(rng.integers(span[0], span[1] + 1))

    def pick(span, u=None) -> float:
        u = rng.random() if u is None else u
        return float(span[0] + (span[1] - span[0]) * u)

    seed = int(rng.integers(0, 2**31 - 1))
    heads, tails = count(kind.heads), count(kind.tails)
    leg_pairs, arm_pairs = count(kind.leg_pairs), count(kind.arm_pairs)
    torso_length = count(kind.torso_length)
    scale = pick(kind.scale)
    torso = (torso_length + 1) * SPINE_STEP          # sections, pelvis to chest
    size = (scale / allometry.reference_scale)
    # the build: long legs, long neck, heavy tail go together
    build = rng.random()
    leg_u = build
    neck_u = allometry.neck_with_legs * build + (1 - allometry.neck_with_legs) * rng.random()
    tail_u = allometry.tail_with_neck * neck_u + (1 - allometry.tail_with_neck) * rng.random()
    if heads > 1:
        neck_u *= allometry.many_heads_neck
    chest = pick(kind.chest)
    radii = [pick(kind.haunch) * chest, pick(kind.waist) * chest, chest]
    muzzle = pick(kind.muzzle)
    head_length = pick(kind.head_length) * torso * size ** allometry.head_exponent
    # a head reaches one radius behind its centre and the snout's reach plus its radius
    # ahead: 1.53 + 1.32 muzzle head radii from cranium to nose
    head_radius = head_length / (1.53 + 1.32 * muzzle)
    neck_sections = max(0, round(pick(kind.neck_length, neck_u) * torso - 1.6))
    neck_sections = min(20, max(neck_sections, min_neck_sections(heads)))
    tail_sections = min(40, max(1, round(pick(kind.tail_length, tail_u) * torso / 0.9)))
    height = pick(kind.leg_length, leg_u) * torso if leg_pairs else max(radii) + 0.05
    plan = {
        "format": "bodyplan", "name": name, "seed": seed, "archetype": kind.name,
        "heads": heads, "tails": tails, "leg_pairs": leg_pairs, "arm_pairs": arm_pairs,
        "neck_length": int(neck_sections), "torso_length": torso_length,
        "tail_length": int(tail_sections) if tails else 0,
        "leg_type": kind.leg_type,
        "tail_type": kind.tail_types[int(rng.integers(len(kind.tail_types)))],
        "scale": round(scale, 3),
        "body_radii": [round(r, 3) for r in radii],
        "leg_length": round(height, 3),
        "leg_radius": round(pick(kind.thigh) * chest * size ** allometry.leg_radius_exponent, 3),
        "leg_taper": round(pick(kind.leg_taper), 3),
        "neck_radius": round(pick(kind.neck_radius) * chest, 3),
        "tail_radius": round(pick(kind.tail_radius) * chest, 3),
        "head_radius": round(head_radius, 3),
        "muzzle": round(muzzle, 3),
        "arm_scale": round(pick(kind.arm_scale), 3),
        "ears": kind.ears[int(rng.integers(len(kind.ears)))],
        "skull": kind.skull,
        "looks": list(kind.looks),
    }
    for key in ("neck_rise", "pupil", "iris"):      # set by some archetypes only
        if getattr(kind, key) is not None:
            plan[key] = getattr(kind, key)
    return plan


# ------------------------------------------------------------------------ plausibility
LIMITS = {"heads": 3, "tails": 2, "arm_pairs": 2, "neck_over_torso": 1.2, "leg_taper": 1.3,
          "torso_over_thigh": 1.8}


def plausibility(rows: list[dict]) -> dict:
    """What makes a skeleton (genome rows, mirrors not yet expanded) read as an animal:
    heads, tails and arm pairs (chains of that role from a joint of another), the longest
    neck (the bones from the spine to a head) over the torso (the spine joints' extent),
    the least leg taper (a hip's radius over the thinnest leg joint below it), and the
    torso's widest radius over the thickest hip's; `plausible` when all are within LIMITS
    (no legs: the leg tests pass)."""
    from bestiary.geometry.skeleton import pose_tree

    tree = tree_from_rows(mirror_rows(rows))
    positions, _ = pose_tree(tree)
    roles = [set(r) for r in tree.roles]
    parents = tree.parents

    def starts(role: str, also=()) -> list[int]:
        kin = {role, *also}
        return [j for j in range(len(parents)) if role in roles[j]
                and (parents[j] < 0 or not kin & roles[parents[j]])]

    heads = starts("head")
    tails = starts("tail")
    arms = starts("arm", ("hand", "finger"))
    spine = [j for j in range(len(parents)) if "spine" in roles[j]] or [0]
    torso = float(np.ptp(positions[spine][:, 2])) or float(tree.radii[0])
    neck = 0.0
    for head in heads:
        length, j = 0.0, head
        while parents[j] >= 0 and "spine" not in roles[j]:
            length += float(np.linalg.norm(positions[j] - positions[parents[j]]))
            j = parents[j]
        neck = max(neck, length)
    hips = starts("leg", ("foot",))
    kids = tree.children()
    taper = np.inf
    for hip in hips:
        below, stack = [], [hip]
        while stack:
            j = stack.pop()
            if "leg" in roles[j]:
                below.append(j)
                stack += kids[j]
        taper = min(taper, float(tree.radii[hip] / tree.radii[below].min()))
    thigh = max((float(tree.radii[h]) for h in hips), default=0.0)
    widest = float(tree.radii[spine].max())
    measures = {"heads": len(heads), "tails": len(tails), "arm_pairs": (len(arms) + 1) // 2,
                "neck_over_torso": neck / torso,
                "leg_taper": float(taper) if hips else None,
                "torso_over_thigh": widest / thigh if hips else None}
    plausible = (measures["heads"] <= LIMITS["heads"] and measures["tails"] <= LIMITS["tails"]
                 and measures["arm_pairs"] <= LIMITS["arm_pairs"]
                 and measures["neck_over_torso"] <= LIMITS["neck_over_torso"]
                 and (not hips or (taper >= LIMITS["leg_taper"] and
                                   widest / thigh >= LIMITS["torso_over_thigh"])))
    return measures | {"plausible": bool(plausible)}
