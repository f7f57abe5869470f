"""Surface: the UV atlas, baked coats (seamless, no black gutters, non-trivial, deterministic),
UsdPreviewSurface looks with a look variant set, and the usdz package."""

import numpy as np
import pytest
from conftest import EXAMPLES
from pxr import Sdf, Usd, UsdGeom, UsdShade

from bestiary.adapters.images import read_image
from bestiary.genome.formats import load_genome
from bestiary.geometry.surface.coat_measures import sample
from bestiary.geometry.surface.patterns import PRESETS
from bestiary.geometry.surface.raster import coverage, rasterize
from bestiary.runner import load_pipeline_config, run_iter
from bestiary.validators import check_file

RES = 256
SURFACE = ["mesh.triangle_budget=5000", "smooth.lod_budgets=[2000]", f"uv.resolution={RES}",
           f"texture.resolution={RES}", f"texture.looks={list(PRESETS)!r}".replace("'", '"'),
           "texture.rd_steps=1500"]


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("surface")
    genome = load_genome(EXAMPLES / "lizard.toml")
    results = list(run_iter(genome, load_pipeline_config(None, SURFACE), out))
    folder = out / "creatures" / genome.name
    return genome, folder, results


def body(folder):
    stage = Usd.Stage.Open(str(folder / "lizard.usda"))
    return stage, UsdGeom.Mesh(stage.GetPrimAtPath("/lizard/Body"))


def uv_corners(mesh):
    st = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
    values = np.array(st.Get())
    indices = np.array(st.GetIndices())
    return values[indices].reshape(-1, 3, 2), indices, values


def test_st_is_indexed_face_varying_texcoords_in_the_unit_square(built):
    _, folder, results = built
    stage, mesh = body(folder)
    st = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
    assert st.GetTypeName() == Sdf.ValueTypeNames.TexCoord2fArray
    assert st.GetInterpolation() == UsdGeom.Tokens.faceVarying and st.IsIndexed()
    corners, indices, values = uv_corners(mesh)
    assert len(indices) == len(mesh.GetFaceVertexIndicesAttr().Get())
    assert values.min() >= 0.0 and values.max() <= 1.0
    summary = next(r.summary for r in results if r.name == "uv")
    assert "charts" in summary and "utilisation" in summary and "stretch" in summary


def test_charts_never_overlap(built):
    _, folder, _ = built
    _, mesh = body(folder)
    corners, _, _ = uv_corners(mesh)
    # shrink every triangle towards its centre so shared edges do not count, then rasterise
    # each triangle alone: a texel claimed twice is an overlap
    centre = corners.mean(axis=1, keepdims=True)
    counts = coverage(centre + 0.9 * (corners - centre), 1024)
    assert np.count_nonzero(counts > 1) <= 1e-4 * np.count_nonzero(counts)


def test_the_mesh_keeps_its_points_and_topology(built):
    """UVs are face-varying: unwrapping splits no vertex, so the published Body is the smooth
    stage's LOD 0 point for point and face for face, still closed and manifold."""
    from bestiary.runner import run_artifacts

    genome, folder, _ = built
    smoothed = run_artifacts(genome, ("genome", "skeleton", "mesh", "smooth"),
                             SURFACE)["mesh"]
    _, mesh = body(folder)
    points = np.array(mesh.GetPointsAttr().Get(), dtype=np.float64)
    counts = np.array(mesh.GetFaceVertexCountsAttr().Get())
    indices = np.array(mesh.GetFaceVertexIndicesAttr().Get())
    assert points.shape == smoothed.points.shape
    assert np.allclose(points, smoothed.points, rtol=0, atol=1e-6)    # float32 in the layer
    assert np.array_equal(counts, smoothed.face_counts)
    assert np.array_equal(indices, smoothed.face_indices)
    tris = indices.reshape(-1, 3)
    edges = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    _, uses = np.unique(edges, axis=0, return_counts=True)
    assert np.all(uses == 2)                     # every edge between exactly two triangles




