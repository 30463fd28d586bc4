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

use partseg_core::rbox::RBox;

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
