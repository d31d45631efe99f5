"""The training-loop measurements: TrainingThroughput's samples/s and the epoch means of the
training loss keys (EpochMeans), on hand-worked step times and values."""

from __future__ import annotations

import pytest
import torch

from ntt.lit import throughput
from ntt.lit.module import EpochMeans
from ntt.lit.throughput import TrainingThroughput


class _Module:
    def __init__(self):
        self.logged = {}

    def log(self, name, value, **kwargs):
        self.logged[name] = value


class _Trainer:
    current_epoch = 0


def test_throughput_is_the_median_rate_after_warmup(monkeypatch):
    # batch ends at these times (s); batch sizes 4 except the last (2)
    ends = iter([0.0, 5.0, 5.1, 5.3, 5.4, 5.5, 5.6])  # step 1 is slow (warm-up), then 0.1 / 0.2 s
    monkeypatch.setattr(throughput.time, "perf_counter", lambda: next(ends))
    cb, module, trainer = TrainingThroughput(warmup=1), _Module(), _Trainer()
    cb.on_train_epoch_start(trainer, module)
    sizes = [4, 4, 4, 4, 4, 4, 2]
    for i, b in enumerate(sizes):
        cb.on_train_batch_end(trainer, module, None, {"ego_future": torch.zeros(b, 6, 3)}, i)
    cb.on_train_epoch_end(trainer, module)
    # steps 2..6: 4/0.1, 4/0.2, 4/0.1, 4/0.1, 2/0.1 -> median of 40, 20, 40, 40, 20 = 40
    assert module.logged["train/samples_per_s"] == pytest.approx(40.0)
    with pytest.raises(ValueError, match="warmup"):
        TrainingThroughput(warmup=-1)


def test_throughput_logs_nothing_when_the_epoch_is_shorter_than_the_warmup(monkeypatch):
    monkeypatch.setattr(throughput.time, "perf_counter", lambda: 1.0)
    cb, module, trainer = TrainingThroughput(warmup=5), _Module(), _Trainer()
    cb.on_train_epoch_start(trainer, module)
    for i in range(3):
        cb.on_train_batch_end(trainer, module, None, {"ego_future": torch.zeros(2, 6, 3)}, i)
    cb.on_train_epoch_end(trainer, module)
    assert module.logged == {}


def test_epoch_means_are_sample_weighted_and_reset():
    means = EpochMeans()
    means.update({"loss": torch.tensor(1.0), "loss/a": torch.tensor(2.0)}, 3)
    means.update({"loss": torch.tensor(5.0), "loss/a": torch.tensor(0.0)}, 1)
    out = means.compute_and_reset()
    assert out["loss"].item() == pytest.approx((3 * 1.0 + 5.0) / 4)
    assert out["loss/a"].item() == pytest.approx(6.0 / 4)
    assert means.compute_and_reset() == {}
    means.update({"loss": torch.tensor(1.0)}, 2)
    with pytest.raises(ValueError, match="changed"):
        means.update({"loss": torch.tensor(1.0), "loss/b": torch.tensor(1.0)}, 2)
