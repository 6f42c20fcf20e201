"""``ddgc-bench show``'s picture: see-through hands coloured by their collision label, and a
legend of every colour."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import ddgc_bench.scenes.preview as preview
from ddgc_bench.geometry.se3 import make_pose, rot_x
from ddgc_bench.scenes import SceneConfig, generate_scene, scene_png


@pytest.fixture(scope="module")
def scene_and_hand(small_set):
    s = generate_scene(small_set, 2, seed=21, config=SceneConfig(image_size=96))
    T = make_pose(rot_x(np.pi)[0], s.world_T_object[0, :3, 3] + [0.0, 0.0, 0.12])
    return s, T[None], np.array([[0.0, 0.5, 0.5, 0.5]])


def test_hands_are_see_through_with_an_outline_in_their_label_colour(scene_and_hand, monkeypatch):
    s, T, q = scene_and_hand
    free = preview.draw_grasps(s, T, q, np.array([1]))
    colliding = preview.draw_grasps(s, T, q, np.array([0]))
    monkeypatch.setattr(preview, "GRASP_ALPHA", 1.0)
    opaque = preview.draw_grasps(s, T, q, np.array([1]))
    hand = np.any(opaque != s.rgb, axis=-1)
    assert hand.sum() > 50
    # the scene shows through: closer to the bare RGB than an opaque hand, yet changed
    diff = lambda img: np.abs(img[hand].astype(int) - s.rgb[hand].astype(int)).mean()  # noqa: E731
    assert 0 < diff(free) < 0.7 * diff(opaque)
    assert (np.all(free == preview.GRASP_FREE, axis=-1) & hand).sum() > 10  # the outline
    assert (np.all(colliding == preview.GRASP_COLLIDING, axis=-1) & hand).sum() > 10


def test_legend_names_the_hand_mask_and_depth_colours():
    scene = SimpleNamespace(rgb=np.zeros((64, 64, 3), np.uint8), depth=np.ones((64, 64), np.float32),
                            masks=np.full((64, 64), -2), object_ids=["egad-gen:val:A0", "ycb:025_mug"])
    rows = preview.legend_rows(scene, np.array([1, 1, 0]))
    assert [title for title, _ in rows] == ["left, hands drawn:", "middle, masks:", "right, depth:"]
    assert [label for _, label in rows[0][1]] == ["collision-free (2)", "in collision (1)"]
    assert [label for _, label in rows[1][1]] == ["0: egad-gen:val:A0", "1: ycb:025_mug", "table"]
    plain = scene_png(scene)
    img = scene_png(scene, legend=True)
    assert img.shape[1] == plain.shape[1] and img.shape[0] > plain.shape[0] + 30
    assert np.array_equal(img[:64], plain)
    def swatch(strip, colour) -> bool:
        return np.all(strip == np.asarray(colour, np.uint8), axis=-1).sum() >= 50

    assert all(swatch(img[64:], c) for c in [*preview.MASK_COLOURS[:2], preview.TABLE_COLOUR])
    assert not swatch(img[64:], preview.GRASP_FREE)  # no grasps drawn, none in the legend
    strip = preview.legend_strip(scene, np.array([1, 0]), plain.shape[1])
    assert swatch(strip, preview.GRASP_FREE) and swatch(strip, preview.GRASP_COLLIDING)


def test_show_draws_two_grasps_by_default():
    from ddgc_bench.cli.data import show

    (opt,) = [p for p in show.params if p.name == "n_grasps"]
    assert opt.default == 2
