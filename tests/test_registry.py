import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from arp_lightning.registry import Registry, RegistryError


def test_register_by_decorator_and_call_then_look_up_and_list():
    reg = Registry("widget")

    @reg.register("round")
    class Round:
        """A round widget.

        More text that is not the description.
        """

        def __init__(self, radius=1):
            self.radius = radius

    def square():
        return "square"

    reg.register("square", square, description="four sides")
    assert reg.get("round") is Round
    assert reg.names() == ["round", "square"]
    assert [(e.name, e.description) for e in reg.entries()] == [
        ("round", "A round widget."), ("square", "four sides")]
    assert reg.build({"name": "round", "radius": 3}).radius == 3
    assert reg.build("round", radius=5).radius == 5
    assert "round" in reg and "oval" not in reg


def test_unknown_name_lists_registered_names():
    reg = Registry("widget")
    reg.register("b", object())
    reg.register("a", object())
    with pytest.raises(RegistryError, match=r"^unknown widget 'c'; registered widgets: a, b$"):
        reg.get("c")
    with pytest.raises(RegistryError, match="needs a 'name' field"):
        reg.build({"radius": 1})


def test_two_claims_on_one_name_fail_loudly():
    reg = Registry("widget")
    reg.register("a", int)
    reg.register("a", int)  # the same object again (a re-import) is fine
    with pytest.raises(RegistryError, match="widget 'a' is claimed twice"):
        reg.register("a", float)


def _fake_distribution(root: Path, dist: str, module: str, body: str) -> None:
    """A real installed distribution: a module plus a .dist-info with an entry point."""
    (root / f"{module}.py").write_text(textwrap.dedent(body))
    info = root / f"{dist.replace('-', '_')}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[arp_lightning.plugins]\n{module} = {module}\n")
    (info / "top_level.txt").write_text(f"{module}\n")
    (info / "RECORD").write_text(f"{module}.py,,\n")


def _run(code: str, path: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(path)}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)


PLUGIN = """
from arp_lightning.registry import ENCODERS

@ENCODERS.register("{name}")
class Thing:
    '''An encoder from another package.'''
"""


def test_third_party_plugin_is_discovered_through_its_entry_point(tmp_path):
    _fake_distribution(tmp_path, "arp-extra", "arp_extra", PLUGIN.format(name="extra_enc"))
    code = (
        "import arp_lightning\n"
        "from arp_lightning.registry import ENCODERS\n"
        "e = {x.name: x for x in ENCODERS.entries()}['extra_enc']\n"
        "print(e.source, '|', e.description, '|', ENCODERS.get('extra_enc').__module__)\n"
        "from arp_lightning.cli import main\n"
        "main(['plugins'])\n"
    )
    proc = _run(code, tmp_path)
    assert proc.returncode == 0, proc.stderr
    first, *table = proc.stdout.splitlines()
    assert first == "arp-extra | An encoder from another package. | arp_extra"
    row = next(line for line in table if "extra_enc" in line).split()
    assert row[:3] == ["encoder", "extra_enc", "arp-extra"]


def test_two_distributions_claiming_one_name_fail_at_discovery(tmp_path):
    _fake_distribution(tmp_path, "arp-one", "arp_one", PLUGIN.format(name="clash"))
    _fake_distribution(tmp_path, "arp-two", "arp_two", PLUGIN.format(name="clash"))
    proc = _run("import arp_lightning", tmp_path)
    assert proc.returncode != 0
    assert "encoder 'clash' is claimed twice" in proc.stderr
    assert "arp-one" in proc.stderr and "arp-two" in proc.stderr


LAZY = Registry("lazything")


def test_lazy_entries_import_their_module_on_first_look_up_only(tmp_path, monkeypatch):
    (tmp_path / "heavy_plugin.py").write_text(
        "from tests.test_registry import LAZY\n\n"
        "@LAZY.register('heavy')\n"
        "def heavy():\n    '''Real docstring.'''\n    return 42\n"
    )
    (tmp_path / "forgetful_plugin.py").write_text("x = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    LAZY.register_lazy("heavy", "heavy_plugin", "announced")
    LAZY.register_lazy("forgot", "forgetful_plugin", "never registered")
    import sys

    assert [(e.name, e.description) for e in LAZY.entries()] == [
        ("forgot", "never registered"), ("heavy", "announced")]
    assert "heavy_plugin" not in sys.modules
    assert LAZY.build("heavy") == 42 and "heavy_plugin" in sys.modules
    with pytest.raises(RegistryError, match="forgetful_plugin was announced to register it"):
        LAZY.get("forgot")
    with pytest.raises(RegistryError, match="lazything 'heavy' is claimed twice"):
        LAZY.register_lazy("heavy", "another_module", "clash")
