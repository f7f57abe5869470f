"""`bestiary render` and `bestiary gallery`."""

from __future__ import annotations

import sys
from pathlib import Path


def add_commands(sub) -> dict:
    """Add this group's subcommands to `sub`; returns {command: function}."""
    render = sub.add_parser(
        "render", help="render an asset or a world to PNGs with Mitsuba 3",
        description="Path-trace pictures of an asset (each look from a 3/4 and a side view, "
                    "frames across one run cycle) or a world (the view through each of its "
                    "cameras, lit by its sky and sun, then the terrain and a close view of "
                    "the crowd at the start, middle and end of the shot), and a contact sheet "
                    "of them, into DIR. Needs the render extra: pip install 'bestiary[render]'.")
    render.add_argument("usd", type=Path, metavar="ASSET_OR_WORLD",
                        help="a creature's <name>.usda or a world.usda")
    render.add_argument("-o", "--out", type=Path, default=Path("renders"), metavar="DIR",
                        help="where the pictures go (default: renders)")
    render.add_argument("--size", type=_positive, default=512, metavar="PIXELS",
                        help="pixels per side of each picture (default: 512)")
    render.add_argument("--spp", type=_positive, default=32,
                        help="samples per pixel: more is smoother and slower (default: 32)")
    render.add_argument("--frames", type=_count, default=6,
                        help="pictures across the run cycle of an asset (default: 6)")
    render.add_argument("--animation", default="run", metavar="CLIP",
                        help="an asset's clip the frames are taken from: run, walk, idle or "
                             "graze, as its `animation` variant set names them (default: "
                             "run; one cycle of it, the whole clip for idle and graze)")
    render.add_argument("--views", type=_views, default=None, metavar="VIEW,...",
                        help="each look's views of an asset, from three_quarter, side and "
                             "above (default: three_quarter,side)")
    gallery = sub.add_parser(
        "gallery", help="write a one-page HTML gallery of built assets and worlds",
        description="Write DIR/index.html and DIR/img/: a card per creature asset (its "
                    "thumbnail, from .thumbs/256x256/ when it has one, else rendered now; "
                    "joints, faces per LOD, looks, run speed, size; its strict validation "
                    "findings) and per world (its crowd in the middle of the shot, counts, "
                    "findings) found under each OUT (OUT/creatures/<name>/<name>.usda, "
                    "OUT/world/world.usda and the world's species) or given as a .usda "
                    "file. DIR is published whole; keep it as a CI artifact. Needs the "
                    "render extra.")
    gallery.add_argument("roots", nargs="+", type=Path, metavar="OUT_OR_USD",
                         help="output folders (holding creatures/ and world/) or .usda files")
    gallery.add_argument("-o", "--out", type=Path, default=Path("gallery"), metavar="DIR",
                         help="the gallery folder (default: gallery)")
    gallery.add_argument("--spp", type=_positive, default=8,
                         help="samples per pixel of pictures rendered now (default: 8)")
    gallery.add_argument("--title", default="bestiary gallery", help="the page's title")
    gallery.add_argument("--looks", action="store_true",
                         help="also show every look of each creature from above and from the "
                              "side (rendered now, at --spp), under its card")
    return {"render": cmd_render, "gallery": cmd_gallery}


def _positive(text: str) -> int:
    import argparse

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if not 1 <= value <= 8192:
        raise argparse.ArgumentTypeError(f"{value} is not between 1 and 8192")
    return value


def _views(text: str) -> tuple[str, ...]:
    import argparse

    from bestiary.render import VIEWS

    views = tuple(v.strip() for v in text.split(",") if v.strip())
    unknown = [v for v in views if v not in VIEWS]
    if unknown or not views:
        raise argparse.ArgumentTypeError(f"{', '.join(unknown) or repr(text)}: not a view "
                                         f"(views: {', '.join(VIEWS)})")
    return views


def _count(text: str) -> int:
    return 0 if text.strip() == "0" else _positive(text)


def cmd_gallery(args) -> int:
    from bestiary.gallery import write_gallery

    index = write_gallery(args.roots, args.out, spp=args.spp, title=args.title,
                          looks=args.looks)
    sys.stdout.write(f"{index}\n")
    return 0


def cmd_render(args) -> int:
    from bestiary.render import LOOK_VIEWS, RenderSettings, render

    settings = RenderSettings(size=args.size, spp=args.spp, frames=args.frames,
                              animation=args.animation, views=args.views or LOOK_VIEWS)
    pictures = render(args.usd, args.out, settings)
    sys.stdout.write("".join(f"{p.path}\n" for p in pictures))
    return 0
