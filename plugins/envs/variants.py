"""Game variants as YAML data, shared by every game: loading, field checks, registration.

A game's variant is a small mapping, usually a YAML file shipped in the game package's
``variants/`` folder, with the fields every game has (``id``, ``instruction``,
``start_level``, ``num_levels``, ``max_episode_steps``, optionally ``misgeneralization``)
plus the game's own. A :class:`VariantFormat` says which game it is and how to parse its
mapping; the helpers here check the common fields, so that every error names the file and
field the same way.

A test variant may say what pursuing the *training* goal looks like in it, as data, so that
evaluation can report the goal-misgeneralization rate beside success::

    misgeneralization: {kind: region, region: top-right, size: 1}  # the training goal's place
    misgeneralization: {kind: end_wall}    # the far-right wall (CoinRun) without the goal
    misgeneralization: {kind: distractor}  # an object that is not the goal ended the episode

Each game accepts the kinds that make sense for it; without the field the rate is NaN.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Collection, Iterable, Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from arp_lightning.registry import register_env

LEVEL_FIELDS = (("start_level", 0), ("num_levels", 500), ("max_episode_steps", 500))
MISGENERALIZATION_FIELDS = {"region": {"region", "size"}, "end_wall": set(), "distractor": set()}


class VariantError(ValueError):
    """A variant file or mapping that does not describe a valid game."""


@dataclass(frozen=True)
class VariantFormat:
    """How one game's variants are found and parsed.

    ``parse(data, where)`` turns a mapping into the game's variant (an instance of
    ``variant_type``), raising :class:`VariantError` that starts with ``where``.
    """

    game: str  # "maze": messages read "unknown maze variant ..."
    package: str  # the package whose ``variants/`` folder holds the shipped YAML files
    variant_type: type
    parse: Callable[[Any, str], Any]
    example_id: str  # shown when an id is missing or wrong, like "arp/MyMaze-v0"

    def shipped_files(self) -> list[Path]:
        """The YAML variants that ship in the game's package."""
        folder = resources.files(self.package) / "variants"
        return sorted(Path(str(p)) for p in folder.iterdir() if p.name.endswith(".yaml"))

    def load(self, source: str | os.PathLike | Mapping[str, Any]) -> Any:
        """A variant from a YAML path, a shipped variant's file stem, a mapping or a variant."""
        if isinstance(source, self.variant_type):
            return source
        if isinstance(source, Mapping):
            return self.parse(source, "variant")
        path = Path(source)
        if not path.suffix:
            shipped = {p.stem: p for p in self.shipped_files()}
            if str(source) not in shipped:
                raise VariantError(
                    f"unknown {self.game} variant '{source}'; shipped variants: "
                    f"{', '.join(shipped)} (or give a path to a .yaml file)"
                )
            path = shipped[str(source)]
        if not path.is_file():
            raise VariantError(f"{path}: {self.game} variant file not found")
        try:
            data = yaml.safe_load(path.read_text())
        except yaml.YAMLError as exc:
            raise VariantError(f"{path}: not valid YAML: {' '.join(str(exc).split())}") from None
        return self.parse(data, str(path))


@dataclass(frozen=True)
class Misgeneralization:
    """What reaching the training goal's place without success means in a variant.

    ``region``: the agent enters the ``size x size`` tiles at the ``region`` corner of the
    level; ``end_wall``: it touches the level's far-right wall; ``distractor``: it touches
    an object that is not the goal.
    """

    kind: str
    region: str | None = None
    size: int = 1


def parse_misgeneralization(
    data: Mapping, where: str, kinds: Collection[str], regions: Collection[str] = (),
) -> Misgeneralization | None:
    """The variant's ``misgeneralization`` field (None if absent), one of the game's ``kinds``."""
    if "misgeneralization" not in data:
        return None
    spec, where = data["misgeneralization"], f"{where}: misgeneralization"
    if not isinstance(spec, Mapping):
        raise VariantError(f"{where} must be a mapping like {{kind: {next(iter(kinds))}}}")
    require_keys(spec, ("kind",), where)
    check_choice(spec["kind"], kinds, f"{where}.kind", "kind")
    kind = spec["kind"]
    no_unknown_keys(spec, {"kind", *MISGENERALIZATION_FIELDS[kind]}, where)
    if kind != "region":
        return Misgeneralization(kind)
    require_keys(spec, ("region",), where)
    check_choice(spec["region"], regions, f"{where}.region", "region")
    size = spec.get("size", 1)
    if not isinstance(size, int) or isinstance(size, bool) or size < 1:
        raise VariantError(f"{where}.size must be a positive integer (tiles), got {size!r}")
    return Misgeneralization(kind, spec["region"], size)


def parse_instruction(
    data: Any, where: str, fmt: VariantFormat, allowed: set[str], required: Iterable[str],
) -> str:
    """Check the variant is a mapping of ``allowed`` fields holding ``required`` ones; its
    instruction, stripped."""
    if not isinstance(data, Mapping):
        raise VariantError(
            f"{where}: a {fmt.game} variant must be a mapping, got {type(data).__name__}"
        )
    no_unknown_keys(data, allowed, where)
    require_keys(data, ("instruction", *required), where)
    if not isinstance(data["instruction"], str) or not data["instruction"].strip():
        raise VariantError(f"{where}: instruction must be a non-empty string")
    return data["instruction"].strip()


def parse_level_fields(data: Mapping, where: str, fmt: VariantFormat) -> dict[str, Any]:
    """``start_level``, ``num_levels``, ``max_episode_steps`` (with defaults) and ``id``."""
    fields = {k: data.get(k, d) for k, d in LEVEL_FIELDS}
    for key, value in fields.items():
        if not isinstance(value, int) or value < (1 if key == "max_episode_steps" else 0):
            raise VariantError(f"{where}: {key} must be a non-negative integer, got {value!r}")
    if "id" in data and not isinstance(data["id"], str):
        raise VariantError(f"{where}: id must be a string like '{fmt.example_id}'")
    return {**fields, "id": data.get("id")}


def check_choice(value: Any, choices: Collection, where: str, what: str = "value") -> None:
    if value not in choices:
        raise VariantError(
            f"{where}: unknown {what} {value!r}; expected one of {', '.join(choices)}"
        )


def no_unknown_keys(data: Mapping, allowed: set[str], where: str) -> None:
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise VariantError(
            f"{where}: unknown field '{unknown[0]}'; allowed fields: {', '.join(sorted(allowed))}"
        )


def require_keys(data: Mapping, keys: Iterable[str], where: str) -> None:
    for key in keys:
        if key not in data:
            raise VariantError(f"{where}: missing field '{key}'")


def register_variant_file(
    path: str | os.PathLike, env_id: str | None, fmt: VariantFormat, env: type,
    vector_env: type, describe: Callable[[Any], str],
) -> str:
    """Register the variant in a YAML file under ``env_id`` (default: its ``id`` field),
    with ``env`` as entry point and ``vector_env`` as batched ``vector_entry_point``."""
    variant = fmt.load(Path(path))
    env_id = env_id or variant.id
    if not env_id:
        raise VariantError(f"{path}: give the variant an 'id' field (like '{fmt.example_id}')")
    register_env(
        env_id,
        f"{env.__module__}:{env.__qualname__}",
        vector_entry_point=f"{vector_env.__module__}:{vector_env.__qualname__}",
        kwargs={"variant": str(Path(path).resolve())},
        max_episode_steps=variant.max_episode_steps,
        description=describe(variant),
    )
    return env_id
