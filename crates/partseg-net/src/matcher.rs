//! Anchor/proposal ↔ ground-truth matching by rotated IoU and balanced
//! sampling of the matched set (detectron2's `Matcher` and
//! `subsample_labels`).

use partseg_core::rbox::{iou, iou_bound, RBox};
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

/// A box's centre, unit axes and half sides, for the overlap test.
struct Frame {
    c: (f64, f64),
    axes: [(f64, f64); 2],
    half: [f64; 2],
    /// Half diagonal: boxes whose centres are farther apart than the sum
    /// of theirs cannot overlap (the cheap test that rejects most pairs).
    reach: f64,
    /// Axis-aligned bounds `[x0, y0, x1, y1]`.
    bounds: [f64; 4],
    area: f64,
}

impl Frame {
    fn new(b: &RBox) -> Frame {
        let (s, co) = b.angle.to_radians().sin_cos();
        Frame {
            c: (b.cx, b.cy),
            axes: [(co, -s), (s, co)],
            half: [b.w / 2.0, b.h / 2.0],
            reach: b.w.hypot(b.h) / 2.0,
            bounds: b.bounds(),
            area: b.w * b.h,
        }
    }

    /// Half extent of the box along unit vector `n`.
    fn radius(&self, n: (f64, f64)) -> f64 {
        let dot = |a: (f64, f64)| (a.0 * n.0 + a.1 * n.1).abs();
        self.half[0] * dot(self.axes[0]) + self.half[1] * dot(self.axes[1])
    }

    /// Whether two rectangles overlap (separating-axis test on their four
    /// side directions): exact, and much cheaper than polygon clipping.
    fn overlaps(&self, o: &Frame) -> bool {
        let d = (o.c.0 - self.c.0, o.c.1 - self.c.1);
        let r = self.reach + o.reach;
        if d.0 * d.0 + d.1 * d.1 >= r * r {
            return false;
        }
        self.axes
            .iter()
            .chain(&o.axes)
            .all(|&n| (d.0 * n.0 + d.1 * n.1).abs() < self.radius(n) + o.radius(n))
    }

    /// [`iou_bound`] of the two boxes.
    fn iou_bound(&self, o: &Frame) -> f64 {
        iou_bound(&self.bounds, self.area, &o.bounds, o.area)
    }
}

/// IoU of two rotated boxes, skipping the polygon clipping when they do
/// not overlap (the rule [`match_boxes`] applies).
#[cfg(test)]
fn fast_iou(a: &RBox, b: &RBox) -> f64 {
    if !Frame::new(a).overlaps(&Frame::new(b)) {
        return 0.0;
    }
    iou(a, b)
}

/// Labels `boxes` against `gts`: best IoU ≥ `hi` → positive, < `lo` →
/// negative, else ignored. With `low_quality`, every ground truth also
/// claims the boxes that reach its highest IoU (so thin parts that no
/// anchor overlaps well still get a positive).
///
/// Exact IoUs (polygon clipping) are computed only where they can matter:
/// for overlapping pairs whose IoU bound reaches `lo`, and, for the few
/// ground truths that no box reaches `lo` with, for all their overlapping
/// boxes. The labels are those of computing every IoU.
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
    let gf: Vec<Frame> = gts.iter().map(Frame::new).collect();
    let grid = GtGrid::new(&gf);
    // Per box: the (gt, IoU) pairs with IoU ≥ lo (and > 0).
    let pairs: Vec<Vec<(usize, f64)>> = boxes
        .par_iter()
        .enumerate()
        .map_init(
            || vec![usize::MAX; gts.len()],
            |seen, (i, b)| {
                let f = Frame::new(b);
                let mut out = Vec::new();
                grid.visit(&f, |j| {
                    // One look per (box, gt) pair: `seen[j]` is the last
                    // box that looked at gt j.
                    if seen[j] == i {
                        return;
                    }
                    seen[j] = i;
                    let g = &gf[j];
                    if f.overlaps(g) && f.iou_bound(g) >= lo {
                        let v = iou(b, &gts[j]);
                        if v > 0.0 && v >= lo {
                            out.push((j, v));
                        }
                    }
                });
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
            claim_best(boxes, &gts[j], &gf[j], j, &mut labels);
        }
    }
    labels
}