@pytest.mark.parametrize("look", ["tiger", "zebra", "giraffe", "reaction_diffusion"])
def test_seams_match_across_charts(built, look):
    _, folder, _ = built
    _, mesh = body(folder)
    corners, indices, values = uv_corners(mesh)
    tris = np.array(mesh.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3)
    st_index = indices.reshape(-1, 3)
    # seam edges: the same two points, reached through different uvs from either side
    edges = {}
    for t, tri in enumerate(tris):
        for k in range(3):
            a, b = tri[k], tri[(k + 1) % 3]
            edges.setdefault((min(a, b), max(a, b)), []).append((t, k))
    uv_a, uv_b = [], []
    for (a, b), sides in edges.items():
        if len(sides) != 2:
            continue
        (t0, k0), (t1, k1) = sides
        p0 = {tris[t0][k]: values[st_index[t0][k]] for k in range(3)}
        p1 = {tris[t1][k]: values[st_index[t1][k]] for k in range(3)}
        if np.allclose(p0[a], p1[a]) and np.allclose(p0[b], p1[b]):
            continue
        # the edge's midpoint in each side's chart: the one surface point, read as a
        # renderer reads it there (bilinearly, the chart's own texels and its baked gutter)
        for point, out in ((p0, uv_a), (p1, uv_b)):
            out.append(0.5 * (point[a] + point[b]))
    assert len(uv_a) > 20
    image = read_image(folder / "textures" / f"lizard_{look}_basecolor.png")
    difference = np.abs(sample(image, np.array(uv_a)) - sample(image, np.array(uv_b)))
    # the same surface point seen from both charts: nearly the same colour. Where a mark's
    # edge crosses the seam the two charts' texel grids reconstruct it a little apart, so
    # a few samples differ more; a real seam (charts painted from different places)
    # differs everywhere. (Read half a texel into each chart, as this test did, a pair
    # crossed a texel of every soft edge: it counted the edges' own slope as a seam.)
    worst = difference.max(axis=1)
    assert np.median(worst) < 0.02, np.median(worst)
    assert np.mean(worst < 0.1) > 0.87, np.mean(worst < 0.1)
    # and the check can fail: pairing each seam point with another seam's differs far more
    other = np.roll(np.array(uv_b), len(uv_b) // 2, axis=0)
    unrelated = np.abs(sample(image, np.array(uv_a)) - sample(image, other)).max(axis=1)
    assert np.mean(unrelated) > 2.0 * np.mean(worst)


@pytest.mark.parametrize("look", PRESETS)
def test_every_preset_has_a_pattern_and_no_black_gutters(built, look):
    _, folder, _ = built
    _, mesh = body(folder)
    corners, _, _ = uv_corners(mesh)
    covered = rasterize(corners, RES).covered
    image = read_image(folder / "textures" / f"lizard_{look}_basecolor.png")
    assert image[~covered].max(axis=1).min() > 0.02          # gutters filled, never black
    luminance = image[covered] @ np.array([0.2126, 0.7152, 0.0722])
    assert luminance.std() > 0.04, luminance.std()           # a pattern, not a flat coat
    normal = read_image(folder / "textures" / f"lizard_{look}_normal.png")
    assert np.all(normal[..., 2] > 0.5)                       # tangent-space: facing out
    rough = read_image(folder / "textures" / f"lizard_{look}_roughness.png")
    assert 0.0 < rough.min() and rough.max() <= 1.0


def test_bakes_are_deterministic(built, tmp_path):
    genome, folder, _ = built
    config = load_pipeline_config(None, SURFACE[:4] + ['texture.looks=["leopard"]'])
    list(run_iter(genome, config, tmp_path))
    again = tmp_path / "creatures" / "lizard" / "textures" / "lizard_leopard_basecolor.png"
    first = folder / "textures" / "lizard_leopard_basecolor.png"
    assert again.read_bytes() == first.read_bytes()


def test_looks_are_materials_switched_by_a_variant_and_validate(built):
    _, folder, _ = built
    stage, mesh = body(folder)
    root = stage.GetDefaultPrim()
    looks = root.GetVariantSets().GetVariantSet("look")
    assert looks.GetVariantNames() == sorted(PRESETS) or set(looks.GetVariantNames()) == \
        set(PRESETS)
    for name in PRESETS:
        looks.SetVariantSelection(name)
        material, _ = UsdShade.MaterialBindingAPI(mesh.GetPrim()).ComputeBoundMaterial()
        assert material.GetPath().name == name.capitalize()
        surface = material.ComputeSurfaceSource()[0]
        tex = UsdShade.Shader(surface.GetInput("diffuseColor").GetConnectedSources()[0][0]
                              .source.GetPrim())
        assert tex.GetInput("file").Get().resolvedPath
        assert tex.GetInput("sourceColorSpace").Get() == "sRGB"
    assert mesh.GetDisplayColorPrimvar().Get()                # the fallback colour
    assert check_file(folder / "lizard.usda") == []
    assert check_file(folder / "lizard_payload.usdc") == []


def test_package_writes_a_valid_usdz(cli, tmp_path):
    # two looks, not every preset: packaging validates each variant of what it reads and
    # of what it writes, and the looks multiply them
    overrides = SURFACE[:2] + ["uv.resolution=64", "texture.resolution=64",
                               'texture.looks=["hippo", "tiger"]']
    list(run_iter(load_genome(EXAMPLES / "lizard.toml"), load_pipeline_config(None, overrides),
                  tmp_path / "out"))
    folder = tmp_path / "out" / "creatures" / "lizard"
    target = tmp_path / "lizard.usdz"
    result = cli("package", folder / "lizard.usda", "-o", target)
    assert result.code == 0, result.out + result.err
    assert check_file(target) == []
    import zipfile

    with zipfile.ZipFile(target) as z:
        names = z.namelist()
        assert names[0] == "lizard.usda" and any(n.endswith(".png") for n in names)
        for info in z.infolist():
            data_start = info.header_offset + 30 + len(info.filename) + len(info.extra)
            assert data_start % 64 == 0, info.filename


def test_write_tx_adds_mipmapped_textures(tmp_path):
    import OpenImageIO as oiio

    genome = load_genome(EXAMPLES / "lizard.toml")
    overrides = SURFACE[:2] + ["uv.resolution=64", "texture.resolution=64",
                               'texture.looks=["hippo"]', "texture.write_tx=true"]
    list(run_iter(genome, load_pipeline_config(None, overrides), tmp_path))
    tx = tmp_path / "creatures" / "lizard" / "textures" / "lizard_hippo_basecolor.tx"
    assert oiio.ImageBuf(str(tx)).nmiplevels == 7        # 64, 32, ..., 1


@pytest.fixture(scope="module")
def lizard_skin():
    """The lizard's LOD 0 skin, skeleton and body frames at its points."""
    from bestiary.geometry.surface.body_frame import body_frames
    from bestiary.runner import run_artifacts

    art = run_artifacts(load_genome(EXAMPLES / "lizard.toml"),
                        ("genome", "skeleton", "mesh", "smooth"), SURFACE[:2])
    mesh, skeleton = art["mesh"], art["skeleton"]
    return mesh, skeleton, body_frames(mesh.points, skeleton)


def vertex_sample(mesh, frames):
    from bestiary.geometry.surface.patterns import SurfaceSample

    return SurfaceSample(mesh.points, np.tile([0.0, 1.0, 0.0], (len(mesh.points), 1)),
                         frames.parent, frames.own, frames.blend)


def test_the_body_frame_runs_along_each_chain_and_round_it_from_the_back(lizard_skin):
    """issue 43: every skin point has its chain's phase (distance along it in local widths),
    the angle round it from the back, and the chain's local width; a leg takes over from
    the trunk's frame over two widths past the hip."""
    from bestiary.geometry.surface.body_frame import KINDS

    mesh, skeleton, frames = lizard_skin
    own, p = frames.own, mesh.points
    trunk = (own.kind[:, KINDS.index("trunk")] == 1) & (frames.blend == 0)
    spine_y = np.interp(p[:, 2], skeleton.positions[:3, 2], skeleton.positions[:3, 1])
    above = trunk & (p[:, 1] > spine_y + 0.5 * own.width)
    below = trunk & (p[:, 1] < spine_y - 0.5 * own.width)
    assert above.sum() > 50 and below.sum() > 50
    assert np.median(own.around[above]) > 0.8 and np.median(own.around[below]) < -0.8
    # the trunk's phase grows from the pelvis forwards, a width at a time
    middle = trunk & (p[:, 2] > 0.02) & (p[:, 2] < 0.3)
    slope = np.polyfit(p[middle, 2], own.phase[middle], 1)[0]
    assert 0.6 < slope * np.median(own.width[middle]) < 1.6
    # widths follow the parts: a leg's is well under the trunk's
    legs = own.kind[:, KINDS.index("limb")] == 1
    assert np.median(own.width[legs]) < 0.7 * np.median(own.width[trunk])
    # feet are the legs' own frame; the hip blends
    feet = legs & (p[:, 1] < 0.1)
    assert np.all(frames.blend[feet] > 0.99)
    assert np.all(frames.blend[~legs & trunk] == 0)


def test_pattern_scale_changes_the_feature_size(lizard_skin):
    from bestiary.geometry.surface.looks import stripe_noises, zebra
    from bestiary.geometry.surface.patterns import Pattern

    mesh, _, frames = lizard_skin
    sample = vertex_sample(mesh, frames)
    tris = mesh.triangles()
    edges = np.unique(np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]]]), axis=1),
                      axis=0)
    # on the trunk, whose bands are several edges wide (a leg's are barely one at this budget)
    trunk = (frames.blend[edges] == 0).all(axis=1) & (frames.own.kind[edges, 0] == 1).all(axis=1)
    crossings = []
    for scale in (1.0, 2.0):
        pattern = Pattern("zebra", np.random.default_rng(4), 0.05, scale)
        value = pattern.framed(sample, zebra, stripe_noises(pattern, sample.points, 1.2))
        crossings.append(np.count_nonzero(((value[edges[:, 0]] > 0.5) !=
                                           (value[edges[:, 1]] > 0.5)) & trunk))
    assert crossings[1] < 0.7 * crossings[0]      # twice the scale: about half the stripes


