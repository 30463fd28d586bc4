//! Anchor/proposal ↔ ground-truth matching by rotated IoU and balanced
//! sampling of the matched set (detectron2's `Matcher` and
//! `subsample_labels`).

use crate::anchors::AnchorLattice;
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
/// negative, else ignored; a box that two ground truths reach equally goes
/// to the first (the RoI head's rule; anchors also take low-quality
/// matches, [`match_anchors`]).
///
/// Exact IoUs (polygon clipping) are computed only for pairs whose IoU
/// bounds may reach `lo` ([`PreparedBox::may_reach`]). The labels are those
/// of computing every IoU.
pub fn match_boxes(boxes: &[RBox], gts: &[RBox], hi: f64, lo: f64) -> Vec<Label> {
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
    let mut per_gt = vec![Vec::new(); gts.len()];
    for (i, ps) in pairs.iter().enumerate() {
        for &(j, v) in ps {
            per_gt[j].push((i, v));
        }
    }
    labels(boxes.len(), gts, per_gt, hi, lo, None::<fn(&RBox) -> _>)
}

/// [`match_boxes`] of the anchors of `lattice` with low-quality matches
/// (the RPN's rule): every ground truth also claims the anchors that reach
/// its highest IoU, in ground-truth order, so thin parts that no anchor
/// overlaps well still get a positive. Found from the ground truths' side:
/// each looks only at the anchors of kinds whose area may reach `lo` and
/// whose bounds may meet its own ([`AnchorLattice::near`]), a few thousand
/// of the tens of thousands, and, when none reaches `lo`, at every anchor
/// whose bounds meet its own.
pub fn match_anchors(lattice: &AnchorLattice, gts: &[RBox], hi: f64, lo: f64) -> Vec<Label> {
    let anchors = lattice.boxes();
    let per_gt: Vec<Vec<(usize, f64)>> = gts
        .par_iter()
        .map(|g| {
            let pg = PreparedBox::new(g);
            let mut out = Vec::new();
            let area_reaches = |a: &PreparedBox| a.areas_may_reach(&pg, lo);
            lattice.near(&g.bounds(), area_reaches, |k, a| {
                if a.may_reach(&pg, lo) {
                    let v = iou(&anchors[k], g);
                    if v > 0.0 && v >= lo {
                        out.push((k, v));
                    }
                }
            });
            out
        })
        .collect();
    let overlaps = |g: &RBox| {
        let mut out = Vec::new();
        lattice.near(
            &g.bounds(),
            |_| true,
            |k, _| {
                out.push((k, iou(&anchors[k], g)));
            },
        );
        out
    };
    labels(anchors.len(), gts, per_gt, hi, lo, Some(overlaps))
}

/// Cell side (pixels) of the grid the ground truths are filed on: a box
/// looks only at the ground truths of the cells its bounds touch.
const GRID_CELL: f64 = 16.0;

/// The labels of `n` boxes from each ground truth's (box, IoU) pairs with
/// IoU ≥ `lo` (and > 0), in any order within a ground truth. With
/// `overlaps` (every box with an IoU > 0 with a ground truth, a superset
/// allowed), the low-quality claims: ground truths that no box reaches `lo`
/// with look at those.
fn labels(
    n: usize,
    gts: &[RBox],
    per_gt: Vec<Vec<(usize, f64)>>,
    hi: f64,
    lo: f64,
    overlaps: Option<impl Fn(&RBox) -> Vec<(usize, f64)> + Sync>,
) -> Vec<Label> {
    if gts.is_empty() {
        return vec![Label::Negative; n];
    }
    // Ground truths in order, strict `>`: ties go to the first.
    let mut best = vec![(0, 0.0f64); n];
    for (j, ps) in per_gt.iter().enumerate() {
        for &(k, v) in ps {
            if v > best[k].1 {
                best[k] = (j, v);
            }
        }
    }
    let mut labels: Vec<Label> = best.iter().map(|&(j, v)| threshold(j, v, hi, lo)).collect();
    let Some(overlaps) = overlaps else {
        return labels;
    };
    let weak: Vec<Vec<(usize, f64)>> = gts
        .par_iter()
        .zip(&per_gt)
        .map(|(g, ps)| {
            if ps.is_empty() {
                overlaps(g)
            } else {
                Vec::new()
            }
        })
        .collect();
    // Ground truths in order: a box that is the best of two goes to the last.
    for (j, (ps, weak)) in per_gt.iter().zip(&weak).enumerate() {
        let ps = if ps.is_empty() { weak } else { ps };
        let top = ps.iter().map(|p| p.1).fold(0.0, f64::max);
        for &(k, v) in ps {
            if top > 0.0 && v >= top - 1e-9 {
                labels[k] = Label::Positive(j);
            }
        }
    }
    labels
}

