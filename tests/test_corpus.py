import re
from pathlib import Path

import numpy as np
import open_clip
import pytest
import yaml

import arp_lightning_plugins
from arp_lightning import assets, corpus
from arp_lightning.corpus import (
    captioned_scene,
    platformer,
    scene_group,
    scene_group_facts,
    tabletop,
    topdown,
)
from arp_lightning.corpus.captions import (
    GOAL_PHRASES,
    GOAL_PHRASES_BY_DOMAIN,
    TABLETOP_GOAL_PHRASES,
    caption,
    goal_phrase_probability,
    relation_to_agent,
)
from arp_lightning.corpus.scene import (
    Facts,
    SceneObject,
    object_colours,
    object_shapes,
    references,
)

PLUGINS = Path(arp_lightning_plugins.__file__).parent
SHIPPED_VARIANTS = sorted(PLUGINS.glob("envs/**/variants/*.yaml"))


def normalized(text: str) -> str:
    return re.sub(r"[^a-z ]", "", text.lower()).strip()


def test_groups_are_deterministic_per_seed_and_index():
    a, b = scene_group(0, 7), scene_group(0, 7)
    assert all(np.array_equal(x[0], y[0]) and x[1] == y[1] for x, y in zip(a, b, strict=True))
    assert not np.array_equal(scene_group(1, 7)[0][0], a[0][0])
    assert len(a) == corpus.GROUP_SIZE
    assert all(f.shape == (64, 64, 3) and f.dtype == np.uint8 for f, _ in a)
    frame, text = captioned_scene(0, 7)
    assert np.array_equal(frame, captioned_scene(0, 7)[0]) and text == captioned_scene(0, 7)[1]


def test_a_group_is_one_layout_with_the_agent_at_graded_distances():
    spreads = []
    for g in range(40):
        members = scene_group_facts(3, g, 4)
        facts = [f for _, f in members]
        kinds = {(f.domain, tuple((o.shape, o.colour) for o in f.objects), f.focus) for f in facts}
        assert len(kinds) == 1  # (a lifted object moves in the tabletop frame)
        steps = [f.steps[f.focus] for f in facts]
        spreads.append(max(steps) - min(steps))
        frames = [m[0] for m in members]
        assert not all(np.array_equal(frames[0], x) for x in frames[1:])
    assert np.mean(spreads) > 4


def test_every_domain_and_every_shape_and_colour_appear():
    assert {"cheese", "coin", "gem", "diagonal_line", "straight_line"} <= set(object_shapes())
    assert not {"mouse", "runner", "mouse_ears", "saw", "enemy"} & set(object_shapes())
    domains, kinds, table_kinds = set(), set(), set()
    for g in range(600):
        for _, f in scene_group_facts(4, g, 1):
            domains.add(f.domain)
            found = {(o.shape, o.colour) for o in f.objects}
            if f.domain == "tabletop":
                table_kinds |= found
            else:
                kinds |= found
    assert domains == {"top-down", "side-view", "tabletop"}
    assert {s for s, _ in table_kinds} == set(tabletop.SHAPES)
    assert {c for _, c in table_kinds} == set(tabletop.COLOURS) == set(assets.COLOURS)
    assert {s for s, _ in kinds} == set(object_shapes())
    assert {c for _, c in kinds} == set(object_colours()) == set(assets.COLOURS)
    assert ("gem", "blue") in kinds and ("straight_line", "red") in kinds


def test_hard_negatives_share_a_colour_or_a_shape():
    shared = 0
    for g in range(300):
        objs = scene_group_facts(5, g, 1)[0][1].objects
        shared += any(a.colour == b.colour or a.shape == b.shape
                      for i, a in enumerate(objs) for b in objs[i + 1:])
    assert shared > 50


def test_references_are_unambiguous():
    red_line = SceneObject("diagonal_line", "red", (0, 0))
    red_straight = SceneObject("straight_line", "red", (1, 1))
    gem = SceneObject("gem", "yellow", (2, 2))
    assert references((red_line, gem), red_line) == [
        "red diagonal line", "diagonal line", "line", "red line"]
    assert references((red_line, red_straight, gem), red_line) == [
        "red diagonal line", "diagonal line"]
    assert references((gem, SceneObject("gem", "blue", (3, 3))), gem) == ["yellow gem"]