def test_cells_follow_the_size_asked_for():
    """Spots, patches and scales are cells whose size follows the local width: at half the
    size, a line crosses twice as many cells."""
    from bestiary.geometry.surface.patterns import Pattern

    line = np.column_stack([np.full(20000, 0.11), np.full(20000, 0.07),
                            np.linspace(0.0, 4.0, 20000)])
    pattern = Pattern("leopard", np.random.default_rng(4), 0.1)
    changes = []
    for size in (0.05, 0.025):
        _, _, draw = pattern.cells(line, np.full(len(line), size), 0)
        changes.append(np.count_nonzero(np.diff(draw)))     # a new nearest cell
    f1, f2, _ = pattern.cells(line, np.full(len(line), 0.05), 0)
    assert np.all(f1 <= f2) and 0.2 < np.median(f1) < 0.8
    assert 1.6 < changes[1] / changes[0] < 2.5, changes


@pytest.mark.parametrize("look", PRESETS)
def test_every_look_countershades_but_the_zebras_bands_meet_under_the_belly(built, look,
                                                                             lizard_skin):
    """issue 43: a lighter belly and a darker back on every look (Thayer); the zebra's
    bands go on under the belly as over the back."""
    from bestiary.geometry.surface.coat_measures import countershading

    _, folder, _ = built
    mesh, _, frames = lizard_skin
    _, indices, values, image = baked_base_colour(folder, look)
    found = countershading(mesh.points, mesh.triangles(), values, indices.reshape(-1, 3),
                           image, frames)
    if look == "zebra":
        assert 0.6 < found["dark_share_belly_over_back"] < 1.6, found
    else:
        assert found["belly_over_back"] >= 1.3, found


