"""A config path is found as given, else among the shipped configs; a missing one is one line."""

from pathlib import Path

import pytest

from arp_lightning.configs import resolve_config, with_shipped_configs

REPO = Path(__file__).resolve().parents[1]


def test_a_shipped_config_is_found_from_an_empty_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    found = resolve_config("configs/tasks/maze_i/data.yaml")
    assert found.is_absolute() and found.is_file()
    assert found.read_text() == (REPO / "configs/tasks/maze_i/data.yaml").read_text()
    assert resolve_config(Path("configs/experiments/scales/learn.yaml")).is_file()


def test_a_config_of_the_working_directory_comes_before_the_shipped_one(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    Path("configs").mkdir()
    Path("configs/quickstart.yaml").write_text("seeds: [7]\n")
    assert resolve_config("configs/quickstart.yaml") == Path("configs/quickstart.yaml")
    Path("mine.yaml").write_text("seeds: [3]\n")
    assert resolve_config("mine.yaml") == Path("mine.yaml")


@pytest.mark.parametrize("path", ["configs/tasks/maze_i/nope.yaml", "elsewhere/data.yaml",
                                  "/no/such/configs/tasks/maze_i/data.yaml"])
def test_a_missing_config_is_one_line_naming_it(path, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(FileNotFoundError) as error:
        resolve_config(path)
    message = str(error.value)
    assert "\n" not in message and f"'{path}'" in message


def test_config_arguments_not_there_are_read_from_the_shipped_copies(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    Path("mine.yaml").write_text("seeds: [3]\n")
    argv = ["--config", "configs/tasks/maze_i/data.yaml",
            "--config=configs/tasks/maze_i/finetune.yaml",
            "--config", "mine.yaml", "--config", "configs/nope.yaml", "--seeds", "[1]"]
    shipped = REPO / "configs/tasks/maze_i"
    assert with_shipped_configs(argv) == [
        "--config", str(shipped / "data.yaml"), f"--config={shipped / 'finetune.yaml'}",
        "--config", "mine.yaml", "--config", "configs/nope.yaml", "--seeds", "[1]"]

