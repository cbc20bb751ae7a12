"""The one atomic writer: a file appears whole under its name, or not at all."""

import errno
import json
import os
from pathlib import Path

import pytest

from arp_lightning import atomic
from arp_lightning.atomic import (
    atomic_path,
    copy_atomic,
    partial_path,
    save_figure_atomic,
    write_json_atomic,
    write_text_atomic,
)
from arp_lightning.errors import StoreError


def test_the_file_appears_under_its_name_only_when_the_block_ends(tmp_path):
    final = tmp_path / "new" / "folder" / "report.md"
    with atomic_path(final) as partial:
        assert partial == tmp_path / "new" / "folder" / "report.md.partial"
        partial.write_text("done")
        assert not final.exists()
    assert final.read_text() == "done" and not partial.exists()


def test_a_failed_write_removes_its_partial_and_keeps_the_older_file(tmp_path):
    final = tmp_path / "marker.json"
    final.write_text("older")
    with pytest.raises(RuntimeError, match="killed"), atomic_path(final) as partial:
        partial.write_text("half")
        raise RuntimeError("killed")
    assert final.read_text() == "older"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["marker.json"]


def test_writers_that_may_race_write_under_names_of_their_own(tmp_path):
    final = tmp_path / "expert_0.npz"
    assert partial_path(final, per_process=True).name == f"expert_0.npz.{os.getpid()}.partial"
    with atomic_path(final, per_process=True) as partial:
        partial.write_bytes(b"x")
    assert final.read_bytes() == b"x"


def test_a_full_disk_is_one_line_naming_the_file_and_the_bytes(tmp_path, monkeypatch):
    final = tmp_path / "side.h5"
    with pytest.raises(StoreError, match=r"side.h5: not enough disk space: 10 bytes needed"):
        with atomic_path(final, needed=10) as partial:
            partial.write_bytes(b"12345")
            raise OSError(errno.ENOSPC, "No space left on device")
    assert not list(tmp_path.iterdir())
    monkeypatch.setattr(atomic, "free_bytes", lambda path: 5)
    with pytest.raises(StoreError, match=r"10 bytes needed, 5 free"):
        with atomic_path(final, needed=10):
            pytest.fail("the block must not run without the space")


def test_text_json_and_copies(tmp_path):
    write_text_atomic(tmp_path / "a.txt", "text\n")
    assert (tmp_path / "a.txt").read_text() == "text\n"
    path = write_json_atomic(tmp_path / "out" / "scores.json", {"b": 1, "a": Path("x/y")})
    assert path.read_text() == '{\n  "a": "x/y",\n  "b": 1\n}\n'
    assert json.loads(path.read_text()) == {"a": "x/y", "b": 1}
    copied = copy_atomic(tmp_path / "a.txt", tmp_path / "ledger" / "a.txt")
    assert copied.read_text() == "text\n"
    assert not [p for p in tmp_path.rglob("*.partial")]


def test_a_figure_is_saved_whole_and_closed(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    path = save_figure_atomic(fig, tmp_path / "curve.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["curve.png"]  # no partial left
    assert not plt.fignum_exists(fig.number)
