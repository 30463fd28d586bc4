"""A training set of two densities: scenes 0-199 of A and 200-399 of B
(two `train` folders of tools/mkdata.sh, 400 decoupled scenes each) in a
new dataset folder OUT, with image and annotation ids numbered afresh.
The shipped T-screw model's training set (docs/experiments.md, session 46):
    python3 tools/mixtrain.py /tmp/t-screw/train /tmp/dense/t-screw/train /tmp/mixd/t-screw/train
Usage: python3 tools/mixtrain.py A B OUT"""
import json
import os
import shutil
import sys

if len(sys.argv) != 4:
    sys.exit(__doc__.splitlines()[-1])
a, b, out = sys.argv[1:4]
if os.path.exists(out):
    sys.exit(f"{out}: already exists")
# Everything is checked before anything is written.
merged = {"images": [], "annotations": [], "categories": None}
copies = []
for src, lo, hi in [(a, 0, 200), (b, 200, 400)]:
    try:
        d = json.load(open(src + "/annotations.json"))
    except (OSError, ValueError) as e:
        sys.exit(f"{src}/annotations.json: {e}")
    if merged["categories"] not in (None, d["categories"]):
        sys.exit(f"{src}: categories differ from {a}'s")
    merged["categories"] = d["categories"]
    if len(d["images"]) < hi:
        sys.exit(f"{src}: {len(d['images'])} scenes, {hi} needed")
    new_id = {}
    for im in d["images"][lo:hi]:
        new_id[im["id"]] = len(merged["images"]) + 1
        merged["images"].append(dict(im, id=new_id[im["id"]]))
        copies.append(f"{src}/images/{im['file_name']}")
    for an in d["annotations"]:
        if an["image_id"] in new_id:
            n = len(merged["annotations"]) + 1
            merged["annotations"].append(dict(an, id=n, image_id=new_id[an["image_id"]]))
names = [im["file_name"] for im in merged["images"]]
if len(set(names)) != len(names):
    sys.exit("two scenes share a file name")
missing = [p for p in copies if not os.path.isfile(p)]
if missing:
    sys.exit(f"{missing[0]}: no such image ({len(missing)} missing)")
# Written beside OUT, then renamed: no half-written dataset.
tmp = out + ".tmp"
shutil.rmtree(tmp, ignore_errors=True)
os.makedirs(tmp + "/images")
for path, name in zip(copies, names):
    shutil.copy(path, f"{tmp}/images/{name}")
with open(tmp + "/annotations.json", "w") as f:
    json.dump(merged, f)
os.rename(tmp, out)
print(len(merged["images"]), "scenes,", len(merged["annotations"]), "annotations")
