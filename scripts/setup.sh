#!/usr/bin/env bash
# One-step set-up: a virtual environment in .venv with torch, ntt (editable) and the dev tools.
# NTT_VENV names another environment folder, NTT_EXTRAS the extras (default: dev); the nuScenes reader's
# extra pins numpy < 2, so it gets its own environment:
#   NTT_VENV=.venv-nuscenes NTT_EXTRAS=dev,nuscenes bash scripts/setup.sh
# TORCH_SPEC picks the torch build. The default, torch==2.13.0, is the CPU wheel these machines
# carry on local disk; on a GPU machine first install the CUDA build you want, e.g.
#   TORCH_SPEC="torch==2.13.0 --index-url https://download.pytorch.org/whl/cu128" bash scripts/setup.sh
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null || PY=python3
VENV=${NTT_VENV:-.venv}
[ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"
# shellcheck disable=SC2086
"$VENV/bin/python" -m pip install -q ${TORCH_SPEC:-torch==2.13.0}
"$VENV/bin/python" -m pip install -q -e ".[${NTT_EXTRAS:-dev}]"
"$VENV/bin/python" -c "import torch, lightning, hydra, ntt; print('ntt', ntt.__version__, '| torch', torch.__version__, '| lightning', lightning.__version__)"
