"""`bestiary gallery`: one HTML page over the assets and worlds of output folders, for a
person (or a CI artifact) to look at: each creature's thumbnail, its figures (joints,
triangles per LOD, looks, run speed, bytes) and its strict validation findings; each
world's overview picture, its counts and its findings.

The page and its pictures are written to one folder, published whole (bestiary.publish):
`index.html` and `img/*.png`, every path relative, so the folder can be copied or kept as a
CI artifact as it is.
"""

from __future__ import annotations

import html
import logging
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from bestiary.errors import InputError

log = logging.getLogger(__name__)

LOOK_SIZE = 160     # pixels a side of each look's picture under a card (--looks), as shown


@dataclass(frozen=True)
class Entry:
    """One card of the gallery: a picture (relative to the page), figures, findings."""

    name: str
    kind: str                       # "creature" or "world"
    source: Path
    picture: str
    figures: dict[str, str] = field(default_factory=dict)
    findings: tuple[str, ...] = ()
    looks: tuple[tuple[str, str], ...] = ()   # (caption, picture): each look, above and side


def find_usd(roots: list[Path]) -> tuple[list[Path], list[Path]]:
    """(assets, worlds) under the output folders `roots`: OUT/creatures/<name>/<name>.usda,
    OUT/world/world.usda and the world's species not among the former
    (OUT/world/creatures/<name>/<name>.usda), through the published links; a .usda file
    given itself is taken as it is."""
    from pxr import Kind, Usd

    assets, worlds, problems = [], [], []
    for root in roots:
        root = Path(root)
        if root.is_file():
            stage = Usd.Stage.Open(str(root))
            prim = stage.GetDefaultPrim() if stage else None
            is_world = bool(prim) and Usd.ModelAPI(prim).GetKind() == Kind.Tokens.assembly
            (worlds if is_world else assets).append(root)
        elif root.is_dir():
            creatures = root / "creatures"
            if creatures.is_dir():
                assets += sorted(p / f"{p.name}.usda" for p in creatures.iterdir()
                                 if not p.name.startswith(".") and (p / f"{p.name}.usda")
                                 .is_file())
            if (root / "world" / "world.usda").is_file():
                worlds.append(root / "world" / "world.usda")
                # the world's species (it builds them in its own space, not creatures/)
                named = {p.parent.name for p in assets}
                pinned = root / "world" / "creatures"
                assets += sorted(p / f"{p.name}.usda" for p in pinned.iterdir()
                                 if p.name not in named and (p / f"{p.name}.usda").is_file()
                                 ) if pinned.is_dir() else []
        else:
            problems.append(f"{root}: no such file or folder")
    if problems:
        raise InputError(problems)
    if not assets and not worlds:
        raise InputError([f"{', '.join(map(str, roots))}: no creature assets "
                          f"(creatures/<name>/<name>.usda) or worlds (world/world.usda) here"])
    return assets, worlds


def write_gallery(roots: list[Path], out: Path, *, spp: int = 8, world_size: int = 384,
                  title: str = "bestiary gallery", looks: bool = False) -> Path:
    """Write the gallery of everything under `roots` to the folder `out` (published whole);
    returns its index.html. `looks`: each creature's card also shows every look from above
    and from the side (render.look_pictures, rendered now at `spp`)."""
    from bestiary.progress import Steps
    from bestiary.publish import Publication

    assets, worlds = find_usd(roots)
    steps = Steps(len(assets) + len(worlds), "gallery")
    with Publication(Path(out)) as publication:
        img = publication.staging / "img"
        img.mkdir(parents=True)
        entries = []
        for path in [*assets, *worlds]:
            entries.append(_creature(path, img, spp, looks) if path in assets else
                           _world(path, img, spp, world_size))
            steps.step(f"{entries[-1].kind} {entries[-1].name}")
        (publication.staging / "index.html").write_text(page(entries, title),
                                                        encoding="utf-8")
        publication.commit()
    return Path(out) / "index.html"


def _findings(path: Path) -> tuple[str, ...]:
    from bestiary.validators import check_file

    return tuple(f"{f.severity.name} {f.code} {f.at} {f.message}"
                 for f in check_file(path))


def _creature(path: Path, img: Path, spp: int, with_looks: bool = False) -> Entry:
    """A creature's card: its published thumbnail (or one rendered now) and its figures;
    `with_looks`: every look from above and from the side too."""
    from pxr import Usd, UsdGeom, UsdSkel

    from bestiary.render import look_pictures, render_thumbnail, thumbnail_path

    stage = Usd.Stage.Open(str(path))
    root = stage.GetDefaultPrim()
    name = root.GetName()
    picture = img / f"creature_{name}.png"
    published = path.parent / thumbnail_path(path.name)
    if published.is_file():
        shutil.copyfile(published, picture)
    else:
        render_thumbnail(path, picture, spp=spp)
    sets = root.GetVariantSets()
    lods = sets.GetVariantSet("lod").GetVariantNames() if sets.HasVariantSet("lod") else []
    triangles = []
    for lod in lods or [""]:
        if lod:
            with Usd.EditContext(stage, stage.GetSessionLayer()):
                sets.GetVariantSet("lod").SetVariantSelection(lod)
        faces = sum(len(UsdGeom.Mesh(p).GetFaceVertexCountsAttr().Get() or [])
                    for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
        triangles.append(f"{faces:,}")
    stage.GetSessionLayer().Clear()
    skeleton = next((UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton)),
                    None)
    anim = root.GetChild("Anim")
    data = (anim.GetCustomDataByKey("bestiary") or {}) if anim else {}
    looks = sets.GetVariantSet("look").GetVariantNames() if sets.HasVariantSet("look") else []
    size = sum(p.stat().st_size for p in path.parent.rglob("*") if p.is_file())
    figures = {
        "joints": str(len(skeleton.GetJointsAttr().Get() or [])) if skeleton else "0",
        "faces per LOD": " / ".join(triangles),
        "looks": ", ".join(looks) or "none",
        "run": f"{float(data['speed']):.2f} m/s, {int(data.get('cycleFrames', 0))} frames a "
               f"cycle" if data.get("speed") else "none",
        "size": f"{size / 1e6:.1f} MB",
    }
    shots = look_pictures(path, img, size=LOOK_SIZE, spp=spp) if with_looks else []
    strip = tuple((p.caption.split(" ", 1)[-1].strip(), f"img/{p.path.name}") for p in shots)
    return Entry(name, "creature", path, f"img/{picture.name}", figures, _findings(path), strip)


