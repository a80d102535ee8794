#!/usr/bin/env bash
# Issue 12: the short-term second pass on a 2-core CPU. Two lanes of one thread each, side by side
# (benches/tim_gcn_throughput.py: bf16 autocast at 1 thread gives 151 windows/s, two such lanes 302,
# one lane of 2 threads 180-229).
#
#   bash benches/train_shortterm_v2.sh compare-a   # fp32, recipe schedule, 4000 steps
#   bash benches/train_shortterm_v2.sh compare-b   # bf16, recipe schedule, 4000 steps; then bf16 cosine, 4000 steps
#   bash benches/train_shortterm_v2.sh short       # TIM-GCN H3.6M 10 -> 10, PREC_TIM, cosine over EPOCHS_SHORT x 250 steps
#   bash benches/train_shortterm_v2.sh long        # TIM-GCN H3.6M 10 -> 25, PREC_TIM, cosine over EPOCHS_LONG x 250 steps
#   bash benches/train_shortterm_v2.sh cmu         # TIM-GCN CMU 10 -> 25, PREC_TIM, cosine over EPOCHS_CMU x 250 steps
#   bash benches/train_shortterm_v2.sh simlpe      # siMLPe H3.6M 50 -> 10, PREC_SIMLPE, cosine over EPOCHS_SIMLPE x 100 steps of 256
#   bash benches/train_shortterm_v2.sh ship NAME... # export RUNS/NAME/best.pt to python/humomo/models_onnx/NAME.onnx + card
#
# Runs live in RUNS (default ~/.cache/humomo/runs: outside the work tree, at a path the training
# command prints). Every lane is a piece of at most PIECE_MINUTES (default 150 = 2.5 h): re-running
# the same lane continues its run where the last piece stopped (the checkpoint records each piece).
# Epochs are 250 steps of 16 windows, validation on 512 windows (S11, or CMU files _5).
# Environment: DATA (default ../shared/data), RUNS, PY (default .venv/bin/python), PIECE_MINUTES,
# EPOCHS_SHORT (default 160), EPOCHS_LONG (default 120), EPOCHS_CMU (default 120), EPOCHS_SIMLPE
# (default 60), PREC_SIMLPE (default --bf16; empty for fp32), PREC_TIM (the TIM-GCN lanes' precision:
# default --bf16 where the CPU runs bf16 natively (AVX512-BF16 / AMX), else empty = fp32, since bf16
# autocast is ~14x slower on an AVX2-only CPU; a run keeps the precision it started with).
set -euo pipefail
DATA=${DATA:-../shared/data}
RUNS=${RUNS:-$HOME/.cache/humomo/runs}
PY=${PY:-.venv/bin/python}
PIECE_MINUTES=${PIECE_MINUTES:-150}
COMMON=(--seed 0 --threads 1 --max-val-windows 512 --checkpoint-every 50 --no-progress
        --runs-dir "$RUNS" --max-minutes "$PIECE_MINUTES")
STEPS=(--steps-per-epoch 250 --batch-size 16)
tim_short=(--model tim-gcn --data "$DATA/h36m" --output-n 10 "${STEPS[@]}")
tim_long=(--model tim-gcn --data "$DATA/h36m" --output-n 25 "${STEPS[@]}")
tim_cmu=(--model tim-gcn --dataset cmu --data "$DATA/cmu" --output-n 25 --val-stride 2 "${STEPS[@]}")
simlpe=(--model simlpe --data "$DATA/h36m" --output-n 10 --steps-per-epoch 100 --batch-size 256)
PREC_SIMLPE=${PREC_SIMLPE---bf16}
PREC_TIM=${PREC_TIM-$("$PY" -c 'from humomo._machine import bf16_is_native; print("--bf16" if bf16_is_native() else "")')}

train() {  # train NAME ARGS...: create or continue RUNS/NAME
    local name=$1
    shift
    mkdir -p "$RUNS"
    echo "== $name ($(date -u +%H:%M:%S))"
    "$PY" -m humomo train shortterm "$@" --name "$name" "${COMMON[@]}" >>"$RUNS/$name.log" 2>&1
}

case "${1:-}" in
compare-a)
    train cmp-fp32-step "${tim_short[@]}" --epochs 16 --no-eval
    ;;
compare-b)
    train cmp-bf16-step "${tim_short[@]}" --epochs 16 --bf16 --no-eval
    train cmp-bf16-cosine "${tim_short[@]}" --epochs 16 --bf16 --schedule cosine --warmup-steps 250 --no-eval
    ;;
short)
    # shellcheck disable=SC2086
    train tim-gcn-h36m-short "${tim_short[@]}" --epochs "${EPOCHS_SHORT:-160}" $PREC_TIM --schedule cosine --warmup-steps 500
    ;;
long)
    # shellcheck disable=SC2086
    train tim-gcn-h36m-long "${tim_long[@]}" --epochs "${EPOCHS_LONG:-120}" $PREC_TIM --schedule cosine --warmup-steps 500
    ;;
cmu)
    # shellcheck disable=SC2086
    train tim-gcn-cmu "${tim_cmu[@]}" --epochs "${EPOCHS_CMU:-120}" $PREC_TIM --schedule cosine --warmup-steps 500
    ;;
simlpe)
    # shellcheck disable=SC2086
    train simlpe-h36m-short "${simlpe[@]}" --epochs "${EPOCHS_SIMLPE:-60}" $PREC_SIMLPE --schedule cosine --warmup-steps 200
    ;;
ship)
    out=python/humomo/models_onnx
    for name in "${@:2}"; do
        data="$DATA/h36m"
        [[ $name == *cmu* ]] && data="$DATA/cmu"
        note="Trained by \`benches/train_shortterm_v2.sh\` (issue 12): one thread, the schedule annealed within the run (below), run folder \`$RUNS/$name\`. No GPU was lent to this task."
        [[ $name == simlpe* ]] && note="A peer, shipped as the best model trained here. $note"
        "$PY" -m humomo.train export --checkpoint "$RUNS/$name/best.pt" --out "$out/$name.onnx" --name "$name" --max-mb 20
        "$PY" -m humomo.train card --model "$out/$name.onnx" --run "$RUNS/$name" --data "$data" --note "$note"
    done
    ;;
*)
    echo "usage: $0 compare-a|compare-b|short|long|cmu|simlpe|ship NAME..." >&2
    exit 2
    ;;
esac
