"""UV and TEX rules: texture coordinates and textures (usd-conventions sections 4 and 5)."""

from __future__ import annotations

import os
import struct
import tempfile
import zlib

import numpy as np
from pxr import Ar, Sdf, Usd, UsdGeom, UsdShade

from bestiary.validators.base import Severity, file_memo, prims, rule
from bestiary.validators.mesh_rules import meshes

COLOUR_INPUTS = {"diffuseColor", "emissiveColor", "specularColor"}


def _st(mesh: UsdGeom.Mesh, any_type: bool = False):
    """The mesh's authored `st` primvar, or None; unless `any_type`, only an array of 2-vectors
    (UV.001 names any other type, which the other UV rules cannot read)."""
    primvar = UsdGeom.PrimvarsAPI(mesh.GetPrim()).GetPrimvar("st")
    if not (primvar and primvar.HasAuthoredValue()):
        return None
    kind = primvar.GetTypeName()
    if not any_type and not (kind.isArray and kind.scalarType.type.typeName in
                             ("GfVec2f", "GfVec2d", "GfVec2h")):
        return None
    return primvar


@rule("UV.001", Severity.FAILURE)
def st_type_and_interpolation(stage: Usd.Stage):
    """`primvars:st` is texCoord2f[] with vertex or faceVarying interpolation (4.4).

    A float2[] st loses its texture-coordinate role, and constant or uniform st cannot map a
    texture; importers then drop the UVs.
    """
    for mesh in meshes(stage):
        st = _st(mesh, any_type=True)
        if st is None:
            continue
        site = f"<{st.GetAttr().GetPath()}>"
        if st.GetTypeName() != Sdf.ValueTypeNames.TexCoord2fArray:
            yield (site, f"type is {st.GetTypeName()}, not texCoord2f[]",
                   "author st as texCoord2f[]")
        if st.GetInterpolation() not in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.faceVarying):
            yield (site, f"interpolation is {st.GetInterpolation()}, not vertex or faceVarying",
                   "author faceVarying st (seams) or vertex st")


@rule("UV.002", Severity.FAILURE)
def st_indices_in_range(stage: Usd.Stage):
    """st has one value (or index) per element of its interpolation, and every index names
    a value (4.4)."""
    for mesh in meshes(stage):
        st = _st(mesh)
        if st is None:
            continue
        site = f"<{st.GetAttr().GetPath()}>"
        values = st.Get()
        indices = st.GetIndices() if st.IsIndexed() else None
        count = len(indices) if indices is not None else len(values)
        if st.GetInterpolation() == UsdGeom.Tokens.faceVarying:
            want = len(mesh.GetFaceVertexIndicesAttr().Get() or [])
        elif st.GetInterpolation() == UsdGeom.Tokens.vertex:
            want = len(mesh.GetPointsAttr().Get() or [])
        else:
            continue
        if count != want:
            yield (site, f"{count} st elements for {want} {st.GetInterpolation()} elements",
                   "author one st (or index) per element")
        if indices is not None:
            idx = np.asarray(indices)
            bad = int(np.count_nonzero((idx < 0) | (idx >= len(values))))
            if bad:
                yield (site, f"{bad} of {len(idx)} st indices outside 0..{len(values) - 1}",
                       "re-export the UVs")


@rule("UV.003", Severity.WARNING)
def st_in_unit_square(stage: Usd.Stage):
    """st values lie in [0, 1]: bestiary atlases never tile, so a value outside is a broken
    unwrap."""
    for mesh in meshes(stage):
        st = _st(mesh)
        if st is None:
            continue
        values = np.asarray(st.Get(), dtype=np.float64).reshape(-1, 2)
        bad = int(np.count_nonzero(np.any((values < -1e-6) | (values > 1 + 1e-6), axis=1)))
        if bad:
            yield (f"<{st.GetAttr().GetPath()}>", f"{bad} of {len(values)} st values outside "
                   f"[0, 1] (range {values.min():.3g} to {values.max():.3g})",
                   "re-unwrap into the unit square")


def _texture_uses(stage: Usd.Stage):
    """(texture shader, surface input name) for every UsdUVTexture feeding a surface."""
    for prim in prims(stage):
        if not prim.IsA(UsdShade.Shader):
            continue
        shader = UsdShade.Shader(prim)
        for inp in shader.GetInputs():
            for source in inp.GetConnectedSources()[0]:
                tex = UsdShade.Shader(source.source.GetPrim())
                if tex and tex.GetShaderId() == "UsdUVTexture":
                    yield tex, inp.GetBaseName()


def _textures(stage: Usd.Stage):
    for prim in prims(stage):
        if prim.IsA(UsdShade.Shader) and UsdShade.Shader(prim).GetShaderId() == "UsdUVTexture":
            yield UsdShade.Shader(prim)


@rule("TEX.001", Severity.FAILURE)
def texture_files_resolve(stage: Usd.Stage):
    """Every UsdUVTexture names a file that resolves (5.2)."""
    for tex in _textures(stage):
        value = tex.GetInput("file").Get() if tex.GetInput("file") else None
        if value is None or not value.path:
            yield (f"<{tex.GetPath()}>", "inputs:file is not authored", "author the texture")
        elif not value.resolvedPath:
            yield (f"<{tex.GetPath()}>", f"texture {value.path!r} does not resolve",
                   "write the texture or fix the path")


