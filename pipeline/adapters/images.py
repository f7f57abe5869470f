"""OpenImageIO: write 8-bit PNG maps with their colour space, and optional mipmapped .tx."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bestiary.adapters import require

# zlib level of every PNG written: on the maps of 12 creatures (30 maps, 1024^2), level 4
# writes in half the time of OpenImageIO's default 6 (1.34-1.51 s against 2.70-2.77 s) for
# files 7.7 % larger; the pixels are the same at every level
PNG_ZLIB_LEVEL = 4
# the rows' filter: "up" (each row less the one above) for every row, where libpng's default
# tries all five on each row and keeps the best. On a quadruped's six 1024^2 maps: 0.14 s
# against 0.22 s in one thread, for files 1.3 % larger (2.34 MB against 2.31); pixels the same
PNG_FILTER_UP = 32             # libpng's PNG_FILTER_UP bit


def write_png(path: Path, image: np.ndarray, *, colour_space: str, stage: str = "texture"
              ) -> None:
    """image (res, res[, c]) in [0, 1] -> 8-bit PNG; colour_space "sRGB" or "Raw" (data).
    A fourth channel is stored as it is: OpenImageIO would otherwise take it for
    premultiplied alpha and divide the others by it (a splat's snow weight is not alpha)."""
    oiio = require("OpenImageIO", stage, "textures")
    pixels = np.clip(np.rint(np.asarray(image) * 255.0), 0, 255).astype(np.uint8)
    if pixels.ndim == 2:
        pixels = pixels[..., None]
    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], pixels.shape[2], "uint8")
    spec.attribute("oiio:ColorSpace", colour_space)
    spec.attribute("oiio:UnassociatedAlpha", 1)
    spec.attribute("png:compressionLevel", PNG_ZLIB_LEVEL)
    spec.attribute("png:filter", PNG_FILTER_UP)
    out = oiio.ImageOutput.create(str(path))
    if out is None or not out.open(str(path), spec):
        raise OSError(f"OpenImageIO cannot write {path}: {oiio.geterror()}")
    ok = out.write_image(np.ascontiguousarray(pixels))
    out.close()
    if not ok:
        raise OSError(f"OpenImageIO failed writing {path}: {oiio.geterror()}")


def make_tx(source: Path, target: Path, *, stage: str = "texture") -> None:
    """A tiled, mipmapped .tx beside the PNG (offline renderers)."""
    oiio = require("OpenImageIO", stage, "textures")
    buf = oiio.ImageBuf(str(source))
    config = oiio.ImageSpec()
    config.attribute("maketx:filtername", "lanczos3")
    if not oiio.ImageBufAlgo.make_texture(oiio.MakeTxTexture, buf, str(target), config):
        raise OSError(f"OpenImageIO make_texture failed for {target}: {oiio.geterror()}")


def read_image(path: Path, *, stage: str = "texture") -> np.ndarray:
    """(h, w, c) float in [0, 1] (tests and benchmarks), channels as stored (a fourth one
    is not multiplied into the others)."""
    oiio = require("OpenImageIO", stage, "textures")
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)
    buf = oiio.ImageBuf(str(path), 0, 0, config)
    return np.asarray(buf.get_pixels(oiio.FLOAT))


def with_caption(image: np.ndarray, text: str, *, height: int = 22, stage: str = "render"
                 ) -> np.ndarray:
    """image (h, w, 3) in [0, 1] with a dark strip of `height` pixels on top holding `text`
    in OpenImageIO's built-in font: (h + height, w, 3)."""
    oiio = require("OpenImageIO", stage, "textures")
    strip = oiio.ImageBuf(oiio.ImageSpec(image.shape[1], height, 3, "float"))
    oiio.ImageBufAlgo.fill(strip, (0.08, 0.08, 0.09))
    oiio.ImageBufAlgo.render_text(strip, 6, int(height * 0.75), text, int(height * 0.7), "",
                                  (0.92, 0.92, 0.92))
    caption = np.asarray(strip.get_pixels(oiio.FLOAT), dtype=np.float32)
    return np.concatenate([caption[..., :3], np.asarray(image, dtype=np.float32)], axis=0)
