"""Looks into the misses of a `partseg segment` result: true instances with no detection at mask IoU 0.5.

  misses.py crops DATA RESULTS OUT.png [VMAX]   crops of the missed instances under VMAX visible (default 0.5):
      the image in grey, the true visible mask's edge green, the best detection's red, the other true masks' blue
  misses.py pieces DATA RESULTS                 per visible band, found and missed instances, how many have a
      visible mask in two or more pieces (8-connected, 20 px or more) and how many a largest piece under half
      the mask (no one piece can then reach IoU 0.5)

Needs numpy, Pillow, pycocotools and (for pieces) scipy.
"""
import json
import sys

import numpy as np
from PIL import Image
from pycocotools import mask as M

BANDS = [0, 0.3, 0.5, 0.7, 0.9, 1.01]


def load(data, res):
    """The ground truth, and each image's detected masks."""
    gt = json.load(open(f"{data}/annotations.json"))
    byname = {i["file_name"]: i for i in gt["images"]}
    dets = {}
    for d in json.load(open(res)):
        iid = byname[d["file_name"]]["id"] if "file_name" in d else d["image_id"]
        dets.setdefault(iid, []).append(M.decode(d["segmentation"]).astype(bool))
    return gt, dets


def best_iou(m, dets):
    """The best IoU of mask `m` among `dets`, and that detection (None without any)."""
    ious = [(m & d).sum() / max((m | d).sum(), 1) for d in dets]
    if not ious:
        return 0.0, None
    k = int(np.argmax(ious))
    return ious[k], dets[k]


def edge(m):
    e = m.copy()
    e[1:-1, 1:-1] &= ~(m[:-2, 1:-1] & m[2:, 1:-1] & m[1:-1, :-2] & m[1:-1, 2:])
    return e


def crops(data, res, out, vmax=0.5):
    gt, dets = load(data, res)
    tiles = []
    for im in gt["images"]:
        anns = [a for a in gt["annotations"] if a["image_id"] == im["id"] and not a["iscrowd"]]
        grey = np.array(Image.open(f"{data}/images/{im['file_name']}").convert("L"))
        masks = [M.decode(a["segmentation"]).astype(bool) for a in anns]
        for a, m in zip(anns, masks):
            if a.get("visible_fraction", 1) >= vmax:
                continue
            iou, best = best_iou(m, dets.get(im["id"], []))
            if iou >= 0.5:
                continue
            ys, xs = np.nonzero(m)
            cy, cx, r = int(ys.mean()), int(xs.mean()), 60
            rgb = np.stack([grey] * 3, -1) // 2
            for o in masks:
                rgb[edge(o)] = (60, 60, 255)
            if best is not None:
                rgb[edge(best)] = (255, 40, 40)
            rgb[edge(m)] = (40, 255, 40)
            pad = np.pad(rgb, ((r, r), (r, r), (0, 0)))
            tiles.append((pad[cy:cy + 2 * r, cx:cx + 2 * r], iou, a.get("visible_fraction")))
    print(len(tiles), "misses (visible:best IoU):", ", ".join(f"{v:.2f}:{i:.2f}" for _, i, v in tiles[:16]))
    tiles, cols = tiles[:16], 4
    rows = (len(tiles) + cols - 1) // cols
    sheet = np.zeros((rows * 120, cols * 120, 3), np.uint8)
    for k, (t, _, _) in enumerate(tiles):
        sheet[(k // cols) * 120:(k // cols + 1) * 120, (k % cols) * 120:(k % cols + 1) * 120] = t
    Image.fromarray(sheet).resize((cols * 240, rows * 240), Image.NEAREST).save(out)


def pieces(data, res):
    from scipy import ndimage

    gt, dets = load(data, res)
    # per band, [found][in pieces, largest piece under half, all]
    counts = {}
    for a in gt["annotations"]:
        if a["iscrowd"]:
            continue
        m = M.decode(a["segmentation"]).astype(bool)
        lab, _ = ndimage.label(m, structure=np.ones((3, 3)))
        sizes = np.bincount(lab.ravel())[1:]
        found = int(best_iou(m, dets.get(a["image_id"], []))[0] >= 0.5)
        band = next(i for i in range(5) if a["visible_fraction"] < BANDS[i + 1])
        c = counts.setdefault(band, [[0, 0, 0], [0, 0, 0]])[found]
        c[0] += (sizes >= 20).sum() >= 2
        c[1] += sizes.max() * 2 < m.sum()
        c[2] += 1
    for b in sorted(counts):
        (mp, mh, mn), (fp, fh, fn) = counts[b]
        print(f"visible {BANDS[b]}-{min(BANDS[b + 1], 1)}: missed {mn} ({mp} in pieces, {mh} largest under half), "
              f"found {fn} ({fp} in pieces, {fh} largest under half)")


if __name__ == "__main__":
    cmd, args = sys.argv[1], sys.argv[2:]
    if cmd == "crops":
        crops(*args[:3], *(float(v) for v in args[3:]))
    elif cmd == "pieces":
        pieces(*args)
    else:
        sys.exit(__doc__)
