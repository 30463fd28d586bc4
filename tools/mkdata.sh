#!/usr/bin/env bash
# The data sets of docs/experiments.md for one catalog object, or `mix` for the
# six in mixed bins, under ROOT/OBJ (ROOT defaults to /tmp):
#   train  400 scenes, 20-60 objects (TRAIN_PER_SCENE), seed 7 (decoupled)
#   val     12 scenes, 40-80, seed 1007          (decoupled; train --val)
#   val40   40 scenes, 40-80, seed 1023          (decoupled; tune --data)
#   test    10 scenes (mix: 12), 40-80, seed 1011 (mix: 1013)
#   fresh   20 scenes, 40-80, seed 1019
# TAU sets decouple's --tau-factor (its default, the paper's 0.2, when unset),
# ELONG its --max-elongation (off when unset).
# Usage: [TRAIN_PER_SCENE=A-B] [TAU=F] [ELONG=R] P=path/to/partseg tools/mkdata.sh OBJ [ROOT]
set -euo pipefail
P=${P:-target/release/partseg}
obj=${1:?usage: tools/mkdata.sh OBJ [ROOT]}
out=${2:-/tmp}/$obj
if [ "$obj" = mix ]; then
    sel=(--objects t-screw,wrench,tri-sleeve,l-connector,valve,handle --mixed)
    test_set=(--scenes 12 --seed 1013)
else
    sel=(--objects "$obj")
    test_set=(--scenes 10 --seed 1011)
fi
"$P" synth "${sel[@]}" --scenes 400 --per-scene "${TRAIN_PER_SCENE:-20-60}" --seed 7 --out "$out/train"
"$P" synth "${sel[@]}" --scenes 12 --per-scene 40-80 --seed 1007 --out "$out/val"
"$P" synth "${sel[@]}" --scenes 40 --per-scene 40-80 --seed 1023 --out "$out/val40"
"$P" synth "${sel[@]}" "${test_set[@]}" --per-scene 40-80 --out "$out/test"
"$P" synth "${sel[@]}" --scenes 20 --per-scene 40-80 --seed 1019 --out "$out/fresh"
dec=()
[ -z "${TAU:-}" ] || dec=(--tau-factor "$TAU")
[ -z "${ELONG:-}" ] || dec+=(--max-elongation "$ELONG")
for d in train val val40; do "$P" decouple --data "$out/$d" "${dec[@]}"; done
