#!/usr/bin/env bash
# Train the long-term (keypose) models of issue 11 into ../runs/longterm (outside the git tree).
# Resumable: rerun the same lane and each run continues its last.pt.
#   bash benches/train_longterm_models.sh kp-gru     # KP-GRU, Human3.6M (50 epochs) then CMU (100 epochs)
#   bash benches/train_longterm_models.sh moac       # MOAC classifiers, Human3.6M then CMU
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
RUNS=${RUNS:-../runs/longterm}
THREADS=${THREADS:-1}
mkdir -p "$RUNS"
run() {  # run NAME ARGS...: resume when the run folder already has last.pt
  local name=$1; shift
  local extra=()
  [[ -f "$RUNS/$name/last.pt" ]] && extra=(--resume)  # (moac resumes by default too)
  "$PY" -m humomo train "$@" --out "$RUNS/$name" --threads "$THREADS" --no-progress "${extra[@]}" 2>&1 | tee -a "$RUNS/$name.log"
}
case "${1:-}" in
  kp-gru)
    run kp-gru-h36m kp-gru --dataset h36m --data ../shared/data/h36m --epochs 50 --max-minutes 110
    run kp-gru-cmu kp-gru --dataset cmu --data ../shared/data/cmu --epochs 100 --max-minutes 60
    ;;
  moac)
    # The original: every stride-1 window, lr 1e-5, 500 epochs; here stride 5 (H3.6M) and lr 1e-3
    # for ~30 / ~15 minutes (humomo.train.moac). "clean": without the release's copies of S5
    # test sequences in S6 / S8 (MANIFEST.md), so the oracle accuracy is not inflated.
    run moac-h36m moac --dataset h36m --data ../shared/data/h36m --epochs 8 --stride 5 --val-stride 5 --test-stride 5 \
      --lr 1e-3 --mode clean --max-minutes 45
    run moac-cmu moac --dataset cmu --data ../shared/data/cmu --epochs 10 --stride 1 --val-stride 1 --test-stride 1 \
      --lr 1e-3 --select balanced --max-minutes 25
    ;;
  *) echo "usage: $0 kp-gru|moac" >&2; exit 2 ;;
esac
