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
# JOBS=N (default 1) trains N runs at a time, each on RAYON_NUM_THREADS=1 unless that is set;
# on a CPU, one job per core. Within each dataset the longer runs start first (O_s, then M_s,
# then G_s), so an interrupted script leaves whole tables. One O_s TossNet epoch takes 51–145 s
# on one core of the 2-core machines measured (docs/model.md), so with JOBS=2, FOLDS=1 and
# EPOCHS=30 the whole set takes about 2–5 hours there, FOLDS=5 five times that.
# Set TOSSNET=path/to/tossnet to use a prebuilt binary.
set -euo pipefail
DATA=${1:?DATA_ROOT}
RUNS=${2:?RUNS}
EPOCHS=${3:-30}
FOLDS=${4:-1}
JOBS=${JOBS:-1}
TOSSNET=${TOSSNET:-target/release/tossnet}
[ -x "$TOSSNET" ] || cargo build --release
mkdir -p "$RUNS"
export RAYON_NUM_THREADS=${RAYON_NUM_THREADS:-1}
fold_args=""
if [ "$FOLDS" -gt 1 ]; then fold_args="--folds $FOLDS"; fi
# One line per run: dataset, model, run name, extra arguments.
run_list() {  # not `jobs`: that would shadow the shell builtin
  for set in O_s M_s G_s; do
    for model in syn-tossnet tossnet r-tossnet ft-tossnet; do
      echo "$set $model $set-$model"
      if [ "$set" = O_s ] && [ "$model" = tossnet ]; then
        echo "O_s tossnet O_s-tossnet-w0.5 --window 0.5"
      fi
    done
    if [ "$set" = O_s ]; then echo "O_s tossnet O_s-tossnet-w0.1 --window 0.1"; fi
  done
}
train_one() {
  local set=$1 model=$2 name=$3
  shift 3
  # shellcheck disable=SC2086
  "$TOSSNET" train --data "$DATA/$set" --model "$model" --out "$RUNS/$name" \
    --epochs "$EPOCHS" $fold_args "$@" >>"$RUNS/$name.log" 2>&1 \
    && echo "done $name" || { echo "FAILED $name (see $RUNS/$name.log)"; return 1; }
}
export -f train_one
export TOSSNET DATA RUNS EPOCHS fold_args
# A failed run is reported and the others go on; the report then lists it as missing.
status=0
run_list | xargs -P "$JOBS" -L 1 bash -c 'train_one "$@"' _ || status=$?
"$TOSSNET" report --runs "$RUNS" --data-root "$DATA" --out "$RUNS/report.md"
exit "$status"