@pytest.fixture(scope="module")
def striped(tmp_path_factory):
    """The lizard's tiger and zebra coats at 1024^2 (at 256^2 a leg's stripes are a few
    texels wide, too coarse to measure their direction)."""
    out = tmp_path_factory.mktemp("striped")
    genome = load_genome(EXAMPLES / "lizard.toml")
    overrides = SURFACE[:2] + ["uv.resolution=1024", "texture.resolution=1024",
                               'texture.looks=["tiger", "zebra"]']
    list(run_iter(genome, load_pipeline_config(None, overrides), out))
    return genome, out / "creatures" / genome.name, None


@pytest.mark.parametrize("look", ["tiger", "zebra"])
def test_stripes_run_across_the_chain_on_the_torso_and_legs(striped, look, lizard_skin):
    """issue 43: the stripes' luminance gradient runs along the chain (the stripe across
    it), within 25 degrees, on the trunk's flanks and on the legs, in their mean direction
    and face by face; they used to be iso-lines of the distance from the root (bullseyes
    on the hip)."""
    from bestiary.geometry.surface.coat_measures import stripe_orientation

    _, folder, _ = striped
    mesh, _, frames = lizard_skin
    _, indices, values, image = baked_base_colour(folder, look)
    found = stripe_orientation(mesh.points, mesh.triangles(), values, indices.reshape(-1, 3),
                               image, frames)
    assert found["torso_degrees"] <= 25 and found["legs_degrees"] <= 25, found
    # and face by face, not only on average
    assert found["torso_median_degrees"] <= 25 and found["legs_median_degrees"] <= 25, found


