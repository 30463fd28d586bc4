# miss_pieces.py DATA RESULTS: true instances by visible band, found or missed at IoU 0.5, and how many of each have a
# visible mask in two or more pieces (8-connected, pieces of 20 px or more), and how many whose largest piece is under
# half the visible mask (one piece alone cannot then reach IoU 0.5).
import json, sys, numpy as np
from pycocotools import mask as M
from scipy import ndimage
data, res = sys.argv[1:3]
gt = json.load(open(f"{data}/annotations.json")); dets = json.load(open(res))
byname = {i["file_name"]: i for i in gt["images"]}
D = {}
for d in dets:
    iid = byname[d["file_name"]]["id"] if "file_name" in d else d["image_id"]
    D.setdefault(iid, []).append(M.decode(d["segmentation"]).astype(bool))
bands = [0, 0.3, 0.5, 0.7, 0.9, 1.01]; c = {}
for a in gt["annotations"]:
    if a["iscrowd"]: continue
    m = M.decode(a["segmentation"]).astype(bool)
    lab, n = ndimage.label(m, structure=np.ones((3, 3)))
    sizes = np.bincount(lab.ravel())[1:]; split = (sizes >= 20).sum() >= 2; small = sizes.max() * 2 < m.sum()
    ious = [(m & d).sum() / max((m | d).sum(), 1) for d in D.get(a["image_id"], [])]
    found = bool(ious) and max(ious) >= 0.5
    b = next(i for i in range(5) if a["visible_fraction"] < bands[i + 1])
    k = c.setdefault(b, [0, 0, 0, 0, 0, 0]); k[2 * found + split] += 1; k[4 + found] += small
for b in sorted(c):
    ms, mp, fs, fp = c[b][0], c[b][1], c[b][2], c[b][3]
    print(f"visible {bands[b]}-{min(bands[b+1],1)}: missed {ms+mp} ({mp} in pieces, {c[b][4]} largest under half), found {fs+fp} ({fp} in pieces, {c[b][5]} largest under half)")
