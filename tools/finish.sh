#!/usr/bin/env bash
# After a 60-minute run: tunes RUN/best on ROOT/OBJ/val40 (tools/mkdata.sh)
# twice (the second from the first's settings: each of tune's stages is chosen
# at the earlier ones', and the halved-grip handle of session 65 gained
# 0.017 / 0.072 AP50 / AP75 from the second) and copies it with 16-bit
# weights to RUN/small (both skipped when RUN/small exists), then scores
# RUN/small and the shipped model on val40, test and fresh: `eval`'s average
# line (AP50, AP75, AP, mIoU), one a set and model.
# The shipping rule of docs/experiments.md reads the val40 lines (AP50 + AP75).
# FROM=last tunes the run's last save (copied to RUN/last) instead of RUN/best,
# whose choice by validation AP50 at training's ε can miss (session 64).
# Usage: [FROM=last] P=path/to/partseg tools/finish.sh RUN OBJ SHIPPED [ROOT]
set -euo pipefail
P=${P:-target/release/partseg}
run=${1:?usage: tools/finish.sh RUN OBJ SHIPPED [ROOT]} obj=${2:?OBJ missing} shipped=${3:?SHIPPED missing}
data=${4:-/tmp}/$obj
objects=()
[ "$obj" = mix ] || objects=(--objects "$obj")
from=$run/best
if [ "${FROM:-best}" = last ]; then
    from=$run/last
    [ -d "$from" ] || { mkdir "$from" && cp "$run/model.json" "$run/weights.safetensors" "$from/"; }
fi
if [ ! -d "$run/small" ]; then # a rerun only scores again
    for _ in 1 2; do "$P" tune --model "$from" --data "$data/val40" "${objects[@]}"; done
    "$P" compact --model "$from" --out "$run/small"
fi
score() { # MODEL SET NAME: segments SET with MODEL and prints eval's average
    local seg=$run/eval/$3-$2
    "$P" segment --model "$1" "$data/$2/images" --out "$seg" > /dev/null
    "$P" eval --gt "$data/$2" --pred "$seg/results.json" > "$seg/eval.txt"
    printf '%8s %6s  %s\n' "$2" "$3" "$(tail -n 1 "$seg/eval.txt")"
}
for set in val40 test fresh; do
    score "$run/small" "$set" new
    score "$shipped" "$set" old
done
