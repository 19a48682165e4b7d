#!/usr/bin/env bash
# Train and score everything behind `tossnet report` (the paper's Tables V–IX on our data).
#
#   experiments/ablations.sh DATA_ROOT RUNS [EPOCHS] [FOLDS]
#
# DATA_ROOT holds M_s, G_s, O_s and unseen, made with
#   tossnet simulate --preset P --seed 0 --out DATA_ROOT/P     (P = M_s, G_s, O_s, unseen)
# RUNS receives one run directory per (dataset, variant) and the O_s window runs. Each command
# resumes where it stopped, so the script can be re-run after an interruption. FOLDS > 1 trains
# K-fold cross-validation (the paper: 5); the default 1 uses the 70/20/10 split.
# Wall time on a 2-core machine with FOLDS=1, EPOCHS=30: days (see docs/model.md); on a GPU or
# many cores much less. Set TOSSNET=path/to/tossnet to use a prebuilt binary.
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
  for model in r-tossnet ft-tossnet tossnet syn-tossnet; do
    "$TOSSNET" train --data "$DATA/$set" --model "$model" --out "$RUNS/$set-$model" \
      --epochs "$EPOCHS" "${fold_args[@]}" 2>&1 | tee -a "$RUNS/$set-$model.log"
  done
done
for w in 0.1 0.5; do
  "$TOSSNET" train --data "$DATA/O_s" --model tossnet --out "$RUNS/O_s-tossnet-w$w" \
    --window "$w" --epochs "$EPOCHS" "${fold_args[@]}" 2>&1 | tee -a "$RUNS/O_s-tossnet-w$w.log"
done
"$TOSSNET" report --runs "$RUNS" --data-root "$DATA" --out "$RUNS/report.md"