def test_goal_phrases_become_rarer_with_distance():
    probabilities = [goal_phrase_probability(d) for d in range(1, 40)]
    assert probabilities == sorted(probabilities, reverse=True)
    assert goal_phrase_probability(-1) == 0.0 and goal_phrase_probability(0) == 0.0
    obj = SceneObject("key", "red", (0, 0))

    def goal_share(steps: int) -> float:
        facts = Facts("top-down", "mouse", (obj,), (steps,), ("above",), (True,), (), 0)
        rng = np.random.default_rng(0)
        templates = GOAL_PHRASES + GOAL_PHRASES_BY_DOMAIN["top-down"]
        goal_texts = {t.format(agent="mouse", ref=r) for t in templates
                      for r in references(facts.objects, obj)}
        return np.mean([relation_to_agent(facts, 0, rng) in goal_texts for _ in range(2000)])

    assert goal_share(1) > 0.6 and goal_share(12) < 0.4 and goal_share(30) < 0.1
    unreachable = Facts("top-down", "mouse", (obj,), (-1,), ("above",), (True,), (), 0)
    assert "cannot reach" in relation_to_agent(unreachable, 0, np.random.default_rng(0)) or \
        "walled off" in relation_to_agent(unreachable, 0, np.random.default_rng(0))


def test_captions_describe_the_visible_objects_and_the_agent():
    for g in range(60):
        for k, (_, f) in enumerate(scene_group_facts(6, g, 2)):
            text = caption(f, np.random.default_rng([6, g, k]))
            assert f.agent in text.split(". ")[0]
            for obj, shown in zip(f.objects, f.visible, strict=True):
                if shown:
                    assert any(r in text.split(". ")[0] for r in references(f.objects, obj))


@pytest.mark.slow
def test_no_caption_is_a_shipped_task_instruction():
    instructions = {normalized(yaml.safe_load(p.read_text())["instruction"])
                    for p in SHIPPED_VARIANTS}
    assert len(instructions) >= 5 and "the goal is to collect the coin" in instructions
    for g in range(3000):
        for _, text in scene_group(8, g):
            assert normalized(text) not in instructions
            for clause in text.split(". "):
                assert normalized(clause) not in instructions


def test_captions_fit_the_mini_clip_context():
    import arp_lightning_plugins.encoders.mini_clip  # noqa: F401 (registers the architecture)

    tokenizer = open_clip.get_tokenizer("MiniCLIP-v2")
    texts = [t for g in range(300) for _, t in scene_group(9, g)]
    # what the frame shows and the clause about the agent always fit; a long third clause
    # is cut off now and then (1.5% of captions), losing only its end
    heads = [". ".join(t.split(". ")[:2]) for t in texts]
    assert int((tokenizer(heads) > 0).sum(1).max()) < tokenizer.context_length
    assert float(((tokenizer(texts) > 0).sum(1) == tokenizer.context_length).float().mean()) < 0.03


def test_the_mouse_is_drawn_where_the_scene_puts_it():
    theme = assets.sample_theme(np.random.default_rng(0))
    layout = topdown.Layout(np.zeros((8, 8), bool), (SceneObject("cheese", "yellow", (0, 7)),),
                            theme)
    a, b = topdown.draw(layout, (7, 0), 64), topdown.draw(layout, (6, 0), 64)
    rows, cols = np.nonzero(np.abs(a.astype(int) - b).sum(-1))
    assert rows.min() >= 48 and cols.max() < 8  # only the two bottom-left tiles changed
    assert topdown.agent_pixel(layout, (7, 0), 64) == (60, 4)  # the centre of that tile


def test_the_runner_stays_in_the_middle_of_the_platformer_window():
    level = platformer.sample_layout(np.random.default_rng(1))
    col = next(c for c in range(2, level.cols - 2) if 0 < level.ground[c] < platformer.ROWS)
    frame = platformer.draw(level, (level.top(col), col), 64)
    green = (np.abs(frame.astype(int) - assets.COLOURS["green"]).sum(-1) < 30)
    rows, cols = np.nonzero(green)
    assert 24 <= rows.mean() <= 40 and 24 <= cols.mean() <= 40