CAGE = ['mesh.mesher="sweep"', 'mesh.sweep_join="hull"', f"uv.resolution={RES}",
        f"texture.resolution={RES}", 'texture.looks=["tiger", "giraffe"]',
        "smooth.lod_budgets=[2000, 800]"]


@pytest.fixture(scope="module")
def cage_built(tmp_path_factory):
    out = tmp_path_factory.mktemp("cage")
    genome = load_genome(EXAMPLES / "lizard.toml")
    list(run_iter(genome, load_pipeline_config(None, CAGE), out))
    return out / "creatures" / genome.name


def test_a_sweep_cage_has_linear_face_varying_st_looks_and_lods_and_validates(cage_built):
    """issue 22: a Catmull-Clark sweep cage had one LOD and no UVs ("no UVs for a
    Catmull-Clark cage"): now its polygons are unwrapped whole, its st is authored linear
    within each face (as the coat is baked on the limit), and its LODs are its limit,
    decimated."""
    stage, mesh = body(cage_built)
    assert mesh.GetSubdivisionSchemeAttr().Get() == UsdGeom.Tokens.catmullClark
    assert mesh.GetFaceVaryingLinearInterpolationAttr().Get() == UsdGeom.Tokens.all
    st = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
    assert st.GetInterpolation() == UsdGeom.Tokens.faceVarying and st.IsIndexed()
    assert len(st.GetIndices()) == len(mesh.GetFaceVertexIndicesAttr().Get())
    values = np.array(st.Get())
    assert values.min() >= 0.0 and values.max() <= 1.0
    material, _ = UsdShade.MaterialBindingAPI(mesh.GetPrim()).ComputeBoundMaterial()
    assert material.GetPrim().GetName() == "Tiger"
    root = stage.GetDefaultPrim()
    for prim, faces in (("Body_lod1", 2000), ("Body_lod2", 800)):
        lod = UsdGeom.Mesh(root.GetChild(prim))
        assert lod.GetSubdivisionSchemeAttr().Get() == UsdGeom.Tokens.none
        assert list(set(lod.GetFaceVertexCountsAttr().Get())) == [3]
        assert len(lod.GetFaceVertexCountsAttr().Get()) == faces
    assert check_file(cage_built / "lizard.usda", variants="all") == []


