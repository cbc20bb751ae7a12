"""Plugin registries: encoders, rewards, policies, envs, experts (DESIGN.md, "Layout"), and
the registry of the pipeline's stages (``arp <command>``).

Built-in plugins live in the repository's ``plugins/`` folder, installed as the
``arp_lightning_plugins`` package; it and any third-party
package are found through the ``arp_lightning.plugins`` entry point group. Loading an
entry point imports its module, whose decorators fill the registries below.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import importlib.metadata as metadata
import inspect
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

ENTRY_POINT_GROUP = "arp_lightning.plugins"


class RegistryError(LookupError):
    """An unknown or doubly claimed plugin name."""


@dataclass(frozen=True)
class Entry:
    """A registered plugin; ``obj`` is None for a lazy entry whose ``module`` is not imported."""

    kind: str
    name: str
    obj: Any
    source: str
    description: str
    module: str = ""

    @property
    def where(self) -> str:
        return self.module if self.obj is None else _qualname(self.obj)


@functools.cache
def _distributions_by_package() -> Mapping[str, list[str]]:
    """Top-level package -> the installed distributions shipping it, read once per process
    (a scan of every installed distribution's file list, about 0.3 s here)."""
    return metadata.packages_distributions()


def _distribution_of(module_name: str) -> str:
    """The installed distribution that ships a module (falls back to its top package)."""
    top = module_name.split(".")[0]
    dists = _distributions_by_package().get(top)
    return dists[0] if dists else top


def _source_of(obj: Any) -> str:
    module = inspect.getmodule(obj)
    return _distribution_of(module.__name__ if module else getattr(obj, "__module__", "?"))


def _first_doc_line(obj: Any) -> str:
    doc = inspect.getdoc(obj) or ""
    return doc.strip().splitlines()[0] if doc.strip() else ""


class Registry:
    """Name -> plugin object, filled by decorator or call, read after plugin discovery."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._entries: dict[str, Entry] = {}

    def register(
        self,
        name: str | None = None,
        obj: Any = None,
        *,
        description: str | None = None,
        source: str | None = None,
    ) -> Any:
        """Register ``obj`` under ``name``; without ``obj`` returns a decorator."""
        if obj is None:
            return lambda target: self.register(
                name, target, description=description, source=source
            )
        key = name or getattr(obj, "__name__", None)
        if not key:
            raise RegistryError(f"a {self.kind} plugin needs a name")
        module = getattr(obj, "__module__", "")
        entry = Entry(
            self.kind,
            key,
            obj,
            source or _source_of(obj),
            description if description is not None else _first_doc_line(obj),
            module,
        )
        other = self._entries.get(key)
        if other is not None and other.obj is obj:
            return obj
        if other is not None and not (other.obj is None and other.module == module):
            self._clash(other, entry)
        if other is not None and description is None:  # the announced description stays
            entry = dataclasses.replace(entry, description=other.description)
        self._entries[key] = entry
        return obj

    def register_lazy(self, name: str, module: str, description: str) -> None:
        """Announce ``name`` as registered by ``module``, imported on first look-up only.

        Heavy plugins (torch, open_clip) then cost nothing until a config names them.
        """
        entry = Entry(self.kind, name, None, _distribution_of(module), description, module)
        other = self._entries.get(name)
        if other is not None and other.module != module:
            self._clash(other, entry)
        self._entries.setdefault(name, entry)

    def _clash(self, first: Entry, second: Entry) -> None:
        raise RegistryError(
            f"{self.kind} '{first.name}' is claimed twice: by {first.source} ({first.where}) "
            f"and by {second.source} ({second.where})"
        )

    def get(self, name: str) -> Any:
        discover_plugins()
        entry = self._entries.get(name)
        if entry is None:
            known = ", ".join(sorted(self._entries)) or "none"
            raise RegistryError(f"unknown {self.kind} '{name}'; registered {self.kind}s: {known}")
        if entry.obj is None:
            importlib.import_module(entry.module)
            entry = self._entries[name]
            if entry.obj is None:
                raise RegistryError(
                    f"{self.kind} '{name}': {entry.module} was announced to register it, "
                    "but did not"
                )
        return entry.obj

    def build(self, spec: str | Mapping[str, Any], **overrides: Any) -> Any:
        """Instantiate from a name or a mapping ``{name: ..., <kwargs>}`` (the YAML form)."""
        if isinstance(spec, str):
            name, kwargs = spec, {}
        else:
            kwargs = dict(spec)
            if "name" not in kwargs:
                raise RegistryError(f"a {self.kind} spec needs a 'name' field, got {dict(spec)}")
            name = kwargs.pop("name")
        factory: Callable[..., Any] = self.get(name)
        return factory(**{**kwargs, **overrides})

    def names(self) -> list[str]:
        discover_plugins()
        return sorted(self._entries)

    def entries(self) -> list[Entry]:
        discover_plugins()
        return [self._entries[n] for n in sorted(self._entries)]

    def __contains__(self, name: str) -> bool:
        discover_plugins()
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())


def _qualname(obj: Any) -> str:
    return f"{getattr(obj, '__module__', '?')}.{getattr(obj, '__qualname__', repr(obj))}"


ENCODERS = Registry("encoder")
REWARDS = Registry("reward")
POLICIES = Registry("policy")
ENVS = Registry("env")
EXPERTS = Registry("expert")
REGISTRIES: dict[str, Registry] = {
    r.kind: r for r in (ENCODERS, REWARDS, POLICIES, ENVS, EXPERTS)
}

STAGES = Registry("stage")
# How every ``arp`` command reads its YAML: ``${...}`` interpolation, ``--config`` files composed.
PARSER_MODE = "omegaconf"

# Modules whose import registers stages with ``@stage``; a stage is shipped only once it works.
STAGE_MODULES: tuple[str, ...] = (
    "arp_lightning.stages.label", "arp_lightning.stages.collect",
    "arp_lightning.stages.evaluate", "arp_lightning.stages.report",
    "arp_lightning.experiments.runner", "arp_lightning.stages.reward_map",
    "arp_lightning.stages.train_expert",
)


def stage(name: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Register a function as ``arp <name>``: its typed signature is the command's config
    schema, its docstring's first line the help."""
    return STAGES.register(name)


def load_stages() -> None:
    """Import the stage modules, which fills :data:`STAGES`."""
    for module in STAGE_MODULES:
        importlib.import_module(module)


_discovered = False


def discover_plugins() -> None:
    """Import every module named in the ``arp_lightning.plugins`` entry point group once."""
    global _discovered
    if _discovered:
        return
    _discovered = True
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        try:
            ep.load()
        except RegistryError:
            raise
        except Exception as exc:
            dist = ep.dist.name if ep.dist else "?"
            raise RegistryError(
                f"plugin entry point '{ep.name} = {ep.value}' of {dist} failed to load: {exc}"
            ) from exc


def register_env(
    env_id: str,
    entry_point: str | Callable[..., Any],
    *,
    vector_entry_point: str | Callable[..., Any] | None = None,
    kwargs: Mapping[str, Any] | None = None,
    max_episode_steps: int | None = None,
    description: str = "",
) -> None:
    """Register an environment id with Gymnasium and in :data:`ENVS`.

    Registering the same id twice with the same entry point and kwargs is a no-op; a
    different one is a name clash and fails like any other registry.
    """
    import gymnasium

    kwargs = dict(kwargs or {})
    module = entry_point.split(":")[0] if isinstance(entry_point, str) else entry_point.__module__
    if env_id in ENVS._entries:
        old = ENVS._entries[env_id].obj
        if old.entry_point == entry_point and old.kwargs == kwargs:
            return
        raise RegistryError(
            f"env '{env_id}' is claimed twice: by {old.entry_point} and by {entry_point}"
        )
    gymnasium.register(
        env_id,
        entry_point=entry_point,
        vector_entry_point=vector_entry_point,
        kwargs=kwargs,
        max_episode_steps=max_episode_steps,
    )
    ENVS.register(
        env_id, gymnasium.spec(env_id), description=description, source=_distribution_of(module)
    )
