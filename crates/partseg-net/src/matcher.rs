//! Anchor/proposal ↔ ground-truth matching by rotated IoU and balanced
//! sampling of the matched set (detectron2's `Matcher` and
//! `subsample_labels`).

use partseg_core::rbox::{iou, BoundsGrid, PreparedBox, RBox};
use rand::seq::SliceRandom;
use rand::Rng;
use rayon::prelude::*;

/// What a box is trained as.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Label {
    /// Background.
    Negative,
    /// Between the thresholds: not trained.
    Ignore,
    /// Foreground, matched to ground truth `i`.
    Positive(usize),
}

/// Labels `boxes` against `gts`: best IoU ≥ `hi` → positive, < `lo` →
/// negative, else ignored. With `low_quality`, every ground truth also
/// claims the boxes that reach its highest IoU (so thin parts that no
/// anchor overlaps well still get a positive).
///
/// Exact IoUs (polygon clipping) are computed only where they can matter:
/// for pairs whose IoU bounds may reach `lo` ([`PreparedBox::may_reach`]),
/// and, for the few ground truths that no box reaches `lo` with, for all
/// their overlapping boxes. The labels are those of computing every IoU.
pub fn match_boxes(
    boxes: &[RBox],
    gts: &[RBox],
    hi: f64,
    lo: f64,
    low_quality: bool,
) -> Vec<Label> {
    if gts.is_empty() {
        return vec![Label::Negative; boxes.len()];
    }
    let gf: Vec<PreparedBox> = gts.iter().map(PreparedBox::new).collect();
    let mut grid = BoundsGrid::new(&gf, GRID_CELL);
    for (j, g) in gf.iter().enumerate() {
        grid.insert(j, g);
    }
    // Per box: the (gt, IoU) pairs with IoU ≥ lo (and > 0).
    let pairs: Vec<Vec<(usize, f64)>> = boxes
        .par_iter()
        .enumerate()
        .map_init(
            || vec![usize::MAX; gts.len()],
            |seen, (i, b)| {
                let f = PreparedBox::new(b);
                let mut out = Vec::new();
                for j in grid.near(&f) {
                    // One look per (box, gt) pair: `seen[j]` is the last
                    // box that looked at gt j.
                    if seen[j] == i {
                        continue;
                    }
                    seen[j] = i;
                    if f.may_reach(&gf[j], lo) {
                        let v = iou(b, &gts[j]);
                        if v > 0.0 && v >= lo {
                            out.push((j, v));
                        }
                    }
                }
                out
            },
        )
        .collect();
    let mut labels: Vec<Label> = pairs
        .iter()
        .map(|ps| threshold(ps.iter().cloned(), hi, lo))
        .collect();
    if low_quality {
        let mut top = vec![0.0f64; gts.len()];
        for ps in &pairs {
            for &(j, v) in ps {
                top[j] = top[j].max(v);
            }
        }
        for (k, ps) in pairs.iter().enumerate() {
            for &(j, v) in ps {
                if v >= top[j] - 1e-9 {
                    labels[k] = Label::Positive(j);
                }
            }
        }
        for j in (0..gts.len()).filter(|&j| top[j] < lo) {
            claim_best(boxes, &gts[j], j, &mut labels);
        }
    }
    labels
}

/// Cell side (pixels) of the grid the ground truths are filed on: a box
/// looks only at the ground truths of the cells its bounds touch.
const GRID_CELL: f64 = 16.0;

/// The label of a box from its (ground truth, IoU) pairs: the best IoU
/// against the thresholds.
fn threshold(pairs: impl Iterator<Item = (usize, f64)>, hi: f64, lo: f64) -> Label {
    let (j, v) = pairs.fold((0, 0.0), |acc, x| if x.1 > acc.1 { x } else { acc });
    if v >= hi {
        Label::Positive(j)
    } else if v < lo {
        Label::Negative
    } else {
        Label::Ignore
    }
}

/// Marks the boxes with the highest IoU > 0 with ground truth `j` as its
/// positives. Clips only the boxes whose circumscribed circle meets the
/// ground truth's: the others cannot overlap it.
fn claim_best(boxes: &[RBox], gt: &RBox, j: usize, labels: &mut [Label]) {
    let radius = |b: &RBox| 0.5 * b.w.hypot(b.h);
    let gt_radius = radius(gt);
    let ious: Vec<f64> = boxes
        .par_iter()
        .map(|b| {
            if (b.cx - gt.cx).hypot(b.cy - gt.cy) <= radius(b) + gt_radius {
                iou(b, gt)
            } else {
                0.0
            }
        })
        .collect();
    let top = ious.iter().cloned().fold(0.0, f64::max);
    if top <= 0.0 {
        return;
    }
    for (k, &v) in ious.iter().enumerate() {
        if v >= top - 1e-9 {
            labels[k] = Label::Positive(j);
        }
    }
}

