"""The ``arp`` command: Lightning's ``fit | validate | test`` plus the pipeline stages.

``fit``, ``validate`` and ``test`` are LightningCLI subcommands parsed in omegaconf mode
(``${...}`` interpolation works, several ``--config`` files compose in order). The other
stages are plain functions registered with :func:`arp_lightning.registry.stage`; their typed
signature is their config schema, read from the same YAML files by jsonargparse. This module
is the top of the package: nothing imports it.
"""

from __future__ import annotations

import dataclasses
import sys
import typing
from collections.abc import Callable, Sequence
from typing import Any

from arp_lightning.configs import with_shipped_configs
from arp_lightning.logs import show_package_logs
from arp_lightning.registry import PARSER_MODE, REGISTRIES, STAGES, RegistryError, load_stages

LIGHTNING_SUBCOMMANDS = ("fit", "validate", "test")


def run_stage(name: str, args: Sequence[str]) -> Any:
    """Parse ``args`` (``--config`` files and ``--key value`` overrides) and call the stage."""
    from jsonargparse import ActionConfigFile, ArgumentError, ArgumentParser

    from arp_lightning.configs import resolve_config
    from arp_lightning.errors import ConfigError, check_yaml_files, describe_parser_error

    fn = STAGES.get(name)
    defaults = getattr(fn, "default_config", None)  # a config file its settings start from
    parser = ArgumentParser(
        prog=f"arp {name}", description=_doc(fn), parser_mode=PARSER_MODE, exit_on_error=False,
        default_config_files=[str(resolve_config(defaults))] if defaults else None,
    )
    parser.add_argument("--config", action=ActionConfigFile, help="YAML config file(s), in order")
    schema = _settings_class(fn)
    if schema is None:
        parser.add_function_arguments(fn, as_group=False)
    else:  # its fields are the YAML file's top-level keys
        parser.add_class_arguments(schema, nested_key=None, as_group=False)
    check_yaml_files(args)
    try:
        cfg = parser.parse_args(list(args))
    except ArgumentError as exc:
        options = [s for action in parser._actions for s in action.option_strings]
        raise ConfigError(describe_parser_error(str(exc), options)) from exc
    cfg.pop("config", None)
    init = {k: v for k, v in parser.instantiate_classes(cfg).items() if k != "config"}
    return fn(**init) if schema is None else fn(schema(**init))


def _settings_class(fn: Callable[..., Any]) -> type | None:
    """The dataclass of a stage that takes its settings as one (``arp experiment``), else None."""
    params = [hint for key, hint in typing.get_type_hints(fn).items() if key != "return"]
    return params[0] if len(params) == 1 and dataclasses.is_dataclass(params[0]) else None


def print_plugins(out=None) -> None:
    """Print every registry as a table: kind, name, source package, description."""
    out = out or sys.stdout
    rows = [("kind", "name", "source", "description")]
    for registry in REGISTRIES.values():
        rows += [(e.kind, e.name, e.source, e.description) for e in registry.entries()]
    widths = [max(len(r[i]) for r in rows) for i in range(3)]
    for i, row in enumerate(rows):
        print("  ".join(c.ljust(w) for c, w in zip(row[:3], widths, strict=True)), row[3],
              file=out)
        if i == 0:
            print("  ".join("-" * w for w in widths), "-" * 11, file=out)


def _doc(fn: Callable[..., Any]) -> str:
    return (fn.__doc__ or "").strip().splitlines()[0] if fn.__doc__ else ""


def usage() -> str:
    load_stages()
    lines = ["usage: arp <command> [--config FILE ...] [--key value ...]", "", "commands:"]
    lines += [f"  {c:<12} Lightning {c} (LightningCLI, omegaconf mode)" for c in
              LIGHTNING_SUBCOMMANDS]
    lines += [f"  {e.name:<12} {e.description}" for e in STAGES.entries()]
    lines.append(f"  {'plugins':<12} list the registered plugins of every kind")
    lines += ["", "`arp <command> --help` shows the command's options."]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """The ``arp`` console script: run the command, exit 0 (errors exit with their message)."""
    show_package_logs()
    run(sys.argv[1:] if argv is None else argv)
    return 0


def run(argv: Sequence[str]) -> Any:
    """Run one ``arp`` command; returns the LightningCLI object or the stage's result."""
    argv = list(argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(usage())
        return None
    command, rest = argv[0], with_shipped_configs(argv[1:])
    try:
        if command in LIGHTNING_SUBCOMMANDS:
            from arp_lightning.lightning_cli import ArpLightningCLI  # slow: imports Lightning

            return ArpLightningCLI([command, *rest])
        if command == "plugins":
            print_plugins()
            return None
        load_stages()
        if command not in STAGES:
            raise RegistryError(
                f"unknown command '{command}'; commands: "
                f"{', '.join([*LIGHTNING_SUBCOMMANDS, *STAGES.names(), 'plugins'])}"
            )
        return run_stage(command, rest)
    except (RegistryError, ValueError, FileNotFoundError) as exc:
        if _debug():
            raise
        from arp_lightning.errors import one_line

        sys.exit(f"arp {command}: error: {one_line(exc)}")


def _debug() -> bool:
    import os

    return os.environ.get("ARP_DEBUG", "") not in ("", "0")


if __name__ == "__main__":
    sys.exit(main())