@rule("TEX.002", Severity.FAILURE)
def texture_colour_space(stage: Usd.Stage):
    """Colour textures (diffuse, emissive, specular) read as sRGB; data textures (normal,
    roughness, metallic, occlusion, opacity, displacement) read as raw (5.3).

    Data read as sRGB is gamma-curved: roughness looks wrong and normals bend.
    """
    for tex, use in _texture_uses(stage):
        inp = tex.GetInput("sourceColorSpace")
        have = inp.Get() if inp else None
        want = "sRGB" if use in COLOUR_INPUTS else "raw"
        if have != want:
            yield (f"<{tex.GetPath()}>", f"feeds {use} with sourceColorSpace "
                   f"{have or 'unauthored (auto)'}, want {want}",
                   f"set inputs:sourceColorSpace = \"{want}\"")


@rule("TEX.003", Severity.FAILURE)
def normal_map_scale_bias(stage: Usd.Stage):
    """A normal map (an 8-bit texture feeding `normal`) maps [0, 1] to [-1, 1] with
    scale (2, 2, 2, 1) and bias (-1, -1, -1, 0) (5.4)."""
    for tex, use in _texture_uses(stage):
        if use != "normal":
            continue
        scale = tex.GetInput("scale").Get() if tex.GetInput("scale") else None
        bias = tex.GetInput("bias").Get() if tex.GetInput("bias") else None
        if scale is None or bias is None or \
                not np.allclose(list(scale), [2, 2, 2, 1]) or \
                not np.allclose(list(bias), [-1, -1, -1, 0]):
            yield (f"<{tex.GetPath()}>", f"normal map scale {scale} and bias {bias}; want "
                   f"(2, 2, 2, 1) and (-1, -1, -1, 0)", "set inputs:scale and inputs:bias")


@rule("TEX.004", Severity.FAILURE)
def texture_files_whole(stage: Usd.Stage):
    """Every texture file a UsdUVTexture names is a whole image: a PNG's chunks are all
    there and pass their CRCs, a JPEG ends where it says; other formats are read through
    OpenImageIO when it is installed (5.2).

    A truncated or overwritten texture still resolves, so TEX.001 passes it; renderers
    then draw it black, half-loaded or not at all.
    """
    memo = file_memo()
    for tex in _textures(stage):
        value = tex.GetInput("file").Get() if tex.GetInput("file") else None
        if value is None or not value.resolvedPath:
            continue   # TEX.001
        key = ("TEX.004", value.resolvedPath)
        if key not in memo:       # one file, many variant combinations and instances
            memo[key] = image_fault(value.resolvedPath)
        if memo[key]:
            yield (f"<{tex.GetPath()}>", f"texture {value.path!r} {memo[key]}",
                   "write the texture again (bestiary build rebuilds it)")


def image_fault(resolved: str) -> str | None:
    """What is wrong with the image file at a resolved asset path (a file, or a member of a
    usdz package), or None when it is whole."""
    asset = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(resolved))
    if asset is None:
        return "cannot be opened"
    data = bytes(asset.GetBuffer())
    name = resolved.rstrip("]").rsplit(".", 1)[-1].lower()
    if name == "png":
        return _png_fault(data)
    if name in ("jpg", "jpeg"):
        if not data.startswith(b"\xff\xd8"):
            return "is not a JPEG file (no start-of-image marker)"
        # the image's end marker follows its last scan (an EXIF thumbnail has its own
        # markers earlier on; some cameras append bytes after the end)
        scan = data.rfind(b"\xff\xda")
        return None if scan >= 0 and data.rfind(b"\xff\xd9") > scan else \
            f"is cut short: no end-of-image marker after its last scan ({len(data)} bytes)"
    return _decoded_fault(resolved, data, name)


PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _png_fault(data: bytes) -> str | None:
    """Walk a PNG's chunks: IHDR first, at least one IDAT, IEND last, every CRC right."""
    if not data.startswith(PNG_SIGNATURE):
        return "is not a PNG file (no PNG signature)"
    at, kinds = len(PNG_SIGNATURE), []
    while at < len(data):
        if at + 12 > len(data):
            return f"is cut short at byte {at} of a chunk header"
        length, kind = struct.unpack(">I4s", data[at:at + 8])
        end = at + 12 + length
        if end > len(data):
            return (f"is cut short: its {kind.decode('latin-1')} chunk at byte {at} wants "
                    f"{length} bytes, the file ends {end - len(data)} bytes early")
        crc = struct.unpack(">I", data[end - 4:end])[0]
        if zlib.crc32(data[at + 4:end - 4]) & 0xFFFFFFFF != crc:
            return f"is damaged: its {kind.decode('latin-1')} chunk at byte {at} fails its CRC"
        kinds.append(kind)
        at = end
        if kind == b"IEND":
            break
    if not kinds or kinds[0] != b"IHDR":
        return "is not a whole PNG: it does not start with an IHDR chunk"
    if b"IDAT" not in kinds:
        return "is not a whole PNG: it holds no image data (IDAT)"
    if kinds[-1] != b"IEND":
        return f"is cut short: no IEND chunk in its {len(data)} bytes"
    return None


def _decoded_fault(resolved: str, data: bytes, extension: str) -> str | None:
    """Read another format whole through OpenImageIO, when it is installed (a package's
    member through a scratch copy)."""
    try:
        import OpenImageIO as oiio
    except ImportError:
        return None      # the textures extra is not installed: the structure is unchecked
    if os.path.isfile(resolved):
        return _oiio_fault(oiio, resolved)
    with tempfile.TemporaryDirectory() as scratch:
        path = os.path.join(scratch, f"texture.{extension}")
        with open(path, "wb") as out:
            out.write(data)
        return _oiio_fault(oiio, path)


def _oiio_fault(oiio, path: str) -> str | None:
    image = oiio.ImageBuf(path)
    if image.read(force=True) and not image.has_error:
        return None
    why = (image.geterror() or "unreadable").splitlines()[0]
    return f"cannot be read: {why}"
