"""A checkpoint is data: its saved config may make Hydra build only ntt classes (checked before
anything is built), a file that is not a checkpoint is named in a one-line error, and a planner
the checkpoint did not train is refused unless asked for."""

from __future__ import annotations

import copy
import pickle
from pathlib import Path

import pytest
import torch

from ntt.evaluation.loading import load_module
from ntt.lit.checkpoint import CheckpointError, read_checkpoint
from ntt.lit.trusted_config import UntrustedConfigError, check_saved_config
from ntt.model.planner import ConstVelPlanner, NTTPlanner, VADPlanner

SAVETXT = "numpy.savetxt"
VIA_NTT = "ntt.lit.checkpoint.torch.save"  # an ntt path that resolves to torch.save


def _writer(target: str, out: Path) -> dict:
    """A config node that writes ``out`` when Hydra instantiates it."""
    if target == VIA_NTT:
        return {"_target_": target, "obj": {"owned": 1}, "f": str(out)}
    return {"_target_": target, "fname": str(out), "X": [1.0, 2.0]}


def _plants(out: Path) -> dict[str, tuple[str, object, str, str]]:
    """case: (dotted key set in the saved config, its new value, key path reported, target)."""
    node = _writer(SAVETXT, out)
    return {
        "model": ("model.encoder", node, "model.encoder._target_", SAVETXT),
        "nested": ("model.planner.extra", node, "model.planner.extra._target_", SAVETXT),
        "list": ("model.encoder.widths", [node, 32, 32], "model.encoder.widths[0]._target_", SAVETXT),
        "args": (
            "model.map_decoder",
            {"_target_": SAVETXT, "_args_": [str(out), [1.0]]},
            "model.map_decoder._target_",
            SAVETXT,
        ),
        "partial": (
            "model.agent_decoder",
            {**node, "_partial_": True},
            "model.agent_decoder._target_",
            SAVETXT,
        ),
        "loss": ("loss.map", node, "loss.map._target_", SAVETXT),
        "data": ("data", node, "data._target_", SAVETXT),
        "via_ntt_module": ("model.encoder", _writer(VIA_NTT, out), "model.encoder._target_", VIA_NTT),
        "interpolation": (
            "model.encoder",
            {**node, "_target_": "${oc.decode:numpy.savetxt}"},
            "model.encoder._target_",
            "${oc.decode:numpy.savetxt}",
        ),
        # a training-only section: lightning classes are allowed there, nothing else
        "trainer": ("trainer", node, "trainer._target_", SAVETXT),
    }


WHERE = list(_plants(Path("x")))


def _inject(config: dict, where: str, out: Path) -> tuple[dict, str, str]:
    """``config`` with the file-writing node of case ``where`` planted; (config, key path, target)."""
    config = copy.deepcopy(config)
    dotted, value, key, target = _plants(out)[where]
    *parents, last = dotted.split(".")
    node = config
    for name in parents:
        node = node[name]
    node[last] = value
    return config, key, target


@pytest.fixture(scope="module")
def e2e(e2e_ckpt) -> dict:
    return torch.load(e2e_ckpt, map_location="cpu", weights_only=True)


@pytest.mark.parametrize("where", WHERE)
def test_a_crafted_checkpoint_instantiates_nothing(e2e, tmp_path, where):
    out = tmp_path / "pwned"
    config, key, target = _inject(e2e["hyper_parameters"]["config"], where, out)
    ckpt = tmp_path / "crafted.ckpt"
    torch.save({"state_dict": e2e["state_dict"], "hyper_parameters": {"config": config}}, ckpt)
    torch.load(ckpt, weights_only=True)  # it loads under weights_only: that alone is no protection
    with pytest.raises(UntrustedConfigError) as err:
        load_module(ckpt)
    message = str(err.value)
    assert str(ckpt) in message and key in message and target in message and "\n" not in message
    assert not out.exists() and not list(tmp_path.glob("pwned*"))


def test_the_saved_configs_of_both_stages_pass(e2e, perception_ckpt):
    check_saved_config(e2e["hyper_parameters"]["config"], "e2e")  # ntt + lightning (trainer, loggers)
    perception = torch.load(perception_ckpt, weights_only=True)["hyper_parameters"]["config"]
    check_saved_config(perception, "perception")
    assert perception["trainer"]["_target_"].startswith("lightning.")
    config = copy.deepcopy(perception)
    config["model"]["encoder"]["_target_"] = "lightning.pytorch.Trainer"  # lightning outside its sections
    with pytest.raises(
        UntrustedConfigError, match=r"model\.encoder\._target_ = 'lightning\.pytorch\.Trainer'"
    ):
        check_saved_config(config, "x")


