#!/usr/bin/env bash
# The quickstart: a small procedural data set, stage 1 (perception), stage 2 (end to end NTT) and
# the test evaluation, NTT beside the constant-velocity plan; <= 10 min on a 2-core CPU
# (docs/benchmarks.md). Run from anywhere after `bash scripts/setup.sh`:
#   bash scripts/quickstart.sh            # a rerun reuses the data cache and the finished stages
#   bash scripts/quickstart.sh --fresh    # first delete this quickstart's run dirs (not the data)
# Outputs (all under logs/, gitignored; the data under data/quickstart-<hash8>):
#   logs/train/quickstart_perception_seed0   stage 1 (checkpoints/last.ckpt is stage 2's init_from)
#   logs/train/quickstart_seed0              stage 2 (checkpoints/best-*.ckpt: best val/all/l2_stp3_avg)
#   logs/eval/quickstart_seed0               test metrics (metrics.md) and comparison.md
#   logs/quickstart_times.md                 wall time of each step
# A stage whose run dir already holds last.ckpt is resumed (resume=true): a killed run continues,
# a finished one returns at once.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=.venv/bin
[ -x "$BIN/ntt-train" ] || { echo "no $BIN/ntt-train: run 'bash scripts/setup.sh' first" >&2; exit 1; }
FRESH=false
for arg in "$@"; do
  case "$arg" in
    --fresh) FRESH=true ;;
    *) echo "usage: bash scripts/quickstart.sh [--fresh]" >&2; exit 2 ;;
  esac
done

# The data set of conf/experiment/quickstart_perception.yaml (tests/test_baselines.py checks they agree).
DATA_OVERRIDES=(data.name=quickstart data.num_train=64 data.num_val=8 data.num_test=12)
STAGE1=logs/train/quickstart_perception_seed0
STAGE2=logs/train/quickstart_seed0
EVAL=logs/eval/quickstart_seed0
TIMES=logs/quickstart_times.md
if $FRESH; then rm -rf "$STAGE1" "$STAGE2" "$EVAL"; fi
mkdir -p logs
export HYDRA_FULL_ERROR=1

resume_flag() {  # true when the run dir $1 holds a last.ckpt to continue
  if [ -f "$1/checkpoints/last.ckpt" ]; then echo true; else echo false; fi
}

STEPS=()
step() {  # step NAME COMMAND...: run it, record its wall time
  local name=$1 t0=$SECONDS
  shift
  echo "=== $name: $*"
  "$@"
  STEPS+=("$name|$((SECONDS - t0))")
}

SECONDS=0  # bash: whole seconds since here
step "data" "$BIN/ntt-data" "${DATA_OVERRIDES[@]}"
step "stage 1 (perception)" "$BIN/ntt-train" experiment=quickstart_perception \
  resume="$(resume_flag "$STAGE1")"
step "stage 2 (end to end)" "$BIN/ntt-train" experiment=quickstart \
  init_from="$STAGE1/checkpoints/last.ckpt" resume="$(resume_flag "$STAGE2")"
BEST=$(ls "$STAGE2"/checkpoints/best-*.ckpt 2>/dev/null | head -n 1 || true)
step "test evaluation" "$BIN/ntt-eval" ckpt_path="${BEST:-$STAGE2/checkpoints/last.ckpt}" name=quickstart
TOTAL=$SECONDS

{
  echo "| step | wall time (s) |"
  echo "|---|---|"
  for s in "${STEPS[@]}"; do echo "| ${s%%|*} | ${s##*|} |"; done
  echo "| total | $TOTAL |"
} > "$TIMES"
echo
echo "=== quickstart: checkpoint ${BEST:-$STAGE2/checkpoints/last.ckpt}"
cat "$TIMES"
echo
echo "=== test split: NTT vs constant velocity (L2 average up to t, m; collision %)"
cat "$EVAL/comparison.md"