/// Ground truths bucketed by the cells of a uniform grid that their
/// bounding boxes cover, so that a box looks only at nearby ones.
struct GtGrid {
    x0: f64,
    y0: f64,
    cell: f64,
    cols: usize,
    rows: usize,
    cells: Vec<Vec<usize>>,
}

impl GtGrid {
    fn new(gf: &[Frame]) -> GtGrid {
        let extreme = |k: usize, pick: fn(f64, f64) -> f64, start: f64| {
            gf.iter().map(|g| g.bounds[k]).fold(start, pick)
        };
        let (lo_x, lo_y) = (
            extreme(0, f64::min, f64::MAX),
            extreme(1, f64::min, f64::MAX),
        );
        let (hi_x, hi_y) = (
            extreme(2, f64::max, f64::MIN),
            extreme(3, f64::max, f64::MIN),
        );
        let cell = 16.0f64.max((hi_x - lo_x).max(hi_y - lo_y) / 256.0);
        let cols = ((hi_x - lo_x) / cell).floor() as usize + 1;
        let rows = ((hi_y - lo_y) / cell).floor() as usize + 1;
        let mut grid = GtGrid {
            x0: lo_x,
            y0: lo_y,
            cell,
            cols,
            rows,
            cells: vec![Vec::new(); cols * rows],
        };
        for (j, g) in gf.iter().enumerate() {
            let (c0, c1, r0, r1) = grid.span(g).expect("a ground truth lies in its own grid");
            for r in r0..=r1 {
                for c in c0..=c1 {
                    grid.cells[r * cols + c].push(j);
                }
            }
        }
        grid
    }

    /// The cell columns and rows that `f`'s bounding box covers, clamped
    /// to the grid; `None` when it lies outside.
    fn span(&self, f: &Frame) -> Option<(usize, usize, usize, usize)> {
        let idx = |v: f64, o: f64| ((v - o) / self.cell).floor();
        let b = &f.bounds;
        let (c0, c1) = (idx(b[0], self.x0), idx(b[2], self.x0));
        let (r0, r1) = (idx(b[1], self.y0), idx(b[3], self.y0));
        let (cm, rm) = ((self.cols - 1) as f64, (self.rows - 1) as f64);
        if !(c1 >= 0.0 && r1 >= 0.0 && c0 <= cm && r0 <= rm) {
            return None;
        }
        let clamp = |v: f64, m: f64| v.clamp(0.0, m) as usize;
        Some((clamp(c0, cm), clamp(c1, cm), clamp(r0, rm), clamp(r1, rm)))
    }

    /// Calls `f` with every ground truth in the cells `b` covers (a ground
    /// truth may come more than once).
    fn visit(&self, b: &Frame, mut f: impl FnMut(usize)) {
        if let Some((c0, c1, r0, r1)) = self.span(b) {
            for r in r0..=r1 {
                for c in c0..=c1 {
                    self.cells[r * self.cols + c].iter().for_each(|&j| f(j));
                }
            }
        }
    }
}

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
/// positives.
fn claim_best(boxes: &[RBox], gt: &RBox, gf: &Frame, j: usize, labels: &mut [Label]) {
    let ious: Vec<f64> = boxes
        .par_iter()
        .map(|b| {
            if Frame::new(b).overlaps(gf) {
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

    #[test]
    fn fast_iou_agrees_with_iou() {
        let a = RBox::new(10.0, 10.0, 30.0, 4.0, 10.0);
        for dx in [0.0, 5.0, 14.0, 16.0, 17.0, 18.0, 19.0, 20.0, 40.0] {
            for dy in [-8.0, -5.0, 0.0, 3.0, 6.0] {
                for t in [0.0, 30.0, 45.0, 80.0] {
                    let b = RBox::new(10.0 + dx, 10.0 + dy, 8.0, 3.0, t);
                    assert!(
                        (fast_iou(&a, &b) - iou(&a, &b)).abs() < 1e-12,
                        "{dx} {dy} {t}"
                    );
                }
            }
        }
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