/// Picks at most `total` labelled boxes, at most `total · pos_fraction`
/// of them positive, the rest negatives; returns (positive indices,
/// negative indices).
pub fn sample(
    labels: &[Label],
    total: usize,
    pos_fraction: f64,
    rng: &mut impl Rng,
) -> (Vec<usize>, Vec<usize>) {
    let mut pos: Vec<usize> = (0..labels.len())
        .filter(|&i| matches!(labels[i], Label::Positive(_)))
        .collect();
    let mut neg: Vec<usize> = (0..labels.len())
        .filter(|&i| labels[i] == Label::Negative)
        .collect();
    pos.shuffle(rng);
    neg.shuffle(rng);
    pos.truncate(((total as f64) * pos_fraction) as usize);
    neg.truncate(total - pos.len());
    (pos, neg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn thresholds_and_low_quality_matches() {
        let gt = [RBox::new(50.0, 50.0, 40.0, 10.0, 30.0)];
        let boxes = [
            RBox::new(50.0, 50.0, 40.0, 10.0, 30.0),  // IoU 1
            RBox::new(52.0, 50.0, 40.0, 10.0, 30.0),  // high
            RBox::new(50.0, 50.0, 40.0, 10.0, 120.0), // crossing: low
            RBox::new(200.0, 50.0, 40.0, 10.0, 30.0), // far
        ];
        let l = match_boxes(&boxes, &gt, 0.7, 0.3, false);
        assert_eq!(l[0], Label::Positive(0));
        assert_eq!(l[1], Label::Positive(0));
        assert_eq!(l[2], Label::Negative);
        assert_eq!(l[3], Label::Negative);
        // Only poor boxes: the best one becomes positive with low_quality.
        let poor = [boxes[2], boxes[3]];
        assert_eq!(match_boxes(&poor, &gt, 0.7, 0.3, false)[0], Label::Negative);
        assert_eq!(
            match_boxes(&poor, &gt, 0.7, 0.3, true)[0],
            Label::Positive(0)
        );
        assert_eq!(match_boxes(&poor, &gt, 0.7, 0.3, true)[1], Label::Negative);
    }

    /// Every IoU computed, the rule of the docs: the reference the
    /// bounded matcher must agree with.
    fn brute_force(boxes: &[RBox], gts: &[RBox], hi: f64, lo: f64) -> Vec<Label> {
        let ious: Vec<Vec<f64>> = boxes
            .iter()
            .map(|b| gts.iter().map(|g| iou(b, g)).collect())
            .collect();
        let mut labels: Vec<Label> = ious
            .iter()
            .map(|row| threshold(row.iter().cloned().enumerate(), hi, lo))
            .collect();
        for j in 0..gts.len() {
            let top = ious.iter().map(|r| r[j]).fold(0.0, f64::max);
            for (k, r) in ious.iter().enumerate() {
                if top > 0.0 && r[j] >= top - 1e-9 {
                    labels[k] = Label::Positive(j);
                }
            }
        }
        labels
    }

    #[test]
    fn bounded_matching_agrees_with_every_iou_computed() {
        use rand::Rng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let rbox = |rng: &mut rand_chacha::ChaCha8Rng, s: f64| {
            RBox::new(
                rng.gen_range(0.0..120.0),
                rng.gen_range(0.0..120.0),
                rng.gen_range(2.0..s),
                rng.gen_range(2.0..s / 3.0),
                rng.gen_range(-90.0..90.0),
            )
        };
        for trial in 0..20 {
            let gts: Vec<RBox> = (0..8).map(|_| rbox(&mut rng, 60.0)).collect();
            let boxes: Vec<RBox> = (0..400).map(|_| rbox(&mut rng, 90.0)).collect();
            assert_eq!(
                match_boxes(&boxes, &gts, 0.6, 0.3, true),
                brute_force(&boxes, &gts, 0.6, 0.3),
                "trial {trial}"
            );
        }
    }

    #[test]
    fn sampling_respects_the_budget_and_fraction() {
        let mut labels = vec![Label::Negative; 100];
        for l in labels.iter_mut().take(40) {
            *l = Label::Positive(0);
        }
        labels[99] = Label::Ignore;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let (p, n) = sample(&labels, 32, 0.25, &mut rng);
        assert_eq!((p.len(), n.len()), (8, 24));
        assert!(p.iter().all(|&i| i < 40) && n.iter().all(|&i| (40..99).contains(&i)));
        let (p, n) = sample(&labels[30..], 32, 0.5, &mut rng);
        assert_eq!((p.len(), n.len()), (10, 22));
    }
}
