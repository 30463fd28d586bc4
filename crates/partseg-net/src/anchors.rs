//! Rotated anchors: at every cell of an FPN level, one box per (aspect
//! ratio × angle) of that level's size (detectron2's
//! `RotatedAnchorGenerator`, with cell-centred anchors: offset 0.5).
//!
//! Anchor order is (anchor kind, row, column), the row-major flattening of
//! an RPN head output `[A, H, W]`, so anchor `k` lines up with element `k`
//! of the flattened objectness map of its level.
//!
//! Thin parts make anchors scarce: the rotated IoU of a 1:7 bar with a box
//! 15° or half an octave off is below 0.5, so with these anchors (one size
//! per level, 30° steps) a t-screw shank's best anchor has a median IoU of
//! 0.56 and only the low-quality match makes it a positive. Two sizes per
//! octave and 15° steps would lift every catalog part's best anchor to a
//! median of 0.71–0.79, but were measured worse: with 4× the anchors a step
//! took 16% longer and, in a 12-minute run on the L-connector, part AP50
//! reached 0.18 against 0.63 with these. A 1:8 ratio beside these three, for
//! the wrench's handle, made steps about 40% slower and was level at the same
//! steps (validation AP50 / AP75 0.529 / 0.245 against 0.541 / 0.225; session
//! 51), so behind at the same time.

use partseg_core::rbox::{PreparedBox, RBox};

/// Which anchors a level carries.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnchorSpec {
    /// Side of the square anchor (√area), pixels, per level.
    pub sizes: Vec<f64>,
    /// h / w of the anchors (the box's w side runs along its angle).
    pub aspect_ratios: Vec<f64>,
    /// Anchor angles, degrees, CCW on screen.
    pub angles: Vec<f64>,
}

impl AnchorSpec {
    /// Anchor kinds per cell.
    pub fn per_cell(&self) -> usize {
        self.aspect_ratios.len() * self.angles.len()
    }

    /// The anchors of level `level` (size `sizes[level]`) on a map of
    /// `rows × cols` cells of `stride` pixels.
    pub fn level(&self, level: usize, stride: f64, rows: usize, cols: usize) -> Vec<RBox> {
        (0..self.per_cell() * rows * cols)
            .map(|k| self.anchor(level, stride, cols, k, rows * cols))
            .collect()
    }

    /// Anchor `k` of [`AnchorSpec::level`] on a map of `cells` cells,
    /// `cols` to a row, without building the others (inference ranks a
    /// stride-4 level's million anchors and decodes a few thousand).
    pub fn anchor(&self, level: usize, stride: f64, cols: usize, k: usize, cells: usize) -> RBox {
        let size = self.sizes[level];
        let (kind, cell) = (k / cells, k % cells);
        let (r, a) = (
            self.aspect_ratios[kind / self.angles.len()],
            self.angles[kind % self.angles.len()],
        );
        let (y, x) = (cell / cols, cell % cols);
        RBox::new(
            (x as f64 + 0.5) * stride,
            (y as f64 + 0.5) * stride,
            size / r.sqrt(),
            size * r.sqrt(),
            a,
        )
    }
}

/// The anchors of every level of one input size, in [`AnchorSpec::level`]'s
/// order, levels one after the other (the RPN outputs' concatenation), with
/// what finds the anchors near a box without looking at the others: a
/// ground truth's matches lie in a window of each kind's cell lattice.
pub struct AnchorLattice {
    boxes: Vec<RBox>,
    levels: Vec<LatticeLevel>,
}

/// One level's cell lattice and anchor kinds.
struct LatticeLevel {
    /// Index of the level's first anchor in [`AnchorLattice::boxes`].
    start: usize,
    stride: f64,
    rows: usize,
    cols: usize,
    /// Per kind: the anchor prepared at the origin and the half extents of
    /// its axis-aligned bounds.
    kinds: Vec<(PreparedBox, [f64; 2])>,
}

impl AnchorLattice {
    /// The anchors of levels of `(stride, rows, cols)`, level `l` with size
    /// `spec.sizes[l]`.
    pub fn new(spec: &AnchorSpec, maps: &[(f64, usize, usize)]) -> AnchorLattice {
        let mut lattice = AnchorLattice {
            boxes: Vec::new(),
            levels: Vec::new(),
        };
        for (l, &(stride, rows, cols)) in maps.iter().enumerate() {
            let kinds = (0..spec.per_cell())
                .map(|kind| {
                    let a = spec.anchor(l, stride, 1, kind, 1);
                    let at_origin = RBox::new(0.0, 0.0, a.w, a.h, a.angle);
                    let [_, _, ex, ey] = at_origin.bounds();
                    (PreparedBox::new(&at_origin), [ex, ey])
                })
                .collect();
            lattice.levels.push(LatticeLevel {
                start: lattice.boxes.len(),
                stride,
                rows,
                cols,
                kinds,
            });
            lattice.boxes.extend(spec.level(l, stride, rows, cols));
        }
        lattice
    }

    /// Every anchor, levels concatenated.
    pub fn boxes(&self) -> &[RBox] {
        &self.boxes
    }

    /// The anchors of level `l`.
    pub fn level(&self, l: usize) -> &[RBox] {
        let start = self.levels[l].start;
        let end = self.levels.get(l + 1).map_or(self.boxes.len(), |n| n.start);
        &self.boxes[start..end]
    }

