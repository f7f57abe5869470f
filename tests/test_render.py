"""`bestiary render`: pictures of assets and worlds through Mitsuba 3 (the render extra)."""

import re
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import DATA, EXAMPLES
from pxr import Usd

import bestiary
from bestiary.adapters.images import read_image, write_png
from bestiary.usd.posed import run_cycle_frames

LIGHT = ["mesh.triangle_budget=2000", "smooth.lod_budgets=[800]", "uv.resolution=256",
         "texture.resolution=256"]
SMALL = ["--size", "48", "--spp", "4"]
# composing world.usda in memory cannot resolve its relative references (usd/world.py)
pytestmark = pytest.mark.usd_diagnostics("*Could not open asset*")


@pytest.fixture(scope="module")
def lizard(tmp_path_factory):
    return bestiary.build(EXAMPLES / "lizard.toml", tmp_path_factory.mktemp("out"),
                          overrides=LIGHT, cache=False).asset


def mean_gap(a: Path, b: Path) -> float:
    return float(np.abs(read_image(a) - read_image(b)).mean())


def test_an_asset_renders_each_look_both_views_the_run_and_a_sheet(cli, lizard, tmp_path):
    result = cli("render", lizard, "-o", tmp_path, *SMALL, "--frames", "3")
    assert result.code == 0, result.err
    files = [Path(line) for line in result.out.splitlines()]
    assert [f.name for f in files] == [
        "lizard_hippo_three_quarter.png", "lizard_hippo_side.png",
        "lizard_tiger_three_quarter.png", "lizard_tiger_side.png", "lizard_head.png",
        "lizard_run_1.png", "lizard_run_2.png", "lizard_run_3.png", "lizard_sheet.png"]
    assert all(read_image(f).shape == (48, 48, 3) for f in files[:-1])
    # a progress line per picture, with its time and the ETA but for the last (issue 40);
    # the run's pictures are a third of its cycle apart
    cycle = run_cycle_frames(Usd.Stage.Open(str(lizard)))
    picks = [cycle[int(i)] for i in np.linspace(0, len(cycle) - 1, 3, endpoint=False)]
    lines = result.err.splitlines()
    assert lines[0] == "render lizard.usda: posing it, then 48x48 pictures at 4 spp"
    assert [re.sub(r" \d+\.\d s( \(ETA \d+:\d\d\))?$", "", line) for line in lines[1:]] == [
        f"[{k}/8] render {caption}" for k, caption in enumerate(
            ["lizard hippo three quarter", "lizard hippo side", "lizard tiger three quarter",
             "lizard tiger side", "lizard head",
             *(f"lizard run {k + 1}/3 (frame {frame:g})" for k, frame in enumerate(picks))],
            1)]
    assert all("(ETA " in line for line in lines[1:-1]) and "ETA" not in lines[-1]
    # eight pictures captioned four to a row: two rows of a 22-pixel caption over a picture
    assert read_image(files[-1]).shape == (2 * (22 + 48), 4 * 48, 3)
    # the coats differ, the views differ, and the legs move between frames of the run
    assert mean_gap(files[0], files[2]) > 0.003
    assert mean_gap(files[0], files[1]) > 0.02
    assert mean_gap(files[5], files[6]) > 0.002
    # the head fills its close view: it differs from the whole creature's 3/4 view
    assert mean_gap(files[0], files[4]) > 0.02
    # the creature stands out from sky and ground: the middle of the side view is not flat
    side = read_image(files[1])
    assert side[16:32, 8:40].std() > 0.03


def test_render_views_pick_each_looks_views_and_an_unknown_view_is_exit_2(cli, lizard,
                                                                         tmp_path):
    """--views above shows each look from above (where a coat's stripes meet along the
    back); a view it does not know is exit 2 with the views it does, nothing written."""
    result = cli("render", lizard, "-o", tmp_path / "r", *SMALL, "--frames", "0",
                 "--views", "above,side")
    assert result.code == 0, result.err
    names = [Path(line).name for line in result.out.splitlines()]
    assert names == ["lizard_hippo_above.png", "lizard_hippo_side.png",
                     "lizard_tiger_above.png", "lizard_tiger_side.png", "lizard_head.png",
                     "lizard_sheet.png"]
    r = tmp_path / "r"
    assert mean_gap(r / names[0], r / names[1]) > 0.02
    bad = cli("render", lizard, "-o", tmp_path / "bad", *SMALL, "--views", "above,top")
    assert bad.code == 2
    assert "top: not a view (views: three_quarter, side, above)" in bad.err
    assert not (tmp_path / "bad").exists()


