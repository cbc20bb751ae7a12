import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
import torch
import yaml

from arp_lightning.cli import main, run
from arp_lightning.lightning_cli import ReleaseProcessGroup

MODEL = "tests.tiny_lightning.TinyRegression"
DATA = "tests.tiny_lightning.RandomData"


def _write(path, text):
    path.write_text(text)
    return str(path)


@pytest.fixture
def configs(tmp_path):
    base = _write(tmp_path / "base.yaml", f"""
seed_everything: 0
trainer:
  accelerator: cpu
  logger: false
  enable_progress_bar: false
  enable_model_summary: false
  default_root_dir: {tmp_path}
model:
  class_path: {MODEL}
  init_args:
    hidden: 4
    lr: 0.01
data:
  class_path: {DATA}
  init_args:
    batch_size: ${{model.init_args.hidden}}
""")
    override = _write(tmp_path / "override.yaml", "model:\n  init_args:\n    hidden: 6\n")
    return base, override


def test_help_lists_the_commands(capsys):
    main(["--help"])
    out = capsys.readouterr().out
    for command in ("fit", "validate", "test", "plugins"):
        assert f"  {command} " in out


@pytest.mark.slow
def test_arp_console_script_runs():
    proc = subprocess.run([sys.executable, "-m", "arp_lightning.cli", "--help"],
                          capture_output=True, text=True)
    assert proc.returncode == 0 and "usage: arp <command>" in proc.stdout


def test_print_config_composes_in_order_and_interpolates(configs, capsys):
    base, override = configs
    with pytest.raises(SystemExit) as exit_info:
        main(["fit", "--config", base, "--config", override, "--print_config"])
    assert exit_info.value.code == 0
    cfg = yaml.safe_load(capsys.readouterr().out)
    assert cfg["model"]["init_args"]["hidden"] == 6
    assert cfg["data"]["init_args"]["batch_size"] == 4  # resolved from the first file


def test_fit_fast_dev_run(configs):
    base, _ = configs
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cli = run(["fit", "--config", base, "--trainer.fast_dev_run", "true"])
    assert cli.trainer.state.finished and cli.trainer.global_step == 1
    assert cli.datamodule.batch_size == 4
    assert any(isinstance(c, ReleaseProcessGroup) for c in cli.trainer.callbacks)
    assert not [w for w in caught if "args parameter" in str(w.message)]


def test_fit_resumes_from_ckpt_path_then_validate_and_test(configs, tmp_path):
    base, _ = configs
    first = run(["fit", "--config", base, "--trainer.max_epochs", "1"])
    ckpt = first.trainer.checkpoint_callback.best_model_path
    assert torch.load(ckpt, weights_only=True)["global_step"] == 8
    resumed = run(["fit", "--config", base, "--trainer.max_epochs", "2", "--ckpt_path", ckpt])
    assert resumed.trainer.global_step == 16 and resumed.trainer.current_epoch == 2
    validated = run(["validate", "--config", base, "--ckpt_path", ckpt])
    assert "val/loss" in validated.trainer.callback_metrics
    tested = run(["test", "--config", base, "--ckpt_path", ckpt])
    assert "test/loss" in tested.trainer.callback_metrics


def test_unknown_command_is_one_line(capsys):
    with pytest.raises(SystemExit) as info:
        main(["frobnicate"])
    assert str(info.value.code).startswith("arp frobnicate: error: unknown command 'frobnicate'")


def test_plugins_table_has_header(capsys):
    main(["plugins"])
    header = capsys.readouterr().out.splitlines()[0].split()
    assert header == ["kind", "name", "source", "description"]


@pytest.mark.slow
def test_console_script_exits_zero_after_a_fit(configs):
    base, _ = configs
    arp = Path(sys.executable).with_name("arp")
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[1])}  # tests.tiny_lightning
    proc = subprocess.run([str(arp), "fit", "--config", base, "--trainer.fast_dev_run", "true"],
                          capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    log = proc.stdout + proc.stderr  # only what the user needs: no warnings about args, no ads
    assert "args parameter" not in log and "Tip:" not in log and "TPU available" not in log
