"""Offscreen rendering: images from named cameras, presets, sizes, and the ``tlfd render`` command."""

import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

import sim  # noqa: F401
import mujoco

from execution.cli import main
from formats.errors import UserError
from sim.rendering import SceneRenderer, body_pixel_count, check_size, subtree_bodies
from sim.scenes import SCENES, load_scene


@pytest.fixture(scope="module")
def tea():
    return load_scene("tea")


def test_every_scene_camera_renders_rgb_depth_and_segmentation():
    for name, info in SCENES.items():
        scene = load_scene(name)
        with SceneRenderer(scene.model, 96, 72, "fast") as renderer:
            for camera in info.cameras:
                rgb = renderer.rgb(scene.data, camera)
                assert rgb.shape == (72, 96, 3) and rgb.dtype == np.uint8
                assert rgb.std() > 5, f"{name}/{camera} renders a flat image"
                depth = renderer.depth(scene.data, camera)
                assert depth.shape == (72, 96) and np.isfinite(depth).all()
                assert 0.01 < np.median(depth) < 20.0, "depth is in metres from the camera"
                seg = renderer.segmentation(scene.data, camera)
                assert seg.shape == (72, 96, 2)
                assert (seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM).mean() > 0.3


def test_full_preset_draws_shadows_and_reflections_that_fast_leaves_out(tea):
    images = {}
    for preset in ("fast", "full"):
        with SceneRenderer(tea.model, 128, 128, preset) as renderer:
            images[preset] = renderer.rgb(tea.data, "demo").astype(float)
            flags = renderer._renderer.scene.flags
            drawn = preset == "full"
            assert flags[mujoco.mjtRndFlag.mjRND_SHADOW] == drawn
            assert flags[mujoco.mjtRndFlag.mjRND_REFLECTION] == drawn
    assert np.abs(images["full"] - images["fast"]).mean() > 1.0, "the two looks differ visibly"
    assert tea.model.vis.quality.offsamples > 0, "the fast preset leaves the model's multisampling as it was"


def test_fast_preset_draws_curved_geoms_coarser_without_changing_what_a_camera_sees():
    """The fast look's 16x8 tessellation: the same picture to within a grey level on average, and
    the model's own quality settings untouched for any renderer made after it."""
    for name, info in SCENES.items():
        scene = load_scene(name)
        quality = scene.model.vis.quality
        before = (quality.numslices, quality.numstacks, quality.offsamples)
        mujoco.mj_forward(scene.model, scene.data)
        with SceneRenderer(scene.model, 112, 112, "fast") as renderer:
            coarse = renderer.rgb(scene.data, info.default_camera).astype(float)
        assert (quality.numslices, quality.numstacks, quality.offsamples) == before
        quality.offsamples = 0  # MuJoCo's own renderer with the model's tessellation, the fast flags
        fine_renderer = mujoco.Renderer(scene.model, 112, 112)
        quality.offsamples = before[2]
        fine_renderer.update_scene(scene.data, camera=info.default_camera)
        fine_renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        fine_renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        fine = fine_renderer.render().astype(float)
        fine_renderer.close()
        difference = np.abs(coarse - fine)
        assert 0 < difference.mean() < 2.0, f"{name}: the coarser tessellation is drawn and barely shows"
        assert (difference.max(axis=-1) > 8).mean() < 0.05


def test_largest_buffer_size_renders_and_one_pixel_more_is_refused(tea):
    width, height = tea.model.vis.global_.offwidth, tea.model.vis.global_.offheight
    check_size(tea.model, width, height)
    with pytest.raises(UserError, match="exceeds the scene's offscreen buffer"):
        SceneRenderer(tea.model, width + 1, height)


def test_body_pixel_count_covers_a_body_and_its_children(tea):
    with SceneRenderer(tea.model, 224, 224, "fast") as renderer:
        seg = renderer.segmentation(tea.data, "demo")
    world_pixels = body_pixel_count(tea.model, seg, 0)
    drawn = int(((seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM) & (seg[..., 0] >= 0)).sum())
    assert world_pixels == drawn, "the world body's subtree is everything drawn"
    assert len(subtree_bodies(tea.model, 0)) == tea.model.nbody


def test_render_command_writes_a_png(tmp_path):
    out = tmp_path / "still.png"
    assert main(["render", "tea", "--out", str(out), "--width", "80", "--height", "60", "--preset", "fast"]) == 0
    with Image.open(out) as image:
        assert image.format == "PNG" and image.size == (80, 60)
        assert np.asarray(image).std() > 5
    assert not list(tmp_path.glob(".*tmp")), "no temporary file is left behind"


def test_render_command_seed_changes_the_scene(tmp_path):
    paths = []
    for seed in ("1", "2"):
        paths.append(tmp_path / f"{seed}.png")
        main(["render", "tea", "--out", str(paths[-1]), "--width", "64", "--height", "64",
              "--preset", "fast", "--seed", seed])
    a, b = (np.asarray(Image.open(p), dtype=float) for p in paths)
    assert np.abs(a - b).mean() > 0.1


@pytest.mark.parametrize(
    "argv, message",
    [
        (["render", "tea", "--out", "x.png", "--camera", "nope"], "unknown camera 'nope'"),
        (["render", "greeting", "--out", "x.png", "--width", "5000"], "exceeds the scene's offscreen buffer"),
        (["render", "tea", "--out", "x.jpg"], "must name a .png file"),
    ],
)
def test_render_command_bad_arguments_give_one_line_errors(argv, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not list(tmp_path.iterdir()), "a failed render writes nothing"


def test_console_command_rejects_unknown_task_with_one_line(tmp_path):
    result = subprocess.run([sys.executable, "-m", "execution.cli", "render", "kitchen", "--out", "x.png"],
                            capture_output=True, text=True, cwd=tmp_path)
    assert result.returncode == 2
    assert "invalid choice: 'kitchen'" in result.stderr and result.stderr.count("\n") == 1