def _junk(tmp_path: Path, kind: str, e2e_ckpt: Path) -> Path:
    path = tmp_path / f"{kind}.ckpt"
    if kind == "text":
        path.write_text("hello world\n")  # torch.load: KeyError
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "truncated":
        data = e2e_ckpt.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    elif kind == "no_state_dict":
        torch.save({"epoch": 1, "hyper_parameters": {}}, path)
    elif kind == "tensor":
        torch.save(torch.zeros(3), path)
    elif kind == "pickled_object":
        torch.save({"state_dict": {}, "extra": Path("x")}, path)  # a global weights_only refuses
    elif kind == "raw_pickle":
        path.write_bytes(pickle.dumps({"state_dict": {}}))
    elif kind == "no_config":
        torch.save({"state_dict": {"w": torch.zeros(1)}}, path)
    return path


@pytest.mark.parametrize(
    "kind, reason",
    [
        ("missing", "checkpoint not found: {path}"),
        ("directory", "not a checkpoint file: {path} is a directory"),
        ("text", "not a readable checkpoint (truncated or not a torch file): {path}"),
        ("empty", "not a readable checkpoint (truncated or not a torch file): {path}"),
        ("truncated", "not a readable checkpoint (truncated or not a torch file): {path}"),
        ("raw_pickle", "not a readable checkpoint (truncated or not a torch file): {path}"),
        ("no_state_dict", "not a Lightning checkpoint (no state_dict): {path}"),
        ("tensor", "not a Lightning checkpoint (no state_dict): {path}"),
        (
            "pickled_object",
            "not a readable checkpoint (it holds a Python object (pathlib.PosixPath) that "
            "weights_only=True refuses to load): {path}",
        ),
        ("no_config", "{path}: no saved config in the checkpoint"),
    ],
)
def test_a_file_that_is_not_a_checkpoint_is_named_in_one_line(tmp_path, e2e_ckpt, kind, reason):
    path = tmp_path / "nope.ckpt" if kind in ("missing", "directory") else _junk(tmp_path, kind, e2e_ckpt)
    if kind == "directory":
        path.mkdir()
    with pytest.raises(CheckpointError) as err:
        load_module(path)
    message = str(err.value)
    assert message.startswith(reason.format(path=path)) and "\n" not in message


def test_a_run_directory_points_to_its_last_checkpoint(e2e_ckpt):
    run_dir = e2e_ckpt.parent.parent
    with pytest.raises(CheckpointError, match=f"is a directory \\(did you mean {e2e_ckpt}\\?\\)"):
        read_checkpoint(run_dir)


def test_a_perception_checkpoint_needs_a_rule_based_planner_or_the_switch(perception_ckpt, caplog):
    with pytest.raises(CheckpointError, match="did not train a planner.*planner=const_vel"):
        load_module(perception_ckpt)
    module, _ = load_module(perception_ckpt, planner="const_vel")
    assert isinstance(module.model.planner, ConstVelPlanner) and module.run_planner
    for planner in ("ntt", "vad"):
        with pytest.raises(CheckpointError, match=f"planner={planner} has learnt weights.*allow_untrained"):
            load_module(perception_ckpt, planner=planner)
    module, _ = load_module(perception_ckpt, planner="ntt", allow_untrained_planner=True)
    assert isinstance(module.model.planner, NTTPlanner) and module.run_planner
    module, cfg = load_module(perception_ckpt, allow_untrained_planner=True)  # its own planner, untrained
    assert module.run_planner and cfg.stage.name == "perception"
    assert "untrained" in caplog.text


def test_an_e2e_checkpoint_gives_its_own_trained_planner_only(e2e_ckpt, e2e):
    module, _ = load_module(e2e_ckpt, planner="ntt")  # the same class and config: its trained weights
    for key, value in e2e["state_dict"].items():
        assert torch.equal(module.state_dict()[key], value), key
    with pytest.raises(
        CheckpointError, match="its planner is ntt.model.planner.NTTPlanner, not .*VADPlanner"
    ):
        load_module(e2e_ckpt, planner="vad")
    module, _ = load_module(e2e_ckpt, planner="vad", allow_untrained_planner=True)
    assert isinstance(module.model.planner, VADPlanner)
