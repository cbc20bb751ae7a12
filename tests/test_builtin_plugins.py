import subprocess
import sys

from arp_lightning.registry import REGISTRIES


def test_every_builtin_plugin_resolves_and_lists():
    for registry in REGISTRIES.values():
        for entry in registry.entries():
            assert registry.get(entry.name) is not None, (entry.kind, entry.name)
            assert entry.source == "arp-lightning" and entry.description


def test_importing_the_package_does_not_import_torch():
    code = "import sys, arp_lightning; print('torch' in sys.modules)"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.stdout.strip() == "False", proc.stderr