/// The label of a box whose best IoU is `v`, with ground truth `j`.
fn threshold(j: usize, v: f64, hi: f64, lo: f64) -> Label {
    if v >= hi {
        Label::Positive(j)
    } else if v < lo {
        Label::Negative
    } else {
        Label::Ignore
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
    fn thresholds_label_boxes() {
        let gt = [RBox::new(50.0, 50.0, 40.0, 10.0, 30.0)];
        let boxes = [
            RBox::new(50.0, 50.0, 40.0, 10.0, 30.0),  // IoU 1
            RBox::new(52.0, 50.0, 40.0, 10.0, 30.0),  // high
            RBox::new(50.0, 50.0, 40.0, 10.0, 120.0), // crossing: low
            RBox::new(200.0, 50.0, 40.0, 10.0, 30.0), // far
        ];
        let l = match_boxes(&boxes, &gt, 0.7, 0.3);
        assert_eq!(l[0], Label::Positive(0));
        assert_eq!(l[1], Label::Positive(0));
        assert_eq!(l[2], Label::Negative);
        assert_eq!(l[3], Label::Negative);
        assert_eq!(
            match_boxes(&boxes[2..], &gt, 0.7, 0.3),
            [Label::Negative; 2]
        );
    }

    /// Every IoU computed, the rule of the docs: the reference the
    /// bounded matcher must agree with.
    fn brute_force(
        boxes: &[RBox],
        gts: &[RBox],
        hi: f64,
        lo: f64,
        low_quality: bool,
    ) -> Vec<Label> {
        let ious: Vec<Vec<f64>> = boxes
            .iter()
            .map(|b| gts.iter().map(|g| iou(b, g)).collect())
            .collect();
        let mut labels: Vec<Label> = ious
            .iter()
            .map(|row| {
                let (j, v) =
                    row.iter().enumerate().fold(
                        (0, 0.0),
                        |acc, (j, &v)| if v > acc.1 { (j, v) } else { acc },
                    );
                threshold(j, v, hi, lo)
            })
            .collect();
        for j in (0..gts.len()).filter(|_| low_quality) {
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
            let mut gts: Vec<RBox> = (0..8).map(|_| rbox(&mut rng, 60.0)).collect();
            // A duplicate ties with its original everywhere.
            gts.push(gts[trial % 8]);
            let boxes: Vec<RBox> = (0..400).map(|_| rbox(&mut rng, 90.0)).collect();
            assert_eq!(
                match_boxes(&boxes, &gts, 0.6, 0.3),
                brute_force(&boxes, &gts, 0.6, 0.3, false),
                "trial {trial}"
            );
        }
        assert!(match_boxes(&[rbox(&mut rng, 9.0)], &[], 0.6, 0.3) == [Label::Negative]);
    }

    #[test]
    fn anchor_matching_agrees_with_every_iou_computed() {
        use crate::anchors::AnchorSpec;
        use rand::Rng;
        let spec = AnchorSpec {
            sizes: vec![16.0, 32.0, 64.0],
            aspect_ratios: vec![1.0, 0.5, 0.25],
            angles: vec![-60.0, -30.0, 0.0, 30.0, 60.0, 90.0],
        };
        let lattice = AnchorLattice::new(&spec, &[(4.0, 24, 32), (8.0, 12, 16), (16.0, 6, 8)]);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for trial in 0..6 {
            // Parts on and beyond the 128 × 96 crop, some tiny (no anchor
            // reaches 0.3 with them: low-quality claims).
            let mut gts: Vec<RBox> = (0..10)
                .map(|_| {
                    let w = rng.gen_range(2.0..70.0);
                    RBox::new(
                        rng.gen_range(-10.0..138.0),
                        rng.gen_range(-10.0..106.0),
                        w,
                        w * rng.gen_range(0.1..1.0),
                        rng.gen_range(-90.0..90.0),
                    )
                })
                .collect();
            gts.push(gts[trial]);
            let expected = brute_force(lattice.boxes(), &gts, 0.6, 0.3, true);
            assert_eq!(
                match_anchors(&lattice, &gts, 0.6, 0.3),
                expected,
                "trial {trial}"
            );
            assert!(expected.iter().any(|l| matches!(l, Label::Positive(_))));
        }
        // A 3 × 1 part: no anchor reaches 0.3, its best ones are claimed.
        let speck = [RBox::new(50.0, 50.0, 3.0, 1.0, 10.0)];
        let labels = match_anchors(&lattice, &speck, 0.6, 0.3);
        assert!(labels.contains(&Label::Positive(0)));
        assert_eq!(labels, brute_force(lattice.boxes(), &speck, 0.6, 0.3, true));
        assert!(match_anchors(&lattice, &[], 0.6, 0.3)
            .iter()
            .all(|l| *l == Label::Negative));
    }

    /// Axis-aligned boxes whose IoU is exactly `lo` (a pair met in a
    /// wrench training crop, where a square anchor reaches 108/256 with
    /// the part): the bounds, as tight as the IoU here, must not round
    /// below it and drop the pair.
    #[test]
    fn an_iou_of_exactly_lo_is_not_lost_to_rounding() {
        use crate::anchors::AnchorSpec;
        let spec = AnchorSpec {
            sizes: vec![16.0],
            aspect_ratios: vec![1.0, 0.25],
            angles: vec![90.0],
        };
        let lattice = AnchorLattice::new(&spec, &[(4.0, 48, 48)]);
        let gt = [RBox::new(187.5, 80.0, 12.0, 9.0, 90.0)];
        let k = 48 * 48 + 17 * 48 + 46;
        assert_eq!(lattice.boxes()[k], RBox::new(186.0, 70.0, 32.0, 8.0, 90.0));
        assert_eq!(iou(&lattice.boxes()[k], &gt[0]), 0.3);
        assert_eq!(match_anchors(&lattice, &gt, 0.6, 0.3)[k], Label::Ignore);
        assert_eq!(
            match_boxes(&lattice.boxes()[k..=k], &gt, 0.6, 0.3),
            [Label::Ignore]
        );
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
