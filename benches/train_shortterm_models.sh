#!/usr/bin/env bash
# The training runs behind the committed prediction models and the peer comparison of
# docs/RESULTS.md ("Issue 4"), on a 2-core CPU: two lanes of one thread each, run side by side.
#
#   bash benches/train_shortterm_models.sh a     # TIM-GCN H3.6M short (7 -> 30 -> 70 epochs), siMLPe
#   bash benches/train_shortterm_models.sh b     # TIM-GCN H3.6M long (24 -> 40), TIM-GCN CMU (10 -> 30),
#                                                #   DCT-GCN CMU (10), DCT-GCN H3.6M (7)
#   bash benches/train_shortterm_models.sh ship tim-gcn-h36m-short tim-gcn-h36m-long tim-gcn-cmu simlpe-h36m-short
#                                                # export the TIM-GCN models + their model cards
#
# Every run is resumable (re-running a lane continues where it stopped). A run is first taken to
# a shorter budget and its folder copied (runs/NAME-Eep) so that peers can be compared with
# TIM-GCN at the same number of steps; resuming with more epochs then continues it exactly (the
# batch order and learning rate depend only on the seed and the epoch). Epochs are 250 steps of
# 16 windows (siMLPe: 100 steps of 256), validation on 512 windows (S11, or CMU files _5).
# Environment: DATA (default ../shared/data), RUNS (default runs), PY (default .venv/bin/python).
set -euo pipefail
DATA=${DATA:-../shared/data}
RUNS=${RUNS:-runs}
PY=${PY:-.venv/bin/python}
COMMON=(--seed 0 --threads 1 --max-val-windows 512 --checkpoint-every 50 --no-progress)
H36M_STEPS=(--steps-per-epoch 250 --batch-size 16)

train() {  # train NAME EPOCHS ARGS...: create or resume runs/NAME up to EPOCHS epochs
    local name=$1 epochs=$2
    shift 2
    local resume=()
    [[ -f "$RUNS/$name/last.pt" ]] && resume=(--resume)
    echo "== $name -> $epochs epochs ($(date -u +%H:%M:%S))"
    "$PY" -m humomo train shortterm "$@" --out "$RUNS/$name" --epochs "$epochs" "${COMMON[@]}" "${resume[@]}" \
        >>"$RUNS/$name.log" 2>&1
}

snapshot() {  # snapshot NAME EPOCHS: keep a copy of runs/NAME as runs/NAME-<EPOCHS>ep
    [[ -d "$RUNS/$1-$2ep" ]] || cp -r "$RUNS/$1" "$RUNS/$1-$2ep"
}

tim_short=(--model tim-gcn --data "$DATA/h36m" --output-n 10 "${H36M_STEPS[@]}")
tim_long=(--model tim-gcn --data "$DATA/h36m" --output-n 25 "${H36M_STEPS[@]}")
tim_cmu=(--model tim-gcn --dataset cmu --data "$DATA/cmu" --output-n 25 "${H36M_STEPS[@]}" --val-stride 2)
dct_cmu=(--model dct-gcn --dataset cmu --data "$DATA/cmu" --output-n 25 "${H36M_STEPS[@]}" --val-stride 2)
dct_short=(--model dct-gcn --data "$DATA/h36m" --output-n 10 "${H36M_STEPS[@]}")
simlpe=(--model simlpe --data "$DATA/h36m" --output-n 10 --steps-per-epoch 100 --batch-size 256)

mkdir -p "$RUNS"
case "${1:-}" in
a)
    train tim-gcn-h36m-short 7 "${tim_short[@]}" && snapshot tim-gcn-h36m-short 7
    train tim-gcn-h36m-short 30 "${tim_short[@]}" && snapshot tim-gcn-h36m-short 30
    train tim-gcn-h36m-short 70 "${tim_short[@]}"
    train simlpe-h36m-short 20 "${simlpe[@]}"
    ;;
b)
    train tim-gcn-h36m-long 24 "${tim_long[@]}" && snapshot tim-gcn-h36m-long 24
    train tim-gcn-h36m-long 40 "${tim_long[@]}"
    train tim-gcn-cmu 10 "${tim_cmu[@]}" && snapshot tim-gcn-cmu 10
    train tim-gcn-cmu 30 "${tim_cmu[@]}"
    train dct-gcn-cmu 10 "${dct_cmu[@]}"
    train dct-gcn-h36m-short 7 "${dct_short[@]}"
    ;;
ship)
    out=python/humomo/models_onnx
    dropout="torch's \`nn.Dropout\` and the later epochs with humomo's \`Dropout\` (the same Bernoulli keep mask, drawn from a uniform sample, which is cheaper); the command below, run from scratch with today's code, is therefore statistically the same run but not bit-identical to this one. No GPU was lent to this task."
    declare -A note=(
        [tim-gcn-h36m-short]="Trained by \`benches/train_shortterm_models.sh a\` in three legs (7, then resumed to 30, then to 70 epochs). Epochs 1-30 ran with $dropout"
        [tim-gcn-h36m-long]="Trained by \`benches/train_shortterm_models.sh b\` in two legs (24 epochs, then resumed to 40). Epochs 1-24 ran with $dropout"
        [simlpe-h36m-short]="A peer, shipped because it is the best model trained here at every horizon and the one that meets the < 1 ms single-window latency target (docs/RESULTS.md). Trained by \`benches/train_shortterm_models.sh a\` (20 epochs of 100 steps of 256). Reads 50 frames. No GPU was lent to this task."
        [tim-gcn-cmu]="Trained by \`benches/train_shortterm_models.sh b\` in two legs (10 epochs, then resumed to 30), with humomo's \`Dropout\` throughout. No GPU was lent to this task."
    )
    for name in "${@:2}"; do
        data="$DATA/h36m"
        [[ $name == *cmu* ]] && data="$DATA/cmu"
        "$PY" -m humomo.train export --checkpoint "$RUNS/$name/best.pt" --out "$out/$name.onnx" --name "$name" --max-mb 20
        "$PY" -m humomo.train card --model "$out/$name.onnx" --run "$RUNS/$name" --data "$data" --note "${note[$name]}"
    done
    ;;
*)
    echo "usage: $0 a|b|ship NAME..." >&2
    exit 2
    ;;
esac
