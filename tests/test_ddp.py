"""The same model and DataModule under DDP: two CPU processes (gloo). They are forked
(``ddp_fork``) and end with ``os._exit``, so no interpreter teardown runs in them: a gloo group
left to one aborted a spawned rank once in CI; ``arp fit`` guards against that with
:class:`ReleaseProcessGroup`, tested below."""

import atexit
import json

import lightning.pytorch as pl
import torch
import torch.distributed as dist

from arp_lightning.data.datamodule import TrajectoryDataModule
from arp_lightning.lightning_cli import ReleaseProcessGroup, destroy_process_group
from arp_lightning.models.arp_dt import ARPDecisionTransformer
from tests.tiny_store import write_tiny_store


class RecordSamples(pl.Callback):
    """Writes, per rank, the fill value of the newest frame of every training window seen."""

    def __init__(self, folder: str) -> None:
        self.folder, self.seen = folder, []

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx):
        self.seen += batch["frames"][:, -1, -1, 0, 0, 0].tolist()

    def on_train_end(self, trainer, pl_module):
        with open(f"{self.folder}/rank{trainer.global_rank}.json", "w") as f:
            json.dump(self.seen, f)


def test_ddp_shards_data_and_reduces_metrics(tmp_path):
    store = str(write_tiny_store(tmp_path / "train.h5"))  # 16 windows
    dm = TrajectoryDataModule(store, store, batch_size=4, num_workers=0)
    torch.manual_seed(0)
    model = ARPDecisionTransformer(
        obs_encoder={"name": "impala_cnn", "channels": [4], "out_dim": 8, "pooled_size": 2},
        transformer={"width": 16, "heads": 2, "dropout": 0.0},
    )
    trainer = pl.Trainer(
        accelerator="cpu", devices=2, strategy="ddp_fork", max_epochs=1, logger=False,
        enable_progress_bar=False, enable_model_summary=False, enable_checkpointing=False,
        num_sanity_val_steps=0, callbacks=[RecordSamples(str(tmp_path))],
        default_root_dir=tmp_path,
    )
    trainer.fit(model, datamodule=dm)
    seen = [json.loads((tmp_path / f"rank{r}.json").read_text()) for r in (0, 1)]
    assert len(seen[0]) == len(seen[1]) == 8
    assert sorted(seen[0] + seen[1]) == sorted(set(seen[0] + seen[1]))  # disjoint shards
    assert len(set(seen[0] + seen[1])) == 16

    # the logged val loss is the mean over both ranks' shards: the full val set's loss
    model.eval()
    dm.setup("validate")
    batches = list(dm.val_dataloader())
    total = sum(model.loss(b)[0] * b["mask"].sum() for b in batches)
    full = total / sum(b["mask"].sum() for b in batches)
    assert torch.allclose(trainer.callback_metrics["val/loss"], full, atol=1e-5)


def test_release_process_group_destroys_the_group_at_exit(tmp_path, monkeypatch):
    registered = []
    monkeypatch.setattr(atexit, "register", registered.append)
    release = ReleaseProcessGroup()
    release.setup(None, None, "fit")
    assert registered == []  # no process group, nothing to destroy
    dist.init_process_group("gloo", init_method=f"file://{tmp_path}/store", rank=0,
                            world_size=1)
    try:
        release.setup(None, None, "fit")
        assert registered == [destroy_process_group]
        registered[0]()
        assert not dist.is_initialized()
    finally:
        destroy_process_group()
