"""Kill-and-resume: a run killed after epoch 1 and rerun with ``resume=true`` in the same run
directory ends with the same weights and metrics as an uninterrupted run (deterministic CPU)."""

from __future__ import annotations

from pathlib import Path

import lightning.pytorch as pl
import pytest
import torch
from tiny_run import compose_train

from ntt.cli.train import train
from ntt.lit.checkpoint import resolve_resume

# Several shuffled batches per epoch, so the resumed epoch must see the uninterrupted run's order
# (NTTDataModule's EpochShuffleSampler draws it from (seed, epoch)).
DETERMINISTIC = ["experiment=quickstart", "trainer.max_epochs=2", "trainer.deterministic=true"]
DETERMINISTIC += ["data.batch_size=4", "trainer.limit_train_batches=3"]


class Killed(RuntimeError):
    """The simulated kill."""


class KillAtEpoch(pl.Callback):
    """Raise when epoch ``epoch`` (0-based) starts, i.e. after epoch ``epoch - 1`` was checkpointed."""

    def __init__(self, epoch: int):
        self.epoch = epoch

    def on_train_epoch_start(self, trainer, pl_module) -> None:
        if trainer.current_epoch == self.epoch:
            raise Killed(f"killed at the start of epoch {self.epoch}")


def _last(run_dir: Path) -> dict:
    return torch.load(run_dir / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=True)


def test_kill_and_resume_equals_uninterrupted(data_root, tmp_path):
    straight_cfg = compose_train(data_root, tmp_path / "straight", *DETERMINISTIC)
    straight = train(straight_cfg)

    kill = ["+callbacks.kill._target_=test_resume.KillAtEpoch", "+callbacks.kill.epoch=1"]
    killed_cfg = compose_train(data_root, tmp_path / "killed", *DETERMINISTIC, *kill)
    run_dir = Path(killed_cfg.paths.output_dir)
    with pytest.raises(Killed):
        train(killed_cfg)
    assert _last(run_dir)["epoch"] == 0  # epoch 0 finished and checkpointed, epoch 1 never ran
    with pytest.raises(ValueError, match="resume=true"):  # a fresh start would overwrite it
        train(compose_train(data_root, tmp_path / "killed", *DETERMINISTIC))

    resumed = train(compose_train(data_root, tmp_path / "killed", *DETERMINISTIC, "resume=true"))

    a, b = _last(Path(straight_cfg.paths.output_dir)), _last(run_dir)
    assert a["epoch"] == b["epoch"] == 1 and a["global_step"] == b["global_step"]
    assert a["state_dict"].keys() == b["state_dict"].keys()
    for k, v in a["state_dict"].items():
        assert torch.allclose(v, b["state_dict"][k], rtol=1e-5, atol=1e-6), k
    keys = ("val/loss", "val/all/l2_stp3_avg", "val/all/col_box_avg", "val/const_vel/turning/l2_stp3_avg")
    for key in keys:
        assert resumed[key] == pytest.approx(straight[key], rel=1e-5, abs=1e-6), key


def test_resume_paths(tmp_path):
    assert resolve_resume(False, tmp_path) is None
    with pytest.raises(ValueError, match="checkpoint not found"):
        resolve_resume(True, tmp_path)
    with pytest.raises(ValueError, match="checkpoint not found"):
        resolve_resume(str(tmp_path / "nope.ckpt"), tmp_path)
    (tmp_path / "x.ckpt").write_bytes(b"")
    assert resolve_resume(str(tmp_path / "x.ckpt"), tmp_path) == str(tmp_path / "x.ckpt")
