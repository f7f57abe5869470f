"""UV and TEX rules: texture coordinates and textures (usd-conventions sections 4 and 5)."""

from __future__ import annotations

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdShade

from bestiary.validators.base import Severity, prims, rule
from bestiary.validators.mesh_rules import meshes

COLOUR_INPUTS = {"diffuseColor", "emissiveColor", "specularColor"}


def _st(mesh: UsdGeom.Mesh):
    primvar = UsdGeom.PrimvarsAPI(mesh.GetPrim()).GetPrimvar("st")
    return primvar if primvar and primvar.HasAuthoredValue() else None


@rule("UV.001", Severity.FAILURE)
def st_type_and_interpolation(stage: Usd.Stage):
    """`primvars:st` is texCoord2f[] with vertex or faceVarying interpolation (4.4).

    A float2[] st loses its texture-coordinate role, and constant or uniform st cannot map a
    texture; importers then drop the UVs.
    """
    for mesh in meshes(stage):
        st = _st(mesh)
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
