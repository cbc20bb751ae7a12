"""The experiment's jobs (`arp_lightning.experiments.steps`): the flat options an experiment
records, translated into the stages' grouped arguments, and results taken from what the
stages return."""

import pytest

from arp_lightning.evaluation.evaluate import RolloutSettings
from arp_lightning.experiments import steps
from arp_lightning.models.arp_dt import ARPDecisionTransformer
from arp_lightning.models.arp_rssm import ARPRSSM
from arp_lightning.stages.evaluate import evaluate, policy_class
from arp_lightning.stages.label import ReturnSettings, label
from arp_lightning.stages.label_caches import Caches
from arp_lightning.store import TrajectoryStore

ENCODER = {"name": "mini_clip", "checkpoint": None, "batch_size": 4}


def test_flat_options_gather_into_the_stage_groups():
    arguments = steps.stage_arguments(label, {"reward": {"name": "goal_image"}, "gamma": 0.5,
                                              "patch_tokens": "p", "batch_size": 8})
    assert arguments == {"reward": {"name": "goal_image"}, "batch_size": 8,
                         "returns": ReturnSettings(gamma=0.5),
                         "caches": Caches(patch_tokens="p")}
    arguments = steps.stage_arguments(evaluate, {"episodes": 3, "quantile": 0.5, "seed": 2,
                                                 "env_instruction": True})
    assert arguments == {"episodes": 3, "quantile": 0.5,
                         "rollout": RolloutSettings(seed=2, env_instruction=True)}
    options = steps.flat_options(label)
    assert {"gamma", "return_scale", "features", "augment_copies", "plot_episodes"} <= set(options)
    assert "returns" not in options and "caches" not in options


def test_collect_and_label_jobs_hold_what_the_stages_wrote(tmp_path):
    collected = steps.collect_split(str(tmp_path), "arp/MazeI-train-v0", "maze_bfs",
                                    {"frame_size": 32}, "train", {"episodes": 2, "seed": 0})
    store = TrajectoryStore(tmp_path / "train.h5")
    assert collected == {"outputs": [str(tmp_path / "train.h5")],
                         "instruction": store.instruction,
                         "provenance": store.provenance["fingerprint"]}
    store.close()
    labelled = steps.label_stores([str(tmp_path / "train.h5")], "arp", ENCODER,
                                  {"gamma": 0.9, "features": "clip"}, str(tmp_path / "report"))
    store = TrajectoryStore(tmp_path / "train.h5")
    assert labelled == {"outputs": [str(tmp_path / "train.h5")], "label": "arp",
                        "fingerprint": store.label_attrs("arp")["fingerprint"],
                        "instruction": store.instruction}
    assert store.label_attrs("arp")["gamma"] == 0.9 and store.read("features/clip").ndim == 2


def test_a_checkpoint_names_its_policy_class():
    assert policy_class({}, "a.ckpt") is ARPDecisionTransformer  # a fit outside `arp fit`
    assert policy_class({"_class_path": "arp_lightning.models.arp_rssm.ARPRSSM"},
                        "a.ckpt") is ARPRSSM
    with pytest.raises(ValueError, match="ckpt: a.ckpt holds a x.AdapterFinetuner, not a policy "
                                         r"\(one of ARPDecisionTransformer, ARPRSSM\)"):
        policy_class({"_class_path": "x.AdapterFinetuner"}, "a.ckpt")
