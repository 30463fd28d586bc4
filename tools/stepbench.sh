#!/usr/bin/env bash
# Seconds for N training steps resumed from a checkpoint, two binaries in
# turn (ROUNDS rounds), each from a fresh copy of the checkpoint (process
# start and data loading included); then whether the two binaries' weights
# are the same (safetensors data, not the header's key order).
# Usage: tools/stepbench.sh BIN_A BIN_B CKPT DATA [N [ROUNDS]]
set -euo pipefail
a=${1:?usage: tools/stepbench.sh BIN_A BIN_B CKPT DATA [N [ROUNDS]]} b=${2:?BIN_B missing}
ckpt=${3:?CKPT missing} data=${4:?DATA missing} n=${5:-150} rounds=${6:-2}
step=$(grep -o '"step":[0-9]*' "$ckpt/model.json" | cut -d: -f2)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for round in $(seq "$rounds"); do
    for k in a b; do
        bin=$a; [ $k = b ] && bin=$b
        rm -rf "$work/$k" && cp -r "$ckpt" "$work/$k" && rm -rf "$work/$k/best"
        s=$(date +%s.%N)
        "$bin" train --data "$data" --steps $((step + n)) --minutes 100000 --resume "$work/$k" --out "$work/$k" > "$work/$k.log" 2>&1
        echo "round $round $bin: $(echo "$(date +%s.%N) - $s" | bc) s"
    done
done
python3 - "$work/a/weights.safetensors" "$work/b/weights.safetensors" <<'PY'
import json, struct, sys
def tensors(p):
    b = open(p, 'rb').read(); n = struct.unpack('<Q', b[:8])[0]
    h = json.loads(b[8:8 + n]); d = b[8 + n:]
    return {k: d[slice(*v['data_offsets'])] for k, v in h.items() if k != '__metadata__'}
print('same weights' if tensors(sys.argv[1]) == tensors(sys.argv[2]) else 'weights differ')
PY