def _world(path: Path, img: Path, spp: int, size: int) -> Entry:
    """A world's card: its crowd in the middle of the shot, its counts."""
    from pxr import Usd

    from bestiary.render import render_world_view

    picture = img / f"world_{path.parent.name}.png"
    render_world_view(path, picture, size=size, spp=spp)
    stage = Usd.Stage.Open(str(path))
    creatures = stage.GetPrimAtPath("/World/Creatures")
    instances = list(creatures.GetChildren()) if creatures else []
    species = {p.GetPrototype().GetPath() for p in instances if p.IsInstance()}
    figures = {"creatures": str(len(instances)), "prototypes": str(len(species)),
               "frames": f"{stage.GetStartTimeCode():g} to {stage.GetEndTimeCode():g} at "
                         f"{stage.GetTimeCodesPerSecond():g} fps"}
    return Entry(path.parent.name, "world", path, f"img/{picture.name}", figures,
                 _findings(path))


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


def page(entries: list[Entry], title: str) -> str:
    """The gallery's HTML: a card per entry. A script at the end records in the body's
    data attributes how many pictures the browser loaded (what the browser test reads)."""
    cards = []
    for entry in entries:
        rows = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>"
                       for k, v in entry.figures.items())
        found = "".join(f"<li>{html.escape(line)}</li>" for line in entry.findings)
        verdict = ('<p class="clean">0 findings</p>' if not entry.findings else
                   f'<p class="bad">{len(entry.findings)} findings</p><ul>{found}</ul>')
        strip = "".join(f'<figure><img src="{html.escape(src)}" alt="{html.escape(caption)}" '
                        f'width="{LOOK_SIZE}" height="{LOOK_SIZE}">'
                        f'<figcaption>{html.escape(caption)}</figcaption></figure>'
                        for caption, src in entry.looks)
        strip = f'<div class="looks">{strip}</div>' if strip else ""
        cards.append(
            f'<section class="card {entry.kind}{" wide" if strip else ""}" '
            f'id="{html.escape(entry.name)}">'
            f'<h2>{html.escape(entry.name)} <small>{entry.kind}</small></h2>'
            f'<img src="{html.escape(entry.picture)}" alt="{html.escape(entry.name)}" '
            f'width="256" height="256"><table>{rows}</table>{verdict}{strip}</section>')
    summary = ", ".join([_count(sum(e.kind == "creature" for e in entries), "creature"),
                         _count(sum(e.kind == "world" for e in entries), "world"),
                         _count(sum(len(e.findings) for e in entries), "validation finding")])
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>
body {{ font: 14px system-ui, sans-serif; margin: 1.5em; background: #f4f3f0; color: #222; }}
main {{ display: grid; grid-template-columns: repeat(auto-fill, minmax(280px, 1fr));
        gap: 1em; }}
.card {{ background: #fff; border-radius: 6px; padding: 0.8em; box-shadow: 0 1px 3px #0002; }}
.card h2 {{ font-size: 1.05em; margin: 0 0 0.5em; }} .card small {{ color: #888; }}
.card img {{ width: 100%; height: auto; border-radius: 4px; background: #ddd; }}
th {{ text-align: left; padding-right: 0.8em; font-weight: 600; }}
.card.wide {{ grid-column: 1 / -1; display: grid; grid-template-columns: 272px 1fr;
             column-gap: 1em; align-content: start; }}
.card.wide > * {{ grid-column: 1; }} .card.wide > h2 {{ grid-column: 1 / -1; }}
.card.wide > img {{ width: 256px; }}
.card.wide > .looks {{ grid-column: 2; grid-row: 2 / span 4; margin-top: 0; align-self: start; }}
.looks {{ display: flex; flex-wrap: wrap; gap: 0.4em; margin-top: 0.6em; }}
.looks figure {{ margin: 0; width: 160px; }} .looks img {{ width: 160px; }}
.looks figcaption {{ font-size: 0.8em; color: #555; }}
.clean {{ color: #2a7d2a; }} .bad {{ color: #b02020; font-weight: 600; }}
</style></head>
<body><h1>{html.escape(title)}</h1>
<p>{summary}.</p>
<main>{"".join(cards)}</main>
<script>
window.addEventListener("load", () => {{
  const images = [...document.images];
  document.body.dataset.images = images.length;
  document.body.dataset.loaded = images.filter(i => i.complete && i.naturalWidth > 0).length;
}});
</script>
</body></html>
"""
