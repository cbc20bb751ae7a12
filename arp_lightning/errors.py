"""One-line messages for the mistakes users make in commands, configs and checkpoints.

jsonargparse reports a bad option or value as a multi-line dump (the Union subtypes it
tried, the given ``Namespace``); :func:`describe_parser_error` reduces it to
``<key>: <what was expected>`` with a close-match suggestion for misspelled names.
``ARP_DEBUG=1`` makes the ``arp`` command show the full text instead
(:class:`ConfigError` keeps it as its cause).
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib
import inspect
import re
import typing
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from arp_lightning.configs import config_values

TYPE_NAMES = {"NoneType": "null", "str": "a string", "int": "an integer", "float": "a number",
              "bool": "true or false", "list": "a list", "dict": "a mapping"}


class ConfigError(ValueError):
    """A command line, config file or checkpoint that cannot be used; one line."""


class StoreError(ValueError):
    """A store or side file that cannot be read or written as asked; the message names the
    file."""


class StoreBusyError(StoreError):
    """Another process holds the store's lock in a conflicting mode."""


def one_line(text: str) -> str:
    """``text`` with every run of whitespace (newlines included) made one space."""
    return " ".join(str(text).split())


def did_you_mean(name: str, candidates: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` for the closest candidate, or ``""``."""
    close = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.6)
    return f"; did you mean '{close[0]}'?" if close else ""


def check_fields(given: dict[str, Any], allowed: Sequence[str], where: str) -> None:
    """A :class:`ConfigError` naming the first key of ``given`` that is not ``allowed``."""
    for key in given:
        if key not in allowed:
            raise ConfigError(f"{where}: unknown field '{key}'; expected one of "
                              f"{', '.join(allowed)}{did_you_mean(key, allowed)}")


def describe_parser_error(message: str, options: Sequence[str] = ()) -> str:
    """jsonargparse's error ``message`` as one line naming the key and what was expected.

    ``options`` are the command's option strings (``--trainer.max_epochs``, ...), for the
    suggestion on an unrecognized one.
    """
    keys = re.findall(r'Parser key "([^"]+)"', message)
    key = ".".join(keys)
    class_path = re.search(r"class_path '([^']+)'", message)
    if m := re.search(r"unrecognized arguments: (\S+)", message):
        option = m.group(1).split("=")[0]
        if key and class_path:  # a nested init argument (a field of a group)
            return _unknown_option(key, option.lstrip("-"), class_path.group(1))
        return f"unknown option {option}{did_you_mean(option, options)}"
    if m := re.search(r"does not accept option '([^']+)'", message):
        names = [o.lstrip("-") for o in options]
        return f"unknown key '{m.group(1)}'{did_you_mean(m.group(1), names)}"
    if m := re.search(r"arguments are required: (.+)", message):
        return f"{m.group(1).strip()}: required (give it on the command line or in a config)"
    if m := re.search(r"File does not exist: '([^']+)'", message):
        return f"{key or 'config'}: file not found: {m.group(1)}"
    if m := re.search(r"(?:Option|Key) '([^']+)' is not (?:accepted|expected)", message):
        return _unknown_option(key, m.group(1), class_path.group(1) if class_path else None)
    if class_path and (m := re.search(r"(No module named [^\n]+|has no attribute '[^']+')",
                                      message)):
        return f"{key}: cannot import class_path '{class_path.group(1)}' ({m.group(1)})"
    if "Union subtypes" in message and (problem := _union_problem(message)):
        return f"{key or _given_class(message)}: {problem}"
    expected = re.findall(r"Expected a <class '(\w+)'>", message)
    if expected:
        given = re.search(r"(?:Got value|Given value): (.*)", message)
        names = " or ".join(dict.fromkeys(TYPE_NAMES.get(t, t) for t in expected))
        got = f", got {one_line(given.group(1))!r}" if given else ""
        return f"{key}: expected {names}{got}"
    return f"{key}: {one_line(message.split(':', 1)[-1])}" if key else one_line(message)


def _union_problem(message: str) -> str | None:
    """The one error of a Union dump that is not a type mismatch (the real problem)."""
    block = message.split("Errors:", 1)[-1].split("Given value type:", 1)[0]
    entries = [one_line(e) for e in re.split(r"\n\s*- ", block)[1:]]
    real = [e for e in entries if not e.startswith("Expected a <class")]
    return real[0] if real else None


def _given_class(message: str) -> str:
    m = re.search(r"class_path='([^']+)'", message)
    return m.group(1).rsplit(".", 1)[-1] if m else "config"


def _unknown_option(key: str, name: str, class_path: str | None) -> str:
    """``<key>.init_args.<name>: unknown option of <Class>; did you mean ...?``"""
    params = _init_parameters(class_path) if class_path else []
    cls = class_path.rsplit(".", 1)[-1] if class_path else None
    suggestion = (_group_field(name, class_path) if "." in name
                  else did_you_mean(name, params) or _group_field(name, class_path))
    if cls is None:
        return f"{key + '.' if key else ''}{name}: unknown option{suggestion}"
    if params and dataclasses.is_dataclass(_import(class_path)):
        return f"{key}: unknown field '{name}' of {cls}{suggestion}"
    return f"{key}.init_args.{name}: unknown option of {cls}{suggestion}"


def _import(class_path: str) -> Any:
    module, _, name = class_path.rpartition(".")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError):
        return None


def _init_parameters(class_path: str) -> list[str]:
    """The keyword parameters of a class's constructor (its MRO's, past ``**kwargs``)."""
    cls = _import(class_path)
    names: list[str] = []
    for klass in inspect.getmro(cls) if inspect.isclass(cls) else []:
        if "__init__" not in vars(klass):
            continue
        try:
            params = inspect.signature(vars(klass)["__init__"]).parameters.values()
        except (TypeError, ValueError):
            break
        names += [p.name for p in params if p.name != "self" and p.kind in (
            p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
        if not any(p.kind == p.VAR_KEYWORD for p in params):
            break
    return list(dict.fromkeys(names))


def _group_field(name: str, class_path: str | None) -> str:
    """``"; did you mean 'group.field'?"`` for the field closest to ``name``'s last part
    among the fields of the constructor's dataclass-typed parameters (its groups), or ``""``."""
    cls = _import(class_path) if class_path else None
    try:
        hints = typing.get_type_hints(cls.__init__) if inspect.isclass(cls) else {}
    except (NameError, TypeError):
        return ""
    fields = {field.name: f"{group}.{field.name}" for group, hint in hints.items()
              if dataclasses.is_dataclass(hint) for field in dataclasses.fields(hint)}
    close = difflib.get_close_matches(name.rsplit(".", 1)[-1], list(fields), n=1, cutoff=0.6)
    return f"; did you mean '{fields[close[0]]}'?" if close else ""


def describe_yaml_error(path: Path, exc: Exception) -> str:
    """``<file>:<line>:<column>: invalid YAML: <problem>`` from a PyYAML error."""
    mark = getattr(exc, "problem_mark", None)
    where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark is not None else str(path)
    problem = getattr(exc, "problem", None) or str(exc)
    return f"{where}: invalid YAML: {one_line(problem)}"


def config_files(argv: Sequence[str]) -> list[Path]:
    """The existing files given as ``--config FILE`` / ``--config=FILE`` in ``argv``."""
    return [Path(value) for _, value in config_values(argv) if Path(value).is_file()]


def check_yaml_files(argv: Sequence[str]) -> None:
    """Raise :class:`ConfigError` naming the first unparsable YAML among the ``--config``
    files and the ``*.yaml`` files they refer to (relative to the referring file)."""
    import yaml

    seen: set[Path] = set()
    todo = config_files(argv)
    while todo:
        path = todo.pop(0).resolve()
        if path in seen:
            continue
        seen.add(path)
        try:
            content = yaml.safe_load(path.read_text())
        except yaml.YAMLError as exc:
            raise ConfigError(describe_yaml_error(path, exc)) from exc
        todo += [p for p in _referenced_yaml(content, path.parent) if p.is_file()]


def _referenced_yaml(content: Any, folder: Path) -> list[Path]:
    """String values ending in .yaml / .yml anywhere in ``content``, as paths."""
    if isinstance(content, dict):
        return [p for v in content.values() for p in _referenced_yaml(v, folder)]
    if isinstance(content, list):
        return [p for v in content for p in _referenced_yaml(v, folder)]
    if isinstance(content, str) and content.endswith((".yaml", ".yml")):
        return [folder / content]
    return []


def read_checkpoint(path: str | Path, field: str) -> dict[str, Any]:
    """``torch.load`` a checkpoint (weights only, on CPU); a missing or unreadable file is a
    one-line :class:`ConfigError` naming ``field`` and the file."""
    import torch

    if not Path(path).is_file():
        raise ConfigError(f"{field}: checkpoint {path} not found")
    try:
        return torch.load(path, map_location="cpu", weights_only=True, mmap=True)
    except Exception as exc:
        reason = ("it holds objects a weights-only load refuses"
                  if "Weights only load failed" in str(exc) else "truncated or corrupt")
        raise ConfigError(f"{field}: {path} is not a readable checkpoint ({reason})") from exc


def check_checkpoint_field(spec: Any, field: str) -> None:
    """The ``checkpoint`` file of an encoder spec (mini-CLIP's), if it names one that
    exists, as a readable checkpoint, or one line naming ``<field>.checkpoint``; a missing
    one is left to the encoder, which says so."""
    path = spec.get("checkpoint") if isinstance(spec, dict) else None
    if path is not None and Path(path).is_file():
        read_checkpoint(path, f"{field}.checkpoint")