    /// Calls `f(index, prepared anchor)` for each anchor whose bounds may
    /// meet `bounds` (`[x0, y0, x1, y1]`; every anchor that does, and a
    /// cell's margin more) among the kinds `keep` accepts (given a kind's
    /// anchor prepared at the origin). Non-finite bounds meet nothing.
    pub fn near(
        &self,
        bounds: &[f64; 4],
        keep: impl Fn(&PreparedBox) -> bool,
        mut f: impl FnMut(usize, &PreparedBox),
    ) {
        if !bounds.iter().all(|v| v.is_finite()) {
            return;
        }
        for lv in &self.levels {
            let cells = lv.rows * lv.cols;
            // Cells whose centre (i + 0.5)·stride lies within [lo, hi],
            // widened by one for rounding, clamped to the map.
            let span = |lo: f64, hi: f64, n: usize| {
                let first = (lo / lv.stride - 0.5).ceil() - 1.0;
                let last = (hi / lv.stride - 0.5).floor() + 1.0;
                let top = n as f64 - 1.0;
                (first.max(0.0) as usize, last.min(top))
            };
            for (kind, (at_origin, [ex, ey])) in lv.kinds.iter().enumerate() {
                if !keep(at_origin) {
                    continue;
                }
                let (c0, c1) = span(bounds[0] - ex, bounds[2] + ex, lv.cols);
                let (r0, r1) = span(bounds[1] - ey, bounds[3] + ey, lv.rows);
                if c1 < c0 as f64 || r1 < r0 as f64 {
                    continue;
                }
                for r in r0..=r1 as usize {
                    for c in c0..=c1 as usize {
                        let k = lv.start + kind * cells + r * lv.cols + c;
                        let a = &self.boxes[k];
                        f(k, &at_origin.moved(a.cx, a.cy));
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use partseg_core::rbox::{BoxCoder, DeltaAxes};

    #[test]
    fn anchors_cover_cells_in_head_order() {
        let spec = AnchorSpec {
            sizes: vec![16.0],
            aspect_ratios: vec![1.0, 0.25],
            angles: vec![0.0, 45.0, 90.0],
        };
        let a = spec.level(0, 4.0, 3, 5);
        assert_eq!(a.len(), 6 * 15);
        assert_eq!(a[0], RBox::new(2.0, 2.0, 16.0, 16.0, 0.0));
        // Kind 1 (ratio 1, angle 45), row 2, column 3.
        assert_eq!(a[15 + 2 * 5 + 3], RBox::new(14.0, 10.0, 16.0, 16.0, 45.0));
        // Ratio 0.25: w = 32, h = 8 (area kept).
        let thin = a[3 * 15];
        assert!((thin.w - 32.0).abs() < 1e-12 && (thin.h - 8.0).abs() < 1e-12);
    }

    #[test]
    fn the_lattice_finds_every_anchor_whose_bounds_meet_a_box() {
        use rand::{Rng, SeedableRng};
        let spec = AnchorSpec {
            sizes: vec![16.0, 32.0],
            aspect_ratios: vec![1.0, 0.25],
            angles: vec![-60.0, 0.0, 30.0],
        };
        let lattice = AnchorLattice::new(&spec, &[(4.0, 10, 12), (8.0, 5, 6)]);
        assert_eq!(lattice.boxes().len(), 6 * (120 + 30));
        assert_eq!(lattice.level(1), &spec.level(1, 8.0, 5, 6)[..]);
        let meet = |a: &[f64; 4], b: &[f64; 4]| {
            a[0] <= b[2] && b[0] <= a[2] && a[1] <= b[3] && b[1] <= a[3]
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..200 {
            let g = RBox::new(
                rng.gen_range(-20.0..70.0),
                rng.gen_range(-20.0..60.0),
                rng.gen_range(1.0..40.0),
                rng.gen_range(1.0..10.0),
                rng.gen_range(-90.0..90.0),
            );
            let gb = g.bounds();
            let mut found = Vec::new();
            lattice.near(
                &gb,
                |_| true,
                |k, p| {
                    let direct = PreparedBox::new(&lattice.boxes()[k]);
                    assert!((p.iou_upper(&direct) - 1.0).abs() < 1e-9);
                    found.push(k);
                },
            );
            let mut sorted = found.clone();
            sorted.sort_unstable();
            sorted.dedup();
            assert_eq!(sorted.len(), found.len(), "an anchor found twice");
            for (k, a) in lattice.boxes().iter().enumerate() {
                if meet(&a.bounds(), &gb) {
                    assert!(sorted.binary_search(&k).is_ok(), "{a:?} missed for {g:?}");
                }
            }
        }
        // Bounds over the whole map find every anchor of the kinds kept:
        // here those of area 32², level 1.
        let everywhere = [0.0, 0.0, 48.0, 40.0];
        let mut found = Vec::new();
        lattice.near(&everywhere, |p| p.area() > 500.0, |k, _| found.push(k));
        assert_eq!(found.len(), 180);
        assert!(found.iter().all(|&k| k >= 720));
        lattice.near(&everywhere, |_| false, |k, _| found.push(k));
        lattice.near(&[f64::NAN, 0.0, 1.0, 1.0], |_| true, |k, _| found.push(k));
        assert_eq!(found.len(), 180);
    }

    #[test]
    fn encode_decode_round_trip_from_anchors() {
        let spec = AnchorSpec {
            sizes: vec![32.0],
            aspect_ratios: vec![0.5],
            angles: vec![-60.0, 30.0, 90.0],
        };
        let gt = RBox::new(37.3, 21.9, 51.0, 9.5, 71.0);
        for axes in [DeltaAxes::Image, DeltaAxes::Box] {
            let coder = BoxCoder {
                weights: [10.0, 10.0, 5.0, 5.0, 1.0],
                axes,
            };
            for anchor in spec.level(0, 8.0, 4, 6) {
                let back = coder.decode(&anchor, coder.encode(&anchor, &gt));
                for (p, q) in back.to_array().iter().zip(gt.to_array()) {
                    assert!((p - q).abs() < 1e-9, "{axes:?}: {back:?} vs {gt:?}");
                }
            }
        }
    }
}