def test_an_assets_graze_renders_across_the_clip_and_an_unknown_clip_is_exit_2(
        cli, lizard, tmp_path):
    result = cli("render", lizard, "-o", tmp_path / "graze", *SMALL, "--frames", "2",
                 "--animation", "graze", "--spp", "1")
    assert result.code == 0, result.err
    files = [Path(line) for line in result.out.splitlines()]
    assert [f.name for f in files][-3:] == ["lizard_graze_1.png", "lizard_graze_2.png",
                                            "lizard_sheet.png"]
    # the whole clip, not one run cycle: the second picture is half the clip on
    stage = Usd.Stage.Open(str(lizard))
    half = stage.GetStartTimeCode() + (stage.GetEndTimeCode() - stage.GetStartTimeCode()) // 2
    assert f"lizard graze 2/2 (frame {half:g})" in result.err
    # the head is down: the side view differs from the run's (first frame of each)
    run = cli("render", lizard, "-o", tmp_path / "run", *SMALL, "--frames", "0", "--spp", "1")
    assert mean_gap(files[1], Path(run.out.splitlines()[1])) > 0.005
    bad = cli("render", lizard, "-o", tmp_path / "bad", "--animation", "gallop")
    assert bad.code == 2 and not (tmp_path / "bad").exists()
    assert bad.err.strip().splitlines() == [
        f"{lizard}: </lizard>: no animation 'gallop' to render (its animation "
        "variants: graze, idle, run, walk)"]


def test_the_ground_texture_is_read_v_up_as_usd_writes_it(tmp_path):
    """st (0, 0) is the image's bottom-left in USD: a quad whose top edge has v = 1 shows
    the texture's top row at the top of the picture."""
    from bestiary.adapters.mitsuba import Camera, render
    from bestiary.usd.posed import Look, Surface

    texture = np.zeros((16, 16, 3))
    texture[:8, :, 0] = 1.0              # top half red
    texture[8:, :, 2] = 1.0              # bottom half blue
    write_png(tmp_path / "t.png", texture, colour_space="sRGB")
    quad = Surface("quad", np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float),
                   np.array([[0, 1, 2], [0, 2, 3]]),
                   np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float),
                   Look(colour_map=tmp_path / "t.png"))
    image = render([quad], Camera((0, 0, 5), (0, 0, 0)), size=(24, 24), spp=4)
    top, bottom = image[6, 12], image[18, 12]
    assert top[0] > 5 * top[2] and bottom[2] > 5 * bottom[0]


def test_a_world_renders_its_terrain_and_its_crowd(cli, tmp_path):
    world = bestiary.build_world(DATA / "configs" / "valid" / "world_tiny.toml",
                                 tmp_path / "out", overrides=LIGHT, cache=tmp_path / "cache")
    result = cli("render", world.stage, "-o", tmp_path / "pictures", "--size", "32",
                 "--spp", "2")
    assert result.code == 0, result.err
    names = [Path(line).name for line in result.out.splitlines()]
    assert names == ["world_establishing.png", "world_follow.png", "world_t1.png",
                     "world_t1_close.png", "world_t24.png", "world_t24_close.png",
                     "world_t48.png", "world_t48_close.png", "world_sheet.png"]
    # the crowd moves over the shot
    pictures = tmp_path / "pictures"
    assert mean_gap(pictures / "world_t1_close.png", pictures / "world_t48_close.png") > 0.002
    # the establishing camera sees its sky dome above the horizon, blue over the ground
    from bestiary.adapters.images import read_image

    wide = read_image(pictures / "world_establishing.png", stage="test")[..., :3]
    assert wide.shape[1] == 32 and wide.shape[0] == 18            # the camera's 16:9
    sky = wide[:3].reshape(-1, 3).mean(axis=0)
    assert sky[2] > sky[0] + 0.1 and sky.mean() > 0.4


def test_bad_input_is_exit_2_naming_the_file_and_writes_nothing(cli, tmp_path):
    text = tmp_path / "notes.usda"
    text.write_text("this is not USD\n")
    out = tmp_path / "pictures"
    for path in (tmp_path / "nowhere.usda", text):
        result = cli("render", path, "-o", out)
        assert result.code == 2
        assert len(result.err_lines) == 1 and result.err_lines[0].startswith(str(path))
    assert not out.exists()
    assert cli("render", text, "--size", "0").code == 2


def test_without_the_render_extra_the_command_says_what_to_install(cli, lizard, tmp_path,
                                                                   monkeypatch):
    monkeypatch.setitem(sys.modules, "mitsuba", None)      # import mitsuba fails
    result = cli("render", lizard, "-o", tmp_path, *SMALL)
    assert result.code == 2
    assert "pip install 'bestiary[render]'" in result.err


