"""The wheel installs whole: every package of the checkout, the built-ins as
``arp_lightning_plugins`` (beside any other ``plugins``), the configs as package data, and
the ``arp`` commands run from an empty folder of a fresh virtual environment."""

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SOURCES = ("setup.py", "setup.cfg", "pyproject.toml", "README.md", "arp_lightning", "plugins",
           "configs")
PIP = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel of the working tree, built from a copy: setuptools writes build/ and
    *.egg-info beside the sources."""
    source, wheels = tmp_path_factory.mktemp("source"), tmp_path_factory.mktemp("wheels")
    for name in SOURCES:
        if (REPO / name).is_dir():
            shutil.copytree(REPO / name, source / name,
                            ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(REPO / name, source / name)
    subprocess.run([*PIP, "wheel", "--no-deps", "--no-build-isolation", "-w", str(wheels),
                    str(source)], check=True, cwd=wheels, capture_output=True)
    return next(wheels.glob("arp_lightning-*.whl"))


def test_the_wheel_holds_every_package_and_the_shipped_configs(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    packages = [p.parent.relative_to(REPO) for root in ("arp_lightning", "plugins")
                for p in (REPO / root).rglob("__init__.py")]
    for package in packages:
        installed = Path("arp_lightning_plugins", *package.parts[1:]) \
            if package.parts[0] == "plugins" else package
        assert f"{installed.as_posix()}/__init__.py" in names, package
    configs = sorted((REPO / "configs").rglob("*.yaml"))
    assert len(configs) > 50
    for config in configs:
        assert f"arp_lightning_configs/{config.relative_to(REPO / 'configs').as_posix()}" in names
    assert "arp_lightning_plugins/encoders/weights/mini_clip_v4.safetensors" in names


@pytest.mark.slow
def test_the_wheel_coexists_with_another_distribution_named_plugins(wheel, tmp_path):
    target = tmp_path / "site"
    subprocess.run([*PIP, "install", "--no-deps", "--target", str(target), str(wheel)],
                   check=True, cwd=tmp_path)
    # another distribution that ships a top-level "plugins" package
    (target / "plugins").mkdir()
    (target / "plugins" / "__init__.py").write_text("OWNER = 'someone-else'\n")
    info = target / "someone_else-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: someone-else\nVersion: 1.0\n")
    (info / "top_level.txt").write_text("plugins\n")
    python = fresh_venv(tmp_path / "venv", [target, dependencies(tmp_path / "deps")])
    check = (
        "import plugins, arp_lightning, arp_lightning_plugins\n"
        "assert plugins.OWNER == 'someone-else'\n"
        f"assert arp_lightning.__file__.startswith({str(target)!r}), arp_lightning.__file__\n"
        f"assert arp_lightning_plugins.__file__.startswith({str(target)!r})\n"
        "from arp_lightning_plugins.encoders import mini_clip\n"
        "assert mini_clip.CONFIG_FILE.is_file()\n"
        "from arp_lightning.cli import main\n"
        "main(['plugins'])\n"
    )
    out = subprocess.run([str(python), "-c", check], capture_output=True, text=True,
                         cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    listed = {line.split()[1] for line in out.stdout.splitlines()[2:] if line.strip()}
    assert {"mini_clip", "maze_bfs", "arp/MazeI-train-v0", "arp/PickUpCup-test-v0"} <= listed


@pytest.mark.slow
def test_the_installed_commands_run_from_an_empty_folder(wheel, tmp_path):
    venv = tmp_path / "venv"
    python = fresh_venv(venv, [dependencies(tmp_path / "deps")])
    subprocess.run([*PIP, "--python", str(python), "install", "--no-deps", str(wheel)],
                   check=True, cwd=tmp_path)
    empty = tmp_path / "empty"
    empty.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}

    def arp(*args: str) -> str:
        out = subprocess.run([str(venv / "bin" / "arp"), *args], capture_output=True,
                             text=True, cwd=empty, env=env, timeout=300)
        assert out.returncode == 0, f"arp {' '.join(args)}: {out.stderr[-2000:]}"
        return out.stdout

    where = subprocess.run(
        [str(python), "-c", "import arp_lightning, arp_lightning_plugins\n"
         "from arp_lightning.configs import shipped_folder\n"
         "print(arp_lightning.__file__, arp_lightning_plugins.__file__, shipped_folder())"],
        capture_output=True, text=True, cwd=empty, env=env, check=True).stdout.split()
    assert all(Path(p).is_relative_to(venv) for p in where), where
    assert "mini_clip" in arp("plugins")
    assert "--tasks" in arp("experiment", "--help")
    assert "ARPDecisionTransformer" in arp("fit", "--config", "configs/tasks/maze_i/fit.yaml",
                                           "--config", "configs/methods/arp_dt.yaml",
                                           "--print_config")
    last = arp("quickstart", "--dry_run", "true").strip().splitlines()[-1]
    assert last.startswith("arp quickstart: dry run:") and "0 cached" in last, last
    assert not any(empty.iterdir()), "a dry run wrote files"


def fresh_venv(folder: Path, paths: list[Path]) -> Path:
    """A virtual environment that sees ``paths`` after its own site-packages; its python."""
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(folder)], check=True)
    python = folder / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import site; print(site.getsitepackages()[0])"],
                          check=True, capture_output=True, text=True).stdout.strip()
    Path(site, "deps.pth").write_text("".join(f"{p}\n" for p in paths))
    return python


def dependencies(folder: Path) -> Path:
    """This environment's installed packages (torch & co.) as links in ``folder``, without
    the checkout's editable install of arp-lightning, which would import the checkout."""
    folder.mkdir()
    for entry in Path(sysconfig.get_paths()["purelib"]).iterdir():
        if not entry.name.startswith(("__editable__", "arp_lightning")):
            (folder / entry.name).symlink_to(entry)
    return folder
