"""`bestiary render`: pictures of an asset or a world with a real renderer (Mitsuba 3, the
`render` extra), to judge by eye what the pipeline makes.

For an asset: each look from a 3/4 and a side view, a close view of the first head (framed
on its eyes) in the default look, frames across one run cycle from the side (a legless
body's from the 3/4 view, where its sideways wave shows), and a contact
sheet of them all. For a world: the view through each of its cameras (/World/Cameras) in
the middle of the shot, lit by its own sky dome and sun, with the air's haze; an overview
of the playable terrain at the start, middle and end of the shot; and a contact sheet.
Pictures are 8-bit sRGB PNGs. The USD files are only read: variant selections are made in
the session layer.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bestiary.errors import InputError
from bestiary.progress import Steps, say

log = logging.getLogger(__name__)

# azimuth from the creature's front (+z) towards its left (+x), and elevation, in degrees
VIEWS = {"three_quarter": (35.0, 16.0), "side": (90.0, 4.0), "above": (30.0, 62.0)}
LOOK_VIEWS = ("three_quarter", "side")   # each look's views unless asked for others
WORLD_VIEW = (35.0, 32.0)
HEAD_VIEW = (50.0, 10.0)      # the head's close view: more from the side, nearly level


@dataclass(frozen=True)
class RenderSettings:
    """size: pixels per side; spp: samples per pixel; frames: pictures across the run (or
    the clip `animation`, an asset's `animation` variant: run, walk, idle or graze);
    views: each look's views (VIEWS' names)."""

    size: int = 512
    spp: int = 32
    frames: int = 6
    animation: str = "run"
    views: tuple[str, ...] = LOOK_VIEWS


@dataclass(frozen=True)
class Picture:
    """One rendered picture: its file and its caption."""

    path: Path
    caption: str


def render(path: Path, out_dir: Path, settings: RenderSettings = RenderSettings()
           ) -> list[Picture]:
    """Render the asset or world at `path` into `out_dir`; the contact sheet comes last."""
    from pxr import Kind, Usd

    from bestiary.validators.engine import open_stage

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    stage, problems = open_stage(path)
    if problems:
        raise InputError([f"{path}: @{path.name}@: {p}" for p in problems])
    root = stage.GetDefaultPrim()
    if not root:
        raise InputError(f"{path}: @{path.name}@: no defaultPrim to render")
    world = Usd.ModelAPI(root).GetKind() == Kind.Tokens.assembly
    if not world:      # before anything is written
        from bestiary.usd.posed import variant_names

        clips = variant_names(stage, "animation")
        if clips and settings.animation not in clips:
            raise InputError(f"{path}: <{root.GetPath()}>: no animation "
                             f"{settings.animation!r} to render (its animation variants: "
                             f"{', '.join(sorted(clips))})")
    out_dir.mkdir(parents=True, exist_ok=True)
    say(f"render {path.name}: posing it, then {settings.size}x{settings.size} pictures at "
        f"{settings.spp} spp")
    if world:
        # a world is named by its file (world.usda -> world), an asset by its root prim
        name = path.stem
        pictures = _world_pictures(stage, name, out_dir, settings)
    else:
        name = root.GetName()
        pictures = _asset_pictures(stage, name, out_dir, settings)
    pictures.append(_contact_sheet(pictures, out_dir / f"{name}_sheet.png"))
    return pictures


# Where asset browsers look for a picture of an asset: Omniverse's convention, a PNG named
# after the file in .thumbs/256x256/ beside it (lizard.usda -> .thumbs/256x256/lizard.usda.png)
THUMBNAIL_SIZE = 256


def thumbnail_path(asset: str) -> str:
    """The thumbnail's path relative to the asset's folder, for the file name `asset`."""
    return f".thumbs/{THUMBNAIL_SIZE}x{THUMBNAIL_SIZE}/{asset}.png"


def _at_run_start(path: Path):
    """(stage, time, posed surfaces, bound, ground) of the asset at `path` on the first
    frame of its run (or its bind pose), at its finest LOD."""
    from pxr import Usd

    from bestiary.usd.posed import posed_surfaces, run_cycle_frames, select_variants, variant_names

    stage = Usd.Stage.Open(str(path))
    base = {"animation": "run"} if "run" in variant_names(stage, "animation") else {}
    if variant_names(stage, "lod"):
        base["lod"] = variant_names(stage, "lod")[0]
    select_variants(stage, base)
    first = run_cycle_frames(stage)[0]
    surfaces = posed_surfaces(stage, first)
    bound, ground = _bound({first: surfaces})
    return stage, first, surfaces, bound, ground


def render_thumbnail(path: Path, file: Path, *, spp: int = 16) -> None:
    """The asset at `path` in its default look, from the 3/4 view, on the first frame of
    its run (or its bind pose): a THUMBNAIL_SIZE^2 PNG at `file`."""
    _, _, surfaces, bound, ground = _at_run_start(path)
    file.parent.mkdir(parents=True, exist_ok=True)
    _shoot(surfaces, bound, *VIEWS["three_quarter"], ground, file,
           RenderSettings(size=THUMBNAIL_SIZE, spp=spp, frames=0))


def _asset_pictures(stage, name: str, out_dir: Path, settings: RenderSettings
                    ) -> list[Picture]:
    from bestiary.usd.posed import posed_surfaces, run_cycle_frames, select_variants, variant_names

    base = {}
    clip = settings.animation            # render() checked the asset has it
    if variant_names(stage, "animation"):
        base["animation"] = clip
    if variant_names(stage, "lod"):
        base["lod"] = variant_names(stage, "lod")[0]
    looks = variant_names(stage, "look") or [""]
    cycle = run_cycle_frames(stage, clip)
    picks = [cycle[int(i)] for i in np.linspace(0, len(cycle) - 1, settings.frames,
                                                endpoint=False)] if settings.frames else []
    select_variants(stage, base)
    # one framing for every picture of the creature: its bound over the frames shown
    bound, ground = _bound({t: posed_surfaces(stage, t) for t in [cycle[0], *picks]})
    pictures = []
    steps = Steps(len(looks) * len(settings.views) + 1 + len(picks), "render")   # 1: the head

    def shoot(surfaces, box, view, file, caption):
        _shoot(surfaces, box, *view, ground, file, settings)
        pictures.append(Picture(file, caption))
        steps.step(caption)

    _each_look(stage, looks, settings.views, cycle[0], name, out_dir,
               lambda surfaces, view, file, caption: shoot(surfaces, bound, view, file, caption))
    if looks[0]:
        select_variants(stage, {"look": looks[0]})
    surfaces = posed_surfaces(stage, cycle[0])
    head = _head_bound(surfaces)
    if head is not None:
        shoot(surfaces, head, HEAD_VIEW, out_dir / f"{name}_head.png", f"{name} head")
    else:
        steps.total -= 1
    run_view = VIEWS[run_view_of(stage)]
    for k, frame in enumerate(picks):
        shoot(posed_surfaces(stage, frame), bound, run_view,
              out_dir / f"{name}_{clip}_{k + 1}.png",
              f"{name} {clip} {k + 1}/{len(picks)} (frame {frame:g})")
    return pictures


def _each_look(stage, looks: list[str], views: tuple[str, ...], time: float, name: str,
               out_dir: Path, shoot) -> None:
    """shoot(surfaces, (azimuth, elevation), file, caption) for every look (variant
    selected in turn; "" for an asset with none) from each of `views`, posed at `time`."""
    from bestiary.usd.posed import posed_surfaces, select_variants

    for look in looks:
        if look:
            select_variants(stage, {"look": look})
        surfaces = posed_surfaces(stage, time)
        for view in views:
            shoot(surfaces, VIEWS[view], out_dir / f"{name}_{look or 'default'}_{view}.png",
                  f"{name} {look} {view.replace('_', ' ')}")


def look_pictures(path: Path, out_dir: Path, *, views: tuple[str, ...] = ("above", "side"),
                  size: int = 256, spp: int = 16) -> list[Picture]:
    """Every look of the asset at `path` from each of `views`, on the first frame of its run
    (or its bind pose), all framed alike: `size`^2 PNGs in `out_dir` (the gallery's coat
    strips: a coat is judged from above, where stripes meet along the back, and from the
    side, where they reach the belly)."""
    from bestiary.usd.posed import variant_names

    stage, first, _, bound, ground = _at_run_start(path)
    out_dir.mkdir(parents=True, exist_ok=True)
    settings = RenderSettings(size=size, spp=spp, frames=0)
    pictures = []

    def shoot(surfaces, view, file, caption):
        _shoot(surfaces, bound, *view, ground, file, settings)
        pictures.append(Picture(file, caption))

    _each_look(stage, variant_names(stage, "look") or [""], views, first,
               stage.GetDefaultPrim().GetName(), out_dir, shoot)
    return pictures


def run_view_of(stage) -> str:
    """The VIEWS entry the run frames are shot from: the side, where legs and back show, but
    the 3/4 view for a legless body (gait `undulate` in its Anim's bestiary customData),
    whose wave runs sideways flat on the ground and looks straight side-on."""
    from bestiary.usd.posed import run_data

    return "three_quarter" if run_data(stage).get("gait") == "undulate" else "side"


def _head_bound(surfaces: list) -> np.ndarray | None:
    """(2, 3) a box about the first head, from its two eyes (the first two surfaces named
    Eye_*): centred between them, as wide as 1.8 times their spacing. None without eyes."""
    eyes = [s for s in surfaces if s.name.rsplit("/", 1)[-1].startswith("Eye_")][:2]
    if len(eyes) < 2:
        return None
    left, right = (e.points.mean(axis=0) for e in eyes)
    reach = 0.9 * float(np.linalg.norm(left - right))
    middle = 0.5 * (left + right)
    return np.array([middle - reach, middle + reach])


def _world_pictures(stage, name: str, out_dir: Path, settings: RenderSettings
                    ) -> list[Picture]:
    """The whole terrain at the start, middle and end of the shot, and a close view of the
    crowd (the creatures nearest the middle of them) at each of those times."""
    from bestiary.usd.posed import posed_surfaces, shot_range
    from bestiary.usd.sky import read_cameras

    start, end = shot_range(stage)
    times = sorted({start, float(round(0.5 * (start + end))), end})
    # point instancers unexpanded: the renderer instances their prototypes
    posed = {time: posed_surfaces(stage, time, expand=False) for time in times}
    middle = times[len(times) // 2]
    cameras = read_cameras(stage)
    # each camera's view, then the terrain and the crowd at each time
    steps = Steps(len(cameras) + 2 * len(times), "render")
    pictures = _camera_pictures(stage, cameras, posed[middle], middle, name, out_dir,
                                settings, steps)
    # the overview frames the playable ground and what stands on it, not the far landscape
    bound, _ = _bound({start: [s for s in posed[start] if not s.name.startswith(FAR)]
                       or posed[start]})
    for time in times:
        file = out_dir / f"{name}_t{time:g}.png"
        _shoot(posed[time], bound, *WORLD_VIEW, None, file, settings)
        pictures.append(Picture(file, f"{name} at frame {time:g}"))
        steps.step(pictures[-1].caption)
        close = _crowd_bound(posed[time])
        if close is None:
            steps.total -= 1
            continue
        file = out_dir / f"{name}_t{time:g}_close.png"
        _shoot(_without_trees(posed[time]), close, *VIEWS["three_quarter"], None, file,
               settings)
        pictures.append(Picture(file, f"{name} crowd at frame {time:g}"))
        steps.step(pictures[-1].caption)
    return pictures


CLOSE = 3.0     # metres either side of the crowd's middle in a world's close view
FAR = "/World/Horizon"    # the landscape beyond the playable terrain
TREES = ("/World/Flora/Conifers", "/World/Flora/Broadleaves")   # left out of close views
HAZE = 2500.0   # metres over which the air hides two thirds of what lies behind it


def _camera_pictures(stage, cameras: dict, surfaces: list, time: float, name: str,
                     out_dir: Path, settings: RenderSettings, steps: Steps) -> list[Picture]:
    """The view through each of `cameras` (bestiary.usd.sky.read_cameras: the cameras under
    /World/Cameras) at `time`, lit by the world's dome light and sun, `settings.size`
    pixels wide at the camera's aspect ratio; a progress step each."""
    from bestiary.adapters.images import write_png
    from bestiary.adapters.mitsuba import Camera, Lights
    from bestiary.adapters.mitsuba import render as path_trace
    from bestiary.geometry.surface.patterns import to_srgb
    from bestiary.usd.sky import camera_view, read_lights

    if not cameras:
        return []
    found = read_lights(stage, time)
    lights = Lights(haze=HAZE)
    if found["sky"] is not None:
        lights = Lights(sky_map=found["sky"][0], sky_scale=found["sky"][1], haze=HAZE)
    if found["sun"] is not None:
        towards, intensity, colour = found["sun"]
        lights = Lights(sky_map=lights.sky_map, sky_scale=lights.sky_scale,
                        sun=tuple(-towards), irradiance=intensity, colour=colour, haze=HAZE)
    pictures = []
    for camera_name, prim in cameras.items():
        view = camera_view(prim, time)
        size = (settings.size, max(1, int(round(settings.size / view["aspect"]))))
        camera = Camera(origin=tuple(view["origin"]), target=tuple(view["target"]),
                        up=tuple(view["up"]), fov=view["fov"])
        image = path_trace(surfaces, camera, size=size, spp=settings.spp, lights=lights)
        file = out_dir / f"{name}_{camera_name.lower()}.png"
        write_png(file, to_srgb(image), colour_space="sRGB", stage="render")
        log.info("render: %s", file)
        pictures.append(Picture(file, f"{name} {camera_name} camera, frame {time:g}"))
        steps.step(pictures[-1].caption)
    return pictures


def _crowd_bound(surfaces: list) -> np.ndarray | None:
    """(2, 3) a box CLOSE metres around the creature nearest the middle of the crowd, or
    None for a world without creatures."""
    centres = np.array([s.points.mean(axis=0) for s in surfaces
                        if s.name.startswith("/World/Creatures/")])
    if not len(centres):
        return None
    middle = centres[np.argmin(np.linalg.norm(centres - np.median(centres, axis=0), axis=1))]
    return np.array([middle - [CLOSE, 0.5, CLOSE], middle + [CLOSE, 1.0, CLOSE]])


def render_world_view(path: Path, file: Path, *, size: int = 384, spp: int = 8) -> None:
    """The crowd of the world at `path` (the whole terrain when it has no creatures) in the
    middle of its shot: a size^2 PNG at `file`."""
    from pxr import Usd

    from bestiary.usd.posed import posed_surfaces, shot_range

    stage = Usd.Stage.Open(str(path))
    start, end = shot_range(stage)
    # point instancers unexpanded: the renderer instances their prototypes
    surfaces = posed_surfaces(stage, float(round(0.5 * (start + end))), expand=False)
    close = _crowd_bound(surfaces)
    bound = close if close is not None else _bound({0: surfaces})[0]
    file.parent.mkdir(parents=True, exist_ok=True)
    _shoot(_without_trees(surfaces) if close is not None else surfaces, bound,
           *(VIEWS["three_quarter"] if close is not None else WORLD_VIEW),
           None, file, RenderSettings(size=size, spp=spp, frames=0))


def _without_trees(surfaces: list) -> list:
    """The surfaces but the trees': they stand between a close view from above and the
    crowd (a close view was the inside of a canopy)."""
    return [s for s in surfaces if not s.name.startswith(TREES)]


def _bound(posed: dict) -> tuple[np.ndarray, float]:
    """((2, 3) the box holding every surface of `posed` (time -> surfaces), the lowest
    point's height)."""
    points = [s.points if s.instances is None else s.instances[:, 3, :3]
              for surfaces in posed.values() for s in surfaces]
    if not points:
        raise InputError("nothing to render: the stage draws no meshes")
    box = np.array([np.min([p.min(axis=0) for p in points], axis=0),
                    np.max([p.max(axis=0) for p in points], axis=0)])
    return box, float(box[0, 1])


def _shoot(surfaces: list, bound: np.ndarray, azimuth: float, elevation: float,
           ground: float | None, file: Path, settings: RenderSettings, fill: float = 0.9
           ) -> None:
    """Render `surfaces` (bestiary.usd.posed.Surface) framing `bound` from the view (degrees)
    and write `file`."""
    from bestiary.adapters.images import write_png
    from bestiary.adapters.mitsuba import Camera
    from bestiary.adapters.mitsuba import render as path_trace
    from bestiary.geometry.surface.patterns import to_srgb
    centre = bound.mean(axis=0)
    radius = 0.5 * float(np.linalg.norm(bound[1] - bound[0])) or 1.0
    fov = 30.0
    distance = radius / np.sin(np.radians(0.5 * fov)) / fill
    a, e = np.radians(azimuth), np.radians(elevation)
    direction = np.array([np.sin(a) * np.cos(e), np.sin(e), np.cos(a) * np.cos(e)])
    camera = Camera(origin=tuple(centre + distance * direction), target=tuple(centre), fov=fov)
    image = path_trace(surfaces, camera,
                       size=(settings.size, settings.size), spp=settings.spp, ground=ground,
                       ground_size=400.0 * radius)
    write_png(file, to_srgb(image), colour_space="sRGB", stage="render")
    log.info("render: %s", file)


def _contact_sheet(pictures: list[Picture], file: Path, columns: int = 4) -> Picture:
    """Every picture, captioned, on one sheet `columns` wide."""
    from bestiary.adapters.images import read_image, with_caption, write_png

    tiles = [with_caption(read_image(p.path, stage="render")[..., :3], p.caption)
             for p in pictures]
    # cells as large as the largest picture (a camera's is wider than it is tall)
    h, w = max(t.shape[0] for t in tiles), max(t.shape[1] for t in tiles)
    rows = -(-len(tiles) // columns)
    sheet = np.full((rows * h, min(columns, len(tiles)) * w, 3), 0.08, dtype=np.float32)
    for k, tile in enumerate(tiles):
        r, c = divmod(k, columns)
        sheet[r * h:r * h + tile.shape[0], c * w:c * w + tile.shape[1]] = tile
    write_png(file, sheet, colour_space="sRGB", stage="render")
    return Picture(file, "contact sheet")