def test_the_thumbnail_stage_publishes_a_picture_where_asset_browsers_look(tmp_path):
    from bestiary.stages import BUILTIN_ORDER

    stages = list(BUILTIN_ORDER[:-1]) + ["thumbnail", "validate"]
    overrides = [*LIGHT, f"stages={stages}".replace("'", '"'), "thumbnail.spp=2"]
    built = bestiary.build(EXAMPLES / "lizard.toml", tmp_path / "a", overrides=overrides,
                           cache=tmp_path / "cache")
    thumb = built.folder / ".thumbs" / "256x256" / "lizard.usda.png"
    assert thumb in built.files                  # published with the asset, and listed
    assert read_image(thumb).shape == (256, 256, 3)
    assert read_image(thumb).std() > 0.05        # a creature on the ground, not a blank
    assert bestiary.validate(built.asset, strict=True).ok
    # the same genome and config give the same picture, rendered again or from the cache
    again = bestiary.build(EXAMPLES / "lizard.toml", tmp_path / "b", overrides=overrides,
                           cache=False)
    cached = bestiary.build(EXAMPLES / "lizard.toml", tmp_path / "c", overrides=overrides,
                            cache=tmp_path / "cache")
    assert {s.name: s.cached for s in cached.stages}["thumbnail"]
    for other in (again, cached):
        assert (other.folder / ".thumbs/256x256/lizard.usda.png").read_bytes() == \
            thumb.read_bytes()


def chromium() -> str | None:
    import shutil

    return shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(chromium() is None, reason="no chromium: `make browser` installs Debian's")
def test_the_gallery_loads_in_a_real_headless_browser(cli, lizard, tmp_path):
    """`bestiary gallery` over a build and a broken copy: every picture loads in Chromium,
    and each card shows its figures and findings."""
    import shutil
    import subprocess

    broken = tmp_path / "broken" / "creatures" / "lizard"
    shutil.copytree(lizard.parent.resolve(), broken)
    text = (broken / "lizard.usda").read_text().replace("    metersPerUnit = 1\n", "")
    (broken / "lizard.usda").write_text(text)
    result = cli("gallery", lizard, tmp_path / "broken", "-o", tmp_path / "gallery",
                 "--spp", "2", "--looks")
    assert result.code == 0, result.err
    index = Path(result.out.strip())
    assert index == tmp_path / "gallery" / "index.html"
    dom = subprocess.run([chromium(), "--headless", "--no-sandbox", "--disable-gpu",
                          "--virtual-time-budget=5000", "--dump-dom", index.as_uri()],
                         capture_output=True, text=True, timeout=120, check=True).stdout
    # each card's thumbnail and, with --looks, its two looks from above and from the side
    assert '<body data-images="10" data-loaded="10">' in dom
    assert dom.count('class="card creature wide"') == 2
    assert [c for c in re.findall(r"<figcaption>([^<]*)</figcaption>", dom)][:4] == [
        "hippo above", "hippo side", "tiger above", "tiger side"]
    assert "2 creatures, 0 worlds" in dom and "faces per LOD" in dom
    assert "0 findings" in dom                                  # the published lizard
    assert "STAGE.002" in dom and 'class="bad"' in dom          # the copy without units


def test_quiet_render_gallery_and_package_print_no_progress(cli, lizard, tmp_path):
    loud = cli("gallery", lizard, "-o", tmp_path / "g", "--spp", "1")
    assert loud.code == 0, loud.err
    assert [line.split(" ")[:4] for line in loud.err.splitlines()] == [
        ["[1/1]", "gallery", "creature", "lizard"]]
    packed = cli("package", lizard, "-o", tmp_path / "lizard.usdz")
    assert packed.code == 0, packed.err
    assert [line.split(" ")[:3] for line in packed.err.splitlines()] == [
        ["[1/3]", "package", "lizard.usda"], ["[2/3]", "package", "lizard.usdz"],
        ["[3/3]", "package", "lizard.usdz"]]
    for args in (["render", lizard, "-o", tmp_path / "r", "--size", "16", "--spp", "1",
                  "--frames", "0"], ["gallery", lizard, "-o", tmp_path / "g2", "--spp", "1"],
                 ["package", lizard, "-o", tmp_path / "quiet.usdz"]):
        quiet = cli("-q", *args)
        assert (quiet.code, quiet.err) == (0, ""), args


def test_the_gallery_finds_a_worlds_species_it_built_in_its_own_space(tmp_path):
    from bestiary.gallery import find_usd

    out = tmp_path / "out"
    for relative in ("creatures/lizard/lizard.usda", "world/world.usda",
                     "world/creatures/lizard/lizard.usda", "world/creatures/hydra/hydra.usda"):
        (out / relative).parent.mkdir(parents=True, exist_ok=True)
        (out / relative).write_text("#usda 1.0\n")
    assets, worlds = find_usd([out])
    assert assets == [out / "creatures/lizard/lizard.usda",
                      out / "world/creatures/hydra/hydra.usda"]     # one card per name
    assert worlds == [out / "world/world.usda"]


def test_a_legless_bodys_run_is_shot_from_the_three_quarter_view(lizard, tmp_path):
    """A blind review judged a serpent's run "dead straight" from its run frames, shot from
    the side, where a wave that runs sideways on the ground cannot show."""
    from bestiary.render import run_view_of

    snake = bestiary.build(DATA / "genomes" / "legless.toml", tmp_path, overrides=LIGHT,
                           cache=False).asset
    assert run_view_of(Usd.Stage.Open(str(snake))) == "three_quarter"
    assert run_view_of(Usd.Stage.Open(str(lizard))) == "side"
