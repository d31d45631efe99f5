"""Where the repository and its Hydra ``conf/`` are, and the ``ntt_repo_root`` resolver that
``conf/paths`` uses. Light on purpose (no torch): the data tools import it and start in ~1 s."""

from __future__ import annotations

from pathlib import Path

from omegaconf import OmegaConf

import ntt

REPO_ROOT = Path(ntt.__file__).resolve().parents[2]

OmegaConf.register_new_resolver("ntt_repo_root", lambda: str(REPO_ROOT), replace=True)


def conf_dir() -> Path:
    """The repository's ``conf/`` (the package is installed editable from the repository)."""
    path = REPO_ROOT / "conf"
    if not (path / "train.yaml").is_file():
        raise FileNotFoundError(
            f"the Hydra configs are not at {path}: ntt must be installed editable from its repository "
            "(pip install -e .), or pass --config-dir"
        )
    return path
