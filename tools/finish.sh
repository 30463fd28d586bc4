#!/usr/bin/env bash
# After a 60-minute run: tunes RUN/best on ROOT/OBJ/val40 (tools/mkdata.sh),
# copies it with 16-bit weights to RUN/small (both skipped when RUN/small
# exists), and scores RUN/small and the
# shipped model on val40, test and fresh, AP50 / AP75 / mIoU, one line a set.
# The shipping rule of docs/experiments.md reads the val40 lines (AP50 + AP75).
# Usage: P=path/to/partseg tools/finish.sh RUN OBJ SHIPPED [ROOT]
set -euo pipefail
P=${P:-target/release/partseg}
run=$1 obj=$2 shipped=$3
data=${4:-/tmp}/$obj
objects=()
[ "$obj" = mix ] || objects=(--objects "$obj")
if [ ! -d "$run/small" ]; then # a rerun only scores again
    "$P" tune --model "$run/best" --data "$data/val40" "${objects[@]}"
    "$P" compact --model "$run/best" --out "$run/small"
fi
score() { # MODEL SET NAME: segments SET with MODEL and prints its summary
    local seg=$run/eval/$3-$2
    "$P" segment --model "$1" "$data/$2/images" --out "$seg" > /dev/null
    "$P" eval --gt "$data/$2" --pred "$seg/results.json" --json "$seg/summary.json" > /dev/null
    python3 -c 'import json, sys; s = json.load(open(sys.argv[1]))
print("%8s %6s  %.3f / %.3f / %.3f" % (sys.argv[2], sys.argv[3], s["AP50"], s["AP75"], s["mIoU"]))' \
        "$seg/summary.json" "$2" "$3"
}
for set in val40 test fresh; do
    score "$run/small" "$set" new
    score "$shipped" "$set" old
done
