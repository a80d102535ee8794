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
  [[ -f "$RUNS/$name/last.pt" ]] && extra=(--resume)
  "$PY" -m humomo train "$@" --out "$RUNS/$name" --threads "$THREADS" --no-progress "${extra[@]}" 2>&1 | tee -a "$RUNS/$name.log"
}
case "${1:-}" in
  kp-gru)
    run kp-gru-h36m kp-gru --dataset h36m --data ../shared/data/h36m --epochs 50 --max-minutes 110
    run kp-gru-cmu kp-gru --dataset cmu --data ../shared/data/cmu --epochs 100 --max-minutes 60
    ;;
  moac)
    run moac-h36m moac --dataset h36m --data ../shared/data/h36m ${MOAC_H36M_ARGS:-}
    run moac-cmu moac --dataset cmu --data ../shared/data/cmu ${MOAC_CMU_ARGS:-}
    ;;
  *) echo "usage: $0 kp-gru|moac" >&2; exit 2 ;;
esac
