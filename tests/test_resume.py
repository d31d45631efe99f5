"""Kill-and-resume: a run killed after epoch 1 and rerun with ``resume=true`` in the same run
directory ends with the same weights, metrics and metrics.csv history as an uninterrupted run
(deterministic CPU); resuming a finished run is a no-op; a kill between the best and the last
checkpoint leaves no stale best; a resume path that is no checkpoint is a one-line error."""

from __future__ import annotations

import csv
import pickle
from pathlib import Path

import lightning.pytorch as pl
import pytest
import torch
from hydra.utils import get_class
from tiny_run import compose_train

from ntt.cli.train import train
from ntt.lit.checkpoint import resolve_resume

# Several shuffled batches per epoch, so the resumed epoch must see the uninterrupted run's order
# (NTTDataModule's EpochShuffleSampler draws it from (seed, epoch)).
DETERMINISTIC = ["experiment=quickstart", "trainer.max_epochs=2", "trainer.deterministic=true"]
DETERMINISTIC += ["data.batch_size=4", "trainer.limit_train_batches=3"]
TIMING = "train/samples_per_s"  # wall-clock values differ between runs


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


def _history(run_dir: Path) -> list[tuple]:
    """metrics.csv as (epoch, step, logged keys, values to 3 decimals) per row, timing columns
    left out; a value as text, so that a NaN (nothing counted) equals a NaN."""
    rows = list(csv.DictReader((run_dir / "csv" / "metrics.csv").open()))
    return [
        (
            r["epoch"],
            r["step"],
            tuple(sorted((k, f"{float(v):.3f}") for k, v in r.items() if v and k != TIMING)),
        )
        for r in rows
    ]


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

    straight_dir = Path(straight_cfg.paths.output_dir)
    a, b = _last(straight_dir), _last(run_dir)
    assert a["epoch"] == b["epoch"] == 1 and a["global_step"] == b["global_step"]
    assert a["state_dict"].keys() == b["state_dict"].keys()
    for k, v in a["state_dict"].items():
        assert torch.allclose(v, b["state_dict"][k], rtol=1e-5, atol=1e-6), k
    keys = ("val/loss", "val/all/l2_stp3_avg", "val/all/col_box_avg", "val/const_vel/all/l2_stp3_avg")
    keys += ("val/const_vel/turning/l2_stp3_avg",)  # NaN in both where the val batch does not turn
    for key in keys:
        assert resumed[key] == pytest.approx(straight[key], rel=1e-5, abs=1e-6, nan_ok=True), key
    # metrics.csv: both epochs, each row once, as the uninterrupted run logged them
    history = _history(run_dir)
    assert {e for e, _, _ in history if e} == {"0", "1"}
    assert history == _history(straight_dir)

    # resuming the finished run trains nothing and adds no (empty) results row
    csv_before = (run_dir / "csv" / "metrics.csv").read_bytes()
    table_before = (run_dir / "results.csv").read_text()
    assert len(list(csv.DictReader(table_before.splitlines()))) == 1
    assert train(compose_train(data_root, tmp_path / "killed", *DETERMINISTIC, "resume=true")) == {}
    assert (run_dir / "csv" / "metrics.csv").read_bytes() == csv_before
    assert (run_dir / "results.csv").read_text() == table_before


def test_kill_between_best_and_last_leaves_no_stale_best(data_root, tmp_path, monkeypatch):
    """The kill Lightning's write order exposes: epoch 1's best file written, last.ckpt not yet.
    ``monitor=step`` (mode max) makes every epoch a new best."""
    overrides = ["trainer.max_epochs=2", "callbacks.model_checkpoint.monitor=step"]
    overrides += ["callbacks.model_checkpoint.mode=max"]
    cfg = compose_train(data_root, tmp_path, *overrides)
    cls = get_class(cfg.callbacks.model_checkpoint._target_)
    save_last = cls._save_last_checkpoint

    def killed_before_last(self, trainer, monitor_candidates):
        if trainer.current_epoch == 1:
            raise Killed("killed between the best and the last checkpoint")
        save_last(self, trainer, monitor_candidates)

    monkeypatch.setattr(cls, "_save_last_checkpoint", killed_before_last)
    with pytest.raises(Killed):
        train(cfg)
    ckpts = Path(cfg.paths.output_dir) / "checkpoints"
    recorded = _last(ckpts.parent)["callbacks"]
    recorded = next(v for k, v in recorded.items() if "ModelCheckpoint" in k or "Consistent" in k)
    assert Path(recorded["best_model_path"]).name == "best-epoch000.ckpt"
    assert (ckpts / "best-epoch000.ckpt").is_file()  # what last.ckpt records still exists
    assert (ckpts / "best-epoch001.ckpt").is_file()  # written after last.ckpt: stale

    monkeypatch.setattr(cls, "_save_last_checkpoint", save_last)
    (ckpts / "best-epoch000.ckpt").unlink()  # also the state an older writer left: recorded best gone
    train(compose_train(data_root, tmp_path, *overrides, "resume=true"))
    assert sorted(p.name for p in ckpts.glob("*.ckpt")) == ["best-epoch001.ckpt", "last.ckpt"]
    last = _last(ckpts.parent)
    state = next(v for k, v in last["callbacks"].items() if "best_model_path" in v)
    assert Path(state["best_model_path"]) == ckpts / "best-epoch001.ckpt"
    best = torch.load(ckpts / "best-epoch001.ckpt", map_location="cpu", weights_only=True)
    assert best["global_step"] == last["global_step"] and best["epoch"] == 1  # the rerun epoch's, not stale


def test_resume_paths(tmp_path):
    assert resolve_resume(False, tmp_path) is None
    with pytest.raises(ValueError, match="checkpoint not found"):
        resolve_resume(True, tmp_path)
    with pytest.raises(ValueError, match="checkpoint not found"):
        resolve_resume(str(tmp_path / "nope.ckpt"), tmp_path)
    good = tmp_path / "good.ckpt"
    torch.save({"state_dict": {"w": torch.zeros(3)}, "epoch": 0, "global_step": 0}, good)
    assert resolve_resume(str(good), tmp_path) == str(good)
    (tmp_path / "dir.ckpt").mkdir()
    (tmp_path / "notes.txt").write_text("not a checkpoint\n")
    (tmp_path / "cut.ckpt").write_bytes(good.read_bytes()[:200])
    (tmp_path / "empty.ckpt").write_bytes(b"")
    (tmp_path / "other.ckpt").write_bytes(pickle.dumps([1, 2]))
    torch.save({"weights": 1}, tmp_path / "plain.pt")
    cases = {
        "dir.ckpt": "is a directory",
        "notes.txt": "not a readable checkpoint",
        "cut.ckpt": "not a readable checkpoint",
        "empty.ckpt": "not a readable checkpoint",
        "other.ckpt": "not a readable checkpoint",
        "plain.pt": "no state_dict",
    }
    for name, cause in cases.items():
        with pytest.raises(ValueError, match=cause) as err:
            resolve_resume(str(tmp_path / name), tmp_path)
        message = str(err.value)
        assert message.startswith("resume: ") and str(tmp_path / name) in message and "\n" not in message