def test_the_corpus_never_draws_task_levels():
    import inspect

    for module in (corpus, topdown, platformer, tabletop):
        source = inspect.getsource(module)
        assert "plugins" not in source and "generate_level" not in source


@pytest.mark.parametrize("seed", [0, 11])
def test_many_groups_build_without_error(seed):
    for g in range(400):
        assert len(scene_group(seed, g)) == corpus.GROUP_SIZE


def tabletop_group(seed: int = 0, size: int = 4):
    """The first tabletop group of the corpus with ``seed``."""
    for g in range(100):
        members = scene_group_facts(seed, g, size)
        if members[0][1].domain == "tabletop":
            return g, members
    raise AssertionError("no tabletop group in 100")


def test_a_tabletop_group_shows_the_stages_of_picking_up_its_focus():
    for seed in range(6):
        g, members = tabletop_group(seed)
        facts = [f for _, f in members]
        moved = [i for i, o in enumerate(facts[0].objects) if o.cell != facts[3].objects[i].cell]
        assert moved == [facts[0].focus]  # only the lifted object is elsewhere in the frame
        assert [f.steps[f.focus] for f in facts] == [4, 3, 2, 1]  # away, above, held, lifted
        frames = [m[0] for m in members]
        assert all(not np.array_equal(frames[0], x) for x in frames[1:])


def test_the_tabletop_gripper_is_posed_where_the_scene_says():
    rng = np.random.default_rng(3)
    layout = tabletop.sample_layout(rng)
    world = tabletop._world()
    for gripper in tabletop.graded_positions(layout, 0, 4, rng):
        tabletop.draw(layout, gripper, 64)
        assert np.linalg.norm(world.grasp_point() - gripper.position) < 0.01
    lifted = tabletop.graded_positions(layout, 0, 4, rng)[3]
    centres = world.object_centres(layout, lifted)
    assert lifted.carried == 0 and centres[0] == lifted.position  # the object rides along
    assert centres[0][2] > tabletop.HEIGHT[layout.objects[0].shape] / 2 + 0.07


def test_the_tabletop_agent_pixel_is_where_the_gripper_is_drawn():
    layout = tabletop.Layout((SceneObject("cup", "red", (0, 0)),), ((0.5, 0.0),),
                             tabletop.Camera((0.45, 0.0, 0.12), 1.0, 90.0, -45.0, 50.0),
                             (0.55, 0.4, 0.27), (0.6, 0.6, 0.7), None)
    high = tabletop.Gripper("away", (0.5, 0.0, 0.35), tabletop.FINGER_OPEN, None)
    low = tabletop.Gripper("above", (0.5, 0.0, 0.15), tabletop.FINGER_OPEN, None)
    rows, cols = np.nonzero(np.abs(tabletop.draw(layout, high, 64).astype(int)
                                   - tabletop.draw(layout, low, 64)).sum(-1) > 30)
    (r_high, c_high), (r_low, _) = (tabletop.agent_pixel(layout, x, 64) for x in (high, low))
    assert r_high < r_low  # higher up the table, higher up the frame
    assert rows.min() - 3 <= r_high and r_low <= rows.max() + 3 and abs(c_high - 32) <= 2
    assert cols.min() <= c_high <= cols.max()


def test_tabletop_captions_say_pick_up_more_often_at_later_stages():
    share = {}
    for steps in (1, 2, 3, 4):
        obj = SceneObject("cup", "red", (40, 30))
        facts = Facts("tabletop", "gripper", (obj,), (steps,), ("below",), (True,), (), 0)
        rng = np.random.default_rng(steps)
        goal = {t.format(agent="gripper", ref=r) for t in TABLETOP_GOAL_PHRASES
                for r in references(facts.objects, obj)}
        share[steps] = np.mean([relation_to_agent(facts, 0, rng) in goal for _ in range(2000)])
    assert share[1] > 0.7 > share[2] > 0.3 > share[3] > 0.05 > share[4]
    _, members = tabletop_group(1)
    texts = [caption(f, np.random.default_rng(k)) for k, (_, f) in enumerate(members)]
    assert all(t.split(". ")[0].endswith(("gripper", "table")) or "table" in t.split(". ")[0]
               for t in texts)


def named_patch(regions, grid: int, name: str) -> list[int]:
    labels = regions.patch_labels(grid)
    return [p for p, i in enumerate(labels) if i >= 0 and regions.names[i] == name]


