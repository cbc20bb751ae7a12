"""The package's INFO lines reach the ``arp`` command's stderr, and a job's log."""

from __future__ import annotations

import logging

import pytest

from arp_lightning.encoder import build_encoder
from arp_lightning.jobs import JobPool
from arp_lightning.logs import PACKAGE_LOGGERS, show_package_logs


def test_the_weights_an_encoder_loads_are_printed_once_per_build(capsys):
    show_package_logs()
    show_package_logs()  # idempotent: still one handler, one line
    build_encoder({"name": "mini_clip"})
    err = capsys.readouterr().err
    assert err.count("weights loaded from") == 1 and "mini_clip_v4.safetensors" in err
    assert "fingerprint b23a86ef68445a39" in err and "initialized randomly" not in err
    assert all(logging.getLogger(name).level == logging.INFO for name in PACKAGE_LOGGERS)


@pytest.mark.slow
def test_a_jobs_log_holds_the_package_lines(tmp_path):
    log = tmp_path / "job.log"
    with JobPool(1) as pool:
        pool.submit(log, build_encoder, {"name": "mini_clip"}).result()
    text = log.read_text()
    assert "weights loaded from" in text and "fingerprint b23a86ef68445a39" in text
