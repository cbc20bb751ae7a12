"""The labels of an experiment (paper, section 3.1 and 3.3): the ways rewards and returns are
computed on its datasets, and the feature caches the base label writes for the policies.

A label is made with the frozen encoder (``arp``, the base label, always made) or with
CLIP-Adapters fine-tuned by the task's fine-tuning config (``arp_plus``), with ``arp label``
options of its own (another reward, another instruction).
"""

from __future__ import annotations

from typing import Any

from arp_lightning.errors import ConfigError
from arp_lightning.experiments.spec import BASE_LABEL, Label, Method, Task

DEFAULT_LABELS: dict[str, dict[str, Any]] = {BASE_LABEL: {}, "arp_plus": {"finetune": {}}}
# What a policy's frozen-encoder inputs are (its ``encoder_output``) -> the ``arp label``
# option that caches them under the name the DataModule's ``features`` gives.
LABEL_CACHES = {"embedding": "features", "patches": "patch_tokens"}


def parse_labels(labels: dict[str, dict[str, Any]] | None, methods: list[Method],
                 tasks: list[Task]) -> list[Label]:
    """The labels the methods train on (and the base label), checked against ``arp label``."""
    from arp_lightning.experiments.steps import flat_options
    from arp_lightning.stages.label import label as label_stage

    allowed = tuple(p for p in flat_options(label_stage)
                    if p not in ("stores", "name", "encoder", "report_dir", *LABEL_CACHES.values()))
    specs = {**DEFAULT_LABELS, **(labels or {})}
    if "finetune" in (specs[BASE_LABEL] or {}):
        raise ConfigError(f"labels.{BASE_LABEL}: the base label uses the frozen encoder (it "
                          "writes the policy's feature caches); name a fine-tuned label otherwise")
    wanted = [BASE_LABEL] + [m.label for m in methods if m.label != BASE_LABEL]
    out = []
    for name in dict.fromkeys(wanted):
        users = [m.name for m in methods if m.label == name]
        if name not in specs:
            raise ConfigError(f"methods.{users[0]}: trains on label '{name}', which `labels` "
                              f"does not define (defined: {', '.join(specs)})")
        spec = dict(specs[name] or {})
        finetune = spec.pop("finetune", None)
        for key in spec:
            if key not in allowed:
                raise ConfigError(f"labels.{name}: unknown field '{key}'; expected finetune or "
                                  f"an `arp label` option ({', '.join(allowed)})")
        if finetune is not None:
            for task in tasks:
                if task.finetune is None:
                    raise ConfigError(f"methods.{users[0]}: trains on label '{name}', made by "
                                      f"fine-tuning, but tasks.{task.name} has no `finetune` "
                                      "config")
        out.append(Label(name, None if finetune is None else dict(finetune), spec))
    return out


def label_caches(methods: list[Method]) -> dict[str, Any]:
    """The ``arp label`` cache options (``features: mini_clip``, ``patch_tokens: ...``) that
    the methods' DataModules read (``data.init_args.features``), each written by the option
    for what the method's policy reads (its ``encoder_output``), and with a DataModule's
    ``augment`` its ``augment_patch_tokens``; the base label writes them."""
    from arp_lightning.registry import POLICIES

    caches: dict[str, Any] = {}
    for method in methods:
        name = method.data.get("features")
        if name is None:
            continue
        spec = method.model.get("obs_encoder") or {}
        policy = POLICIES.get(spec if isinstance(spec, str) else spec.get("name"))
        output = getattr(policy, "encoder_output", "embedding")
        if output not in LABEL_CACHES:
            raise ConfigError(f"methods.{method.name}: its policy reads '{output}' encoder "
                              f"outputs, which `arp label` does not cache (it caches "
                              f"{', '.join(LABEL_CACHES)})")
        option = LABEL_CACHES[output]
        if caches.setdefault(option, name) != name:
            raise ConfigError(f"methods.{method.name}: data.init_args.features is '{name}' but "
                              f"another method reads '{caches[option]}' from the same kind of "
                              "cache; the methods of one experiment share one")
        augment = method.data.get("augment")
        if augment:  # the paper's CoinRun augmentation, as copies of the cached patch tokens
            if option != "patch_tokens":
                raise ConfigError(f"methods.{method.name}: data.init_args.augment on cached "
                                  f"'{output}' features; `arp label` caches augmented copies "
                                  "of patch tokens only (set data.init_args.features to null "
                                  "to augment the frames)")
            if caches.setdefault("augment_patch_tokens", augment) != augment:
                raise ConfigError(f"methods.{method.name}: data.init_args.augment differs from "
                                  "another method's on the same cached patch tokens; the "
                                  "methods of one experiment share one augmentation")
    return caches
