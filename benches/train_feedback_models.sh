#!/usr/bin/env bash
# The exercise-feedback runs behind docs/RESULTS.md ("Issue 10"), on a 2-core CPU: one lane of one
# thread each, so that two lanes (or a lane and a build) run side by side.
#
#   bash benches/train_feedback_models.sh folds        # full model, time DCT: cross-subject folds 0-4
#   bash benches/train_feedback_models.sh ablations    # Table 6.4 rows + the time+joints DCT, fold 0
#   bash benches/train_feedback_models.sh single       # the thesis' single split (s10 tests)
#   bash benches/train_feedback_models.sh judges       # the independent judge of every fold
#   bash benches/train_feedback_models.sh recipe       # the augmented recipe (yaw 15 deg, speed 20 %), folds 0-4
#   GUIDE=1 bash benches/train_feedback_models.sh guided  # + classifier guidance of the corrector, folds 0-4
#                                                        #   (GDROP=1: guidance with dropout on; YAW=15: + yaw augmentation)
#   SHIP=guide1-time-f0-s0 bash benches/train_feedback_models.sh ship  # export run SHIP as the shipped uiprmd-kinect + card
#
# Every run is resumable: re-running a lane continues the unfinished run and skips finished ones
# (a run is finished when its test evaluation, eval.md, exists). The test subjects of a run are
# read only by its evaluation, after training (checkpoints are selected on the validation subject).
# Then `python benches/feedback_tables.py` gathers the runs into the tables of RESULTS.
# Environment: DATA (default ../shared/data/uiprmd), RUNS (default ../runs/feedback: outside the work
# tree), PY (default .venv/bin/python), EPOCHS (default 50, the original's), SEEDS (default "0"),
# FOLDS (folds, recipe and guided lanes, default "0 1 2 3 4"), SHIP and NOTE (ship lane).
set -euo pipefail
DATA=${DATA:-../shared/data/uiprmd}
RUNS=${RUNS:-../runs/feedback}
PY=${PY:-.venv/bin/python}
EPOCHS=${EPOCHS:-50}
SEEDS=${SEEDS:-0}
COMMON=(--threads 1 --no-progress --epochs "$EPOCHS")

train() {  # train NAME ARGS...: create or resume $RUNS/NAME, then evaluate it on its test subjects
    local name=$1
    shift
    local dir="$RUNS/$name"
    if [[ -f "$dir/eval.md" ]]; then
        echo "== $name: done"
        return
    fi
    local resume=()
    [[ -f "$dir/last.pt" ]] && resume=(--resume)
    echo "== $name ($(date -u +%H:%M:%S))"
    mkdir -p "$dir"
    "$PY" -m humomo train feedback --data "$DATA" --out "$dir" "${COMMON[@]}" "$@" "${resume[@]}"
    "$PY" -m humomo eval feedback --checkpoint "$dir/best.pt" --data "$DATA" --out "$dir/eval.md.tmp" >/dev/null
    mv "$dir/eval.md.tmp" "$dir/eval.md"
}

lane=${1:?usage: train_feedback_models.sh folds|ablations|single|recipe|guided|judges|ship}
case "$lane" in
folds)
    for seed in $SEEDS; do
        for fold in ${FOLDS:-0 1 2 3 4}; do
            train "full-time-f$fold-s$seed" --variant full --dct time --fold "$fold" --seed "$seed"
        done
    done
    ;;
ablations)
    for seed in $SEEDS; do
        train "full-time+joints-f0-s$seed" --variant full --dct time+joints --fold 0 --seed "$seed"
        for v in separated-classifier-simple separated-classifier separated-corrector combined-no-feedback \
            combined-random-feedback combined-no-smoothness; do
            train "$v-time-f0-s$seed" --variant "$v" --dct time --fold 0 --seed "$seed"
        done
    done
    ;;
single)
    for seed in $SEEDS; do
        train "full-time-single-s$seed" --variant full --dct time --protocol single --seed "$seed"
    done
    ;;
recipe)
    for seed in $SEEDS; do
        for fold in ${FOLDS:-0 1 2 3 4}; do
            train "aug-time-f$fold-s$seed" --variant full --dct time --fold "$fold" --seed "$seed" \
                --augment-yaw 15 --augment-speed 0.2
        done
    done
    ;;
guided)
    # The corrector also learns from its own frozen classifier (--guide-weight; not in the thesis).
    for seed in $SEEDS; do
        for fold in ${FOLDS:-0 1 2 3 4}; do
            train "guide${GUIDE:-1}${GDROP:+-drop}${YAW:+-yaw$YAW}-time-f$fold-s$seed" --variant full --dct time \
                --fold "$fold" --seed "$seed" --guide-weight "${GUIDE:-1}" ${GDROP:+--guide-dropout} \
                ${YAW:+--augment-yaw "$YAW"}
        done
    done
    ;;
judges)
    for fold in 0 1 2 3 4; do
        dir="$RUNS/judge-f$fold"
        [[ -f "$dir/judge.pt" ]] && { echo "== judge-f$fold: done"; continue; }
        resume=()
        [[ -f "$dir/last.pt" ]] && resume=(--resume)
        echo "== judge-f$fold ($(date -u +%H:%M:%S))"
        RAYON_NUM_THREADS=1 "$PY" -m humomo train feedback-judge --data "$DATA" --fold "$fold" --out "$dir" --threads 1 \
            --no-progress "${resume[@]}"
    done
    ;;
ship)
    ship=${SHIP:-guide1-time-f0-s0}
    note="Shipped: the fold-0 model ($ship) of the recipe chosen on the validation subject (benches/feedback_validation.py), before its test score was seen; the models of the other folds are not shipped."
    "$PY" -m humomo train feedback-ship --run "$RUNS/$ship" --data "$DATA" \
        --out python/humomo/models_onnx/feedback/uiprmd-kinect.onnx --tables "$RUNS/$ship/tables.json" \
        --note "${NOTE:-$note}"
    ;;
*)
    echo "unknown lane $lane" >&2
    exit 2
    ;;
esac
