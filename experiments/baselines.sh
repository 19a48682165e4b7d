#!/usr/bin/env bash
# Train and score the baselines of Tables I–IV (paper Sec. IV-B) beside TossNet.
#
#   experiments/baselines.sh DATA_ROOT RUNS [EPOCHS] [FOLDS]
#
# Same layout as experiments/ablations.sh (run it first, or at least its {M_s,G_s,O_s}-tossnet
# runs: e-MLP and e-GPR read TossNet's embedding e from RUNS/$set-tossnet). Writes
# RUNS/$set-{analytical,mlp,e-mlp,e-gpr,conv-s2s,atten-s2s,analy-tossnet}; every command
# resumes where it stopped. Set TOSSNET=path/to/tossnet to use a prebuilt binary.
set -euo pipefail
DATA=${1:?DATA_ROOT}
RUNS=${2:?RUNS}
EPOCHS=${3:-30}
FOLDS=${4:-1}
TOSSNET=${TOSSNET:-target/release/tossnet}
[ -x "$TOSSNET" ] || cargo build --release
mkdir -p "$RUNS"
fold_args=()
[ "$FOLDS" -gt 1 ] && fold_args=(--folds "$FOLDS")
for set in M_s G_s O_s; do
  [ -e "$RUNS/$set-tossnet" ] || "$TOSSNET" train --data "$DATA/$set" --model tossnet \
    --out "$RUNS/$set-tossnet" --epochs "$EPOCHS" "${fold_args[@]}" 2>&1 | tee -a "$RUNS/$set-tossnet.log"
  "$TOSSNET" train --data "$DATA/$set" --model analytical --out "$RUNS/$set-analytical" "${fold_args[@]}"
  for model in mlp e-mlp e-gpr conv-s2s atten-s2s analy-tossnet; do
    extra=()
    case $model in e-*) extra=(--embedding-run "$RUNS/$set-tossnet") ;; esac
    "$TOSSNET" train --data "$DATA/$set" --model "$model" --out "$RUNS/$set-$model" \
      --epochs "$EPOCHS" "${fold_args[@]}" "${extra[@]}" 2>&1 | tee -a "$RUNS/$set-$model.log"
  done
done
"$TOSSNET" report --runs "$RUNS" --data-root "$DATA" --out "$RUNS/report.md"