def test_top_down_regions_name_each_patch_after_what_it_shows():
    theme = assets.sample_theme(np.random.default_rng(0))
    walls = np.zeros((8, 8), bool)
    walls[3, :] = True
    layout = topdown.Layout(walls, (SceneObject("cheese", "yellow", (0, 7)),), theme)
    regions = topdown.regions(layout, (7, 0), 64)
    assert named_patch(regions, 8, "a yellow cheese") == [7]  # tile (0, 7): patch (0, 7)
    assert named_patch(regions, 8, "a mouse") == [56]
    assert named_patch(regions, 8, "a wall") == list(range(24, 32))
    labels = regions.patch_labels(8)
    assert all(regions.names[labels[p]] == "a floor" for p in (0, 40, 63))
    assert not any(regions.things[labels[p]] for p in (0, 24, 63))
    with pytest.raises(ValueError, match="does not split into 7x7 patches"):
        regions.patch_labels(7)


def test_a_thing_names_the_patch_of_its_centre_and_those_it_mostly_covers():
    from arp_lightning.corpus.scene import IGNORE, RegionPainter

    paint = RegionPainter((16, 16))
    paint.paint(np.ones((16, 16), bool), "a floor", False)
    paint.paint(np.ones((3, 3), bool), "a small key", True, 6, 6)  # centre (7, 7): patch 0
    paint.paint(np.ones((8, 12), bool), "a big gem", True, 8, 4)  # covers patches 2, 3
    regions = paint.regions()
    labels = [regions.names[i] for i in regions.patch_labels(2)]
    assert labels == ["a small key", "a floor", "a big gem", "a big gem"]
    paint.ids[:8] = IGNORE
    assert paint.regions().patch_labels(2)[:2] == [-1, -1]  # nothing to learn there


def test_the_runner_region_is_in_the_middle_of_the_platformer_window():
    level = platformer.sample_layout(np.random.default_rng(1))
    col = next(c for c in range(2, level.cols - 2) if 0 < level.ground[c] < platformer.ROWS)
    runner = (level.top(col), col)
    regions = platformer.regions(level, runner, 64)
    rows, cols = np.nonzero(regions.ids == regions.names.index("a runner"))
    assert 26 <= rows.mean() <= 38 and 26 <= cols.mean() <= 38
    assert platformer.agent_pixel(level, runner, 64) == (32, 32)
    assert "the ground" in regions.names and "the sky" in regions.names


def test_tabletop_regions_are_pybullets_segmentation_of_the_same_render():
    layout = tabletop.Layout((SceneObject("cup", "red", (0, 0)),), ((0.5, 0.0),),
                             tabletop.Camera((0.45, 0.0, 0.12), 1.0, 90.0, -45.0, 50.0),
                             (0.55, 0.4, 0.27), (0.6, 0.6, 0.7), (0.6, "blue"))
    gripper = tabletop.Gripper("away", (0.5, 0.2, 0.35), tabletop.FINGER_OPEN, None)
    frame = tabletop.draw(layout, gripper, 64)
    regions = tabletop.regions(layout, gripper, 64)
    cup = regions.ids == regions.names.index("a red cup")
    red = np.abs(frame.astype(int) - assets.COLOURS["red"]).sum(-1) < 90
    assert cup.sum() > 10 and (red & cup).sum() > 0.5 * cup.sum()
    assert {"a robot arm", "a table", "a blue line", "a red cup"} <= set(regions.names)
    assert regions.things[regions.names.index("a robot arm")]
    assert not regions.things[regions.names.index("a table")]


def test_every_region_name_is_a_grounding_text_and_no_instruction():
    names = set()
    for g in range(60):
        for _, f in scene_group_facts(12, g, 2):
            names |= set(f.regions.names)
            assert all(i < len(f.regions.names) for i in f.regions.patch_labels(8))
    assert names <= set(corpus.REGION_TEXTS)
    assert {"a mouse", "a runner", "a robot arm", "a wall"} <= names
    instructions = {normalized(yaml.safe_load(p.read_text()).get("instruction", ""))
                    for p in SHIPPED_VARIANTS}
    assert not {normalized(t) for t in corpus.REGION_TEXTS} & instructions
