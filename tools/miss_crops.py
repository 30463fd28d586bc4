# miss_crops.py DATA RESULTS OUT.png [VMAX]: crops of true instances (visible < VMAX) with no detection at IoU 0.5:
# the image in grey, the true visible mask's edge green, the best detection's red, the other true masks' edges blue.
import json, sys, numpy as np
from PIL import Image
from pycocotools import mask as M
data, res, out = sys.argv[1:4]; vmax = float(sys.argv[4]) if len(sys.argv) > 4 else 0.5
gt = json.load(open(f"{data}/annotations.json")); dets = json.load(open(res))
byname = {i["file_name"]: i for i in gt["images"]}
D = {}
for d in dets:
    iid = byname[d["file_name"]]["id"] if "file_name" in d else d["image_id"]
    D.setdefault(iid, []).append(M.decode(d["segmentation"]).astype(bool))
def edge(m):
    e = m.copy(); e[1:-1, 1:-1] &= ~(m[:-2, 1:-1] & m[2:, 1:-1] & m[1:-1, :-2] & m[1:-1, 2:]); return e
tiles = []
for im in gt["images"]:
    anns = [a for a in gt["annotations"] if a["image_id"] == im["id"] and not a["iscrowd"]]
    g = np.array(Image.open(f"{data}/images/{im['file_name']}").convert("L"))
    masks = [M.decode(a["segmentation"]).astype(bool) for a in anns]
    for a, m in zip(anns, masks):
        if a.get("visible_fraction", 1) >= vmax: continue
        ious = [(m & d).sum() / max((m | d).sum(), 1) for d in D.get(im["id"], [])]
        if ious and max(ious) >= 0.5: continue
        best = D[im["id"]][int(np.argmax(ious))] if ious else np.zeros_like(m)
        ys, xs = np.nonzero(m); cy, cx = int(ys.mean()), int(xs.mean()); r = 60
        rgb = np.stack([g] * 3, -1).astype(np.uint8) // 2
        for o in masks: rgb[edge(o)] = (60, 60, 255)
        rgb[edge(best)] = (255, 40, 40); rgb[edge(m)] = (40, 255, 40)
        pad = np.pad(rgb, ((r, r), (r, r), (0, 0)))
        tiles.append((pad[cy:cy + 2 * r, cx:cx + 2 * r], max(ious) if ious else 0, a.get("visible_fraction")))
print(len(tiles), "misses;", ", ".join(f"{t[2]:.2f}:{t[1]:.2f}" for t in tiles[:16]))
tiles = tiles[:16]; cols = 4; rows = (len(tiles) + cols - 1) // cols
sheet = np.zeros((rows * 120, cols * 120, 3), np.uint8)
for k, (t, _, _) in enumerate(tiles): sheet[(k // cols) * 120:(k // cols + 1) * 120, (k % cols) * 120:(k % cols + 1) * 120] = t
Image.fromarray(sheet).resize((cols * 240, rows * 240), Image.NEAREST).save(out)
