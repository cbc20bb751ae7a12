"""The wheel installs the built-ins as ``arp_lightning_plugins``, beside any other ``plugins``."""

import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_the_wheel_coexists_with_another_distribution_named_plugins(tmp_path):
    wheels, target, source = tmp_path / "wheels", tmp_path / "site", tmp_path / "source"
    # build from a copy: setuptools writes build/ and *.egg-info beside the sources
    tracked = subprocess.run(["git", "ls-files"], cwd=REPO, check=True, capture_output=True,
                             text=True).stdout.split()
    for name in tracked:
        (source / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / name, source / name)
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run([*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", str(wheels),
                    str(source)], check=True, cwd=tmp_path)
    wheel = next(wheels.glob("arp_lightning-*.whl"))
    subprocess.run([*pip, "install", "--no-deps", "--target", str(target), str(wheel)],
                   check=True, cwd=tmp_path)
    # another distribution that ships a top-level "plugins" package
    (target / "plugins").mkdir()
    (target / "plugins" / "__init__.py").write_text("OWNER = 'someone-else'\n")
    info = target / "someone_else-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: someone-else\nVersion: 1.0\n")
    (info / "top_level.txt").write_text("plugins\n")
    # a fresh venv: the installed wheel first, then this venv's packages for torch & co.
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import site; print(site.getsitepackages()[0])"],
                          check=True, capture_output=True, text=True).stdout.strip()
    Path(site, "deps.pth").write_text(f"{target}\n{sysconfig.get_paths()['purelib']}\n")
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
    names = {p.name for p in (target / "arp_lightning_plugins").rglob("*")}
    assert {"MiniCLIP-v2.json", "maze_i_train.yaml", "mini_clip_v4.safetensors"} <= names
