import numpy as np
import open_clip

from arp_lightning.data import corpus
from arp_lightning.data.corpus import (
    Scene,
    SceneObject,
    caption,
    captioned_scene,
    object_colours,
    object_shapes,
    region,
    relation_to_mouse,
    sample_scene,
)
from plugins.envs import assets


def test_scenes_are_deterministic_per_seed_and_index():
    a, b = captioned_scene(0, 7), captioned_scene(0, 7)
    assert np.array_equal(a[0], b[0]) and a[1] == b[1]
    assert not np.array_equal(captioned_scene(1, 7)[0], a[0])
    assert a[0].shape == (64, 64, 3) and a[0].dtype == np.uint8


def test_every_shape_and_colour_of_the_asset_module_appears():
    assert {"cheese", "gem", "diagonal_line", "straight_line"} <= set(object_shapes())
    assert "mouse" not in object_shapes() and "mouse_ears" not in object_shapes()
    assert set(object_colours()) == set(assets.COLOURS)
    seen = set()
    for i in range(400):
        seen |= {(o.shape, o.colour) for o in sample_scene(np.random.default_rng([3, i])).objects}
    assert {s for s, _ in seen} == set(object_shapes())
    assert {c for _, c in seen} == set(object_colours())
    assert ("gem", "blue") in seen and ("straight_line", "red") in seen


def test_captions_name_the_objects_their_colours_and_the_mouse():
    for i in range(50):
        rng = np.random.default_rng([5, i])
        scene = sample_scene(rng)
        text = caption(scene, rng)
        for obj in scene.objects:
            assert f"{obj.colour} {corpus.noun(obj.shape)}" in text
        assert ("mouse" in text) == (scene.mouse is not None)


def test_coarse_relations_are_read_off_the_grid():
    gem = SceneObject("gem", "blue", (2, 3))
    assert relation_to_mouse(gem, (2, 2), 9) == ("next", "")
    assert relation_to_mouse(gem, (6, 3), 9) == ("direction", "above")
    assert relation_to_mouse(gem, (2, 0), 9) == ("direction", "to the right of")
    assert relation_to_mouse(SceneObject("key", "red", (0, 0)), (8, 8), 9) == ("far", "")
    assert region((0, 8), 9) == "top right corner"
    assert region((4, 4), 9) == "middle"
    assert region((8, 4), 9) == "bottom"


def test_the_mouse_is_drawn_where_the_scene_puts_it():
    theme = assets.sample_theme(np.random.default_rng(0))
    empty = Scene(8, np.zeros((8, 8), bool), (SceneObject("cheese", "yellow", (0, 7)),), None,
                  theme)
    with_mouse = Scene(8, empty.walls, empty.objects, (7, 0), theme)
    diff = np.abs(corpus.draw_scene(with_mouse).astype(int) - corpus.draw_scene(empty)).sum(-1)
    rows, cols = np.nonzero(diff)
    assert rows.min() >= 56 and cols.max() < 8  # only the bottom-left 8x8 tile changed


def test_captions_fit_the_mini_clip_context():
    tokenizer = open_clip.get_tokenizer("MiniCLIP-64")
    lengths = [(tokenizer([captioned_scene(9, i)[1]])[0] > 0).sum() for i in range(200)]
    assert max(lengths) <= tokenizer.context_length


def test_the_corpus_never_draws_task_levels():
    import inspect

    source = inspect.getsource(corpus)
    assert "plugins.envs.maze" not in source and "generate_level" not in source
