#!/usr/bin/env bash
# One-step set-up: a virtual environment in .venv with torch, ntt (editable) and the dev tools.
# TORCH_SPEC picks the torch build. The default, torch==2.13.0, is the CPU wheel these machines
# carry on local disk; on a GPU machine first install the CUDA build you want, e.g.
#   TORCH_SPEC="torch==2.13.0 --index-url https://download.pytorch.org/whl/cu128" bash scripts/setup.sh
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null || PY=python3
[ -x .venv/bin/python ] || "$PY" -m venv .venv
# shellcheck disable=SC2086
.venv/bin/python -m pip install -q ${TORCH_SPEC:-torch==2.13.0}
.venv/bin/python -m pip install -q -e ".[dev]"
.venv/bin/python -c "import torch, lightning, hydra, ntt; print('ntt', ntt.__version__, '| torch', torch.__version__, '| lightning', lightning.__version__)"