@pytest.mark.parametrize("look", ["tiger", "giraffe"])
def test_a_sweep_cages_seams_match_on_its_limit_surface(cage_built, look):
    """Across every cage edge whose two faces lie in different charts, the edge's midpoint
    (the same limit point from both faces, st being linear in each) reads the same colour
    from either chart."""
    _, mesh = body(cage_built)
    counts = np.array(mesh.GetFaceVertexCountsAttr().Get())
    indices = np.array(mesh.GetFaceVertexIndicesAttr().Get())
    st = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
    values, st_index = np.array(st.Get()), np.array(st.GetIndices())
    starts = np.r_[0, np.cumsum(counts)[:-1]]
    edges = {}
    for face, (start, count) in enumerate(zip(starts, counts, strict=True)):
        for k in range(count):
            a, b = start + k, start + (k + 1) % count         # face corners
            key = (min(indices[a], indices[b]), max(indices[a], indices[b]))
            edges.setdefault(key, []).append((face, a, b))
    uv_a, uv_b = [], []
    for sides in edges.values():
        if len(sides) != 2:
            continue
        halves = []
        for _, a, b in sides:          # the edge's midpoint in each side's chart
            halves.append(0.5 * (values[st_index[a]] + values[st_index[b]]))
        (_, a0, b0), (_, a1, b1) = sides
        if np.allclose(values[st_index[a0]], values[st_index[b1]]) and \
                np.allclose(values[st_index[b0]], values[st_index[a1]]):
            continue                                          # not a seam
        uv_a.append(halves[0])
        uv_b.append(halves[1])
    assert len(uv_a) > 20
    image = read_image(cage_built / "textures" / f"lizard_{look}_basecolor.png")
    worst = np.abs(sample(image, np.array(uv_a)) - sample(image, np.array(uv_b))).max(axis=1)
    assert np.median(worst) < 0.02, np.median(worst)
    assert np.mean(worst < 0.1) > 0.87, np.mean(worst < 0.1)    # as for LOD 0's seams
    other = np.roll(np.array(uv_b), len(uv_b) // 2, axis=0)
    unrelated = np.abs(sample(image, np.array(uv_a)) - sample(image, other)).max(axis=1)
    assert np.mean(unrelated) > 2.0 * np.mean(worst)


@pytest.mark.parametrize("look", ["tiger", "giraffe"])
def test_lods_read_the_same_coat_as_lod0_where_they_lie(built, look):
    """LODs 1.. had no st and fell back to displayColor. Now each carries LOD 0's atlas: at
    each LOD corner its uv reads (nearly) the colour LOD 0 shows at the nearest point of
    its surface, and every look variant binds every LOD."""
    from scipy.spatial import cKDTree

    from bestiary.geometry.surface.polygon_uv import barycentric

    stage, mesh = body(built[1])
    lod = UsdGeom.Mesh(stage.GetPrimAtPath("/lizard/Body_lod1"))
    st = UsdGeom.PrimvarsAPI(lod).GetPrimvar("st")
    assert st.GetInterpolation() == UsdGeom.Tokens.faceVarying and st.IsIndexed()
    lod_uv = np.array(st.Get())[np.array(st.GetIndices())]                     # (3t, 2)
    lod_points = np.array(lod.GetPointsAttr().Get())[
        np.array(lod.GetFaceVertexIndicesAttr().Get())]                        # (3t, 3)
    assert lod_uv.min() >= 0.0 and lod_uv.max() <= 1.0
    corners, _, _ = uv_corners(mesh)
    points0 = np.array(mesh.GetPointsAttr().Get())
    tris0 = np.array(mesh.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3)
    # LOD 0's uv at the nearest point of its surface to each LOD corner (inside charts)
    _, near = cKDTree(points0[tris0].mean(axis=1)).query(lod_points, k=8)
    weights = barycentric(points0[tris0[near]], lod_points[:, None, :])      # (3t, 8, 3)
    inside = np.all(weights > -1e-3, axis=2)
    take = inside.any(axis=1)
    pick = np.argmax(inside, axis=1)[take]
    rows = np.flatnonzero(take)
    uv0 = np.einsum("pk,pkj->pj", weights[rows, pick], corners[near[rows, pick]])
    assert take.mean() > 0.8
    image = read_image(built[1] / "textures" / f"lizard_{look}_basecolor.png")
    worst = np.abs(sample(image, lod_uv[rows]) - sample(image, uv0)).max(axis=1)
    assert np.median(worst) < 0.03, np.median(worst)
    assert np.mean(worst < 0.1) > 0.85, np.mean(worst < 0.1)
    unrelated = np.abs(sample(image, lod_uv[rows]) - sample(image, np.roll(uv0, 97, axis=0)))
    assert np.mean(unrelated.max(axis=1)) > 3.0 * np.mean(worst)
    root = stage.GetDefaultPrim()
    for name in ("tiger", "giraffe"):
        root.GetVariantSets().GetVariantSet("look").SetVariantSelection(name)
        material, _ = UsdShade.MaterialBindingAPI(lod.GetPrim()).ComputeBoundMaterial()
        assert material.GetPrim().GetName() == name.capitalize()


def baked_base_colour(folder, look):
    """LOD 0's uv corners, face-varying indices and values (uv_corners) and the look's base
    colour map (res, res, 3)."""
    _, mesh = body(folder)
    corners, indices, values = uv_corners(mesh)
    image = read_image(folder / "textures" / f"lizard_{look}_basecolor.png")[..., :3]
    return corners, indices, values, image


def _hsv_shares(folder, look):
    """Shares of LOD 0's covered texels by colour class, and the median saturation and
    value, of a look's base colour map."""
    import colorsys

    corners, _, _, image = baked_base_colour(folder, look)
    pixels = image[rasterize(corners, RES).covered][::5]
    h, s, v = np.array([colorsys.rgb_to_hsv(*p) for p in pixels]).T
    return {"dark": np.mean(v < 0.15), "pale": np.mean((s < 0.25) & (v > 0.7)),
            "orange": np.mean((h > 0.04) & (h < 0.10) & (s > 0.6) & (v > 0.6)),
            "golden": np.mean((h > 0.08) & (h < 0.13) & (s > 0.45) & (v > 0.6)),
            "chestnut": np.mean((h > 0.02) & (h < 0.09) & (s > 0.5) & (v > 0.25) & (v < 0.6)),
            "saturation": np.median(s), "value": np.median(v)}


# What each look must show (docs/surface.md): issue 21 found a mustard hippo and tiger, and
# every look in the seed's colours
RECOGNISABLE = {
    # (at RES, 256, every stroke is at the map's floor, and its edges' texel and a half of
    # softening, which keeps UV seams from showing, turns a texel of each into mid-tones:
    # 0.09 of the texels are black, against 0.11 with edges a third of a texel wide)
    "tiger": lambda c: c["orange"] > 0.25 and c["dark"] > 0.075 and c["pale"] > 0.1,
    "zebra": lambda c: c["dark"] > 0.3 and c["pale"] > 0.3 and c["orange"] + c["golden"] == 0,
    "leopard": lambda c: c["golden"] > 0.35 and c["dark"] > 0.02 and c["orange"] < 0.1,
    "giraffe": lambda c: c["chestnut"] > 0.3 and c["pale"] > 0.25,
    "hippo": lambda c: c["saturation"] < 0.3 and c["value"] < 0.55
    and c["orange"] + c["golden"] == 0,
    # a plain brown coat: no black marks, no tiger orange, no leopard gold
    "fur": lambda c: c["dark"] < 0.05 and 0.3 < c["saturation"] < 0.75 and c["value"] < 0.7
    and c["orange"] + c["golden"] < 0.1,
}


@pytest.mark.parametrize("look", sorted(RECOGNISABLE))
def test_each_animal_look_is_in_its_animals_colours(built, look):
    shares = _hsv_shares(built[1], look)
    assert RECOGNISABLE[look](shares), shares


def test_a_genome_palette_colour_wins_over_the_animals_and_the_rest_are_drawn_in_range():
    import colorsys

    from bestiary.geometry.surface.patterns import ANIMAL_COLOURS, palette_for

    rng = np.random.default_rng(5)
    for look, ranges in ANIMAL_COLOURS.items():
        for _ in range(20):
            palette = palette_for(look, {"belly": (0.1, 0.2, 0.3)}, rng)
            assert palette["belly"] == (0.1, 0.2, 0.3)
            for key in ("base", "pattern"):
                h, s, v = colorsys.rgb_to_hsv(*palette[key])
                (h0, h1), (s0, s1), (v0, v1) = ranges[key]
                assert h0 - 1e-9 <= h <= h1 + 1e-9 or h0 - 1e-9 <= h + 1 <= h1 + 1e-9
                assert s0 - 1e-9 <= s <= s1 + 1e-9 and v0 - 1e-9 <= v <= v1 + 1e-9


# the 851st genome of `python -m bench.mesh`: two long necks, one pair of legs, a dog tail
# random plan r850 with one head (its two necks fan apart since the body plans spread fans)
LOOSE_ATLAS = {"format": "bodyplan", "name": "r850", "seed": 355119935, "heads": 1, "tails": 1,
               "leg_pairs": 1, "arm_pairs": 0, "neck_length": 12, "torso_length": 20,
               "tail_length": 6, "leg_type": "mammal", "tail_type": "dog", "scale": 1.351}


def test_an_atlas_below_the_utilisation_floor_is_unwrapped_again_in_smaller_charts():
    """issue 22: this sweep skin's 172 charts (long tubes unwrapped whole) cover 0.49 of the
    atlas, under bench/README's 0.65; unwrapped again at half the chart cost, 335 charts
    cover 0.77."""
    from bestiary.genome.formats import check_genome
    from bestiary.runner import run_artifacts

    genome = check_genome(LOOSE_ATLAS, "<test>")
    stages = ("genome", "skeleton", "mesh", "smooth", "uv")
    sweep = ['mesh.mesher="sweep"']
    once = run_artifacts(genome, stages, sweep + ["uv.min_utilization=0"])["uv"].stats
    assert once["utilization"] < 0.65
    again = run_artifacts(genome, stages, sweep)["uv"].stats
    assert again["utilization"] >= 0.65 and again["charts"] > once["charts"]


def test_fur_looks_have_a_soft_occlusion_map_in_their_creases(built):
    """issue 43: the fur looks read an occlusion map (darker in the folds where legs, necks
    and tails meet the body, and in the fur's creases) through UsdPreviewSurface's
    `occlusion`; a hide or a shell has none."""
    _, folder, _ = built
    stage, _ = body(folder)
    looks = stage.GetDefaultPrim().GetChild("Looks")
    for look, fur in (("Tiger", True), ("Giraffe", True), ("Hippo", False), ("Insect", False)):
        surface = UsdShade.Shader(looks.GetChild(look).GetChild("Surface"))
        occlusion = surface.GetInput("occlusion")
        assert bool(occlusion and occlusion.HasConnectedSource()) == fur, look
    occlusion = read_image(folder / "textures" / "lizard_tiger_occlusion.png")[..., 0]
    _, mesh = body(folder)
    corners, _, _ = uv_corners(mesh)
    covered = rasterize(corners, RES).covered
    assert occlusion[covered].min() < 0.75 and np.median(occlusion[covered]) > 0.9
