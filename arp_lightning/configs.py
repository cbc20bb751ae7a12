"""Where a config file is found: as given, else the copy shipped inside the installed package.

The repository's ``configs/`` folder installs as package data, the data-only package
``arp_lightning_configs`` (setup.py), so the ``configs/...`` paths that a user types and
that shipped files name (``configs/tasks/maze_i/data.yaml`` inside configs/quickstart.yaml) work
from any folder, also where there is no checkout.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Iterator, Sequence
from pathlib import Path

SHIPPED_FOLDER = "configs"
SHIPPED_PACKAGE = "arp_lightning_configs"


def resolve_config(path: str | Path) -> Path:
    """The config file ``path``: the path as given where it exists (relative paths from the
    working directory), else the shipped copy of a ``configs/...`` path; a missing one is a
    one-line :class:`FileNotFoundError` naming it."""
    given = Path(path)
    if given.exists():
        return given
    shipped = shipped_copy(given)
    if shipped is None:
        raise FileNotFoundError(f"config file '{path}' not found (in {Path.cwd()} or among the "
                                f"configs shipped with arp-lightning)")
    return shipped


def config_values(argv: Sequence[str]) -> Iterator[tuple[int, str]]:
    """``(i, file)`` for each ``--config FILE`` / ``--config=FILE`` in ``argv``, ``i`` the
    index of the argument that holds the file."""
    for i, arg in enumerate(argv):
        if arg.startswith("--config="):
            yield i, arg.split("=", 1)[1]
        elif i > 0 and argv[i - 1] == "--config":
            yield i, arg


def with_shipped_configs(argv: Sequence[str]) -> list[str]:
    """``argv`` with each ``--config`` file that is not there but shipped read from the
    shipped copy; the others as given, for the parser to report."""
    out = list(argv)
    for i, value in config_values(argv):
        shipped = None if Path(value).exists() else shipped_copy(Path(value))
        if shipped is not None:
            out[i] = f"--config={shipped}" if out[i].startswith("--config=") else str(shipped)
    return out


def shipped_copy(path: Path) -> Path | None:
    """The installed package's file for ``configs/<rest>``; None for another path, or where
    the package ships no such file."""
    if path.is_absolute() or path.parts[:1] != (SHIPPED_FOLDER,):
        return None
    folder = shipped_folder()
    shipped = folder.joinpath(*path.parts[1:]) if folder is not None else None
    return shipped if shipped is not None and shipped.is_file() else None


def shipped_folder() -> Path | None:
    """The folder of the shipped configs (in an editable install, the checkout's
    ``configs/``); None where none is installed."""
    spec = importlib.util.find_spec(SHIPPED_PACKAGE)
    locations = spec.submodule_search_locations if spec is not None else None
    folders = [Path(p) for p in locations or () if Path(p).is_dir()]
    return folders[0] if folders else None
