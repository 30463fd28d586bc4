//! The test-time flips ([`crate::config::RoiConfig::flip_test`],
//! [`crate::config::RoiConfig::flip_test_vertical`]): the RoI heads also
//! see the image's mirrors (x → W − x, y → H − y, or both: a half turn),
//! and each output of a mirror is brought back into the image's terms
//! before the views are averaged.
//!
//! A box `(cx, cy, w, h, θ)` has the mirror image `(W − cx, cy, w, h, −θ)`
//! across the vertical axis and `(cx, H − cy, w, h, −θ)` across the
//! horizontal one. [`crate::frame`]'s axes are `(cos θ, −sin θ)` and
//! `(sin θ, cos θ)`: across the vertical axis the frame's y axis is the
//! mirror of the box's and its x axis the mirror reversed, across the
//! horizontal one the other way round. So a grid on the box mirrored in x
//! is the box's grid with its columns in reverse order and a frame vector
//! `(x, y)` of one is `(−x, y)` of the other; mirrored in y, the rows and
//! the vectors' y. The box deltas (x / w, y / h, log sizes, angle) take the
//! centre's shift on image axes or on the box's own, which the mirrors map
//! as they do frame vectors: either way a mirror in x changes the sign of
//! the first, one in y of the second, and the angle's with each mirror (a
//! half turn keeps it).

use partseg_core::rbox::RBox;

/// One view of an image: mirrored in x (columns), in y (rows), both or
/// neither.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Flip {
    pub x: bool,
    pub y: bool,
}

impl Flip {
    /// The image as it is.
    pub const NONE: Flip = Flip { x: false, y: false };

    /// The views of [`crate::config::RoiConfig`]'s flips: the image first,
    /// then every combination of the mirrors asked for.
    pub fn views(x: bool, y: bool) -> Vec<Flip> {
        let mut v = vec![Flip::NONE];
        if x {
            v.push(Flip { x: true, y: false });
        }
        if y {
            v.push(Flip { x: false, y: true });
        }
        if x && y {
            v.push(Flip { x: true, y: true });
        }
        v
    }

    /// The image of `b` in a `width × height` image seen through this view.
    pub fn rbox(self, b: &RBox, width: f64, height: f64) -> RBox {
        RBox {
            cx: if self.x { width - b.cx } else { b.cx },
            cy: if self.y { height - b.cy } else { b.cy },
            angle: if self.x != self.y { -b.angle } else { b.angle },
            ..*b
        }
    }

    /// The image pixels (`width` per row) seen through this view.
    pub fn pixels(self, pixels: &[f32], width: usize) -> Vec<f32> {
        let height = pixels.len() / width;
        let mut out = Vec::with_capacity(pixels.len());
        for r in 0..height {
            let src = if self.y { height - 1 - r } else { r };
            let row = &pixels[src * width..(src + 1) * width];
            if self.x {
                out.extend(row.iter().rev());
            } else {
                out.extend_from_slice(row);
            }
        }
        out
    }

    /// Box deltas (`[R, 5]`) of boxes seen through this view as deltas of
    /// the boxes.
    pub fn undo_deltas(self, deltas: &mut [f32]) {
        for d in deltas.chunks_mut(5) {
            if self.x {
                d[0] = -d[0];
            }
            if self.y {
                d[1] = -d[1];
            }
            if self.x != self.y {
                d[4] = -d[4];
            }
        }
    }

    /// Square grids `side` wide (masks, sibling probabilities) on boxes
    /// seen through this view as grids on the boxes.
    pub fn undo_grids(self, values: &mut [f32], side: usize) {
        self.undo_cells(values, side, 1);
    }

    /// Frame vectors (`(x, y)` pairs: u) of boxes seen through this view as
    /// the boxes'.
    pub fn undo_vectors(self, values: &mut [f32]) {
        for v in values.chunks_mut(2) {
            self.undo_vector(v);
        }
    }

    /// A frame vector per cell of square grids `side` wide (the sibling
    /// offsets, `[R, side², 2]`) on boxes seen through this view as the
    /// boxes': the cells reordered as [`Flip::undo_grids`], each vector
    /// as [`Flip::undo_vectors`].
    pub fn undo_cell_vectors(self, values: &mut [f32], side: usize) {
        self.undo_cells(values, side, 2);
        self.undo_vectors(values);
    }

    fn undo_vector(self, v: &mut [f32]) {
        if self.x {
            v[0] = -v[0];
        }
        if self.y {
            v[1] = -v[1];
        }
    }

    /// Reorders `[R, side, side, cell]` values: the cells of each row
    /// reversed for x, the rows of each grid for y.
    fn undo_cells(self, values: &mut [f32], side: usize, cell: usize) {
        let row = side * cell;
        if self.x {
            values.chunks_mut(row).for_each(|r| reverse_chunks(r, cell));
        }
        if self.y {
            values
                .chunks_mut(side * row)
                .for_each(|g| reverse_chunks(g, row));
        }
    }
}

/// Reverses the order of `block`'s chunks of `len` values, in place, each
/// chunk's own values kept in order.
fn reverse_chunks(block: &mut [f32], len: usize) {
    block.reverse();
    block.chunks_mut(len).for_each(<[f32]>::reverse);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame;
    use crate::roi_align::{CpuMap, RoiAlignRotated};
    use crate::siblings;
    use burn::tensor::{Device, Distribution, Tensor};
    use partseg_core::rbox::{iou, BoxCoder, DeltaAxes};

    /// A 64 × 56 image: a 16 × 14 map at stride 4.
    const W: f64 = 64.0;
    const H: f64 = 56.0;

    fn boxes() -> Vec<RBox> {
        vec![
            RBox::new(40.3, 22.0, 30.0, 9.0, 0.0),
            RBox::new(21.0, 30.5, 17.0, 6.0, 33.0),
            RBox::new(55.0, 40.0, 12.0, 25.0, -71.0),
            RBox::new(30.0, 20.0, 40.0, 5.0, -180.0),
        ]
    }

    fn flips() -> Vec<Flip> {
        Flip::views(true, true)[1..].to_vec()
    }

    /// A point (or an image vector) seen through `f`, from `origin`.
    fn seen(f: Flip, p: [f64; 2], origin: [f64; 2]) -> [f64; 2] {
        [
            if f.x { origin[0] - p[0] } else { p[0] },
            if f.y { origin[1] - p[1] } else { p[1] },
        ]
    }

    #[test]
    fn the_views_are_the_image_first_then_each_mirror_asked_for() {
        let (x, y) = (Flip { x: true, y: false }, Flip { x: false, y: true });
        let xy = Flip { x: true, y: true };
        assert_eq!(Flip::views(false, false), vec![Flip::NONE]);
        assert_eq!(Flip::views(true, false), vec![Flip::NONE, x]);
        assert_eq!(Flip::views(false, true), vec![Flip::NONE, y]);
        assert_eq!(Flip::views(true, true), vec![Flip::NONE, x, y, xy]);
    }

    /// The corners of the flipped box are the flipped corners.
    #[test]
    fn a_flipped_box_covers_the_flipped_corners() {
        for f in flips() {
            for b in boxes() {
                let m = f.rbox(&b, W, H);
                let want: Vec<[f64; 2]> = b
                    .corners()
                    .iter()
                    .map(|&(x, y)| seen(f, [x, y], [W, H]))
                    .collect();
                for c in m.corners() {
                    let near = |p: &[f64; 2]| (p[0] - c.0).hypot(p[1] - c.1) < 1e-9;
                    assert!(want.iter().any(near), "{f:?} {b:?}: {c:?} not in {want:?}");
                }
            }
        }
    }

    #[test]
    fn flipped_pixels_are_the_pixels_read_from_the_other_ends() {
        let px: Vec<f32> = (0..6).map(|v| v as f32).collect();
        let got = |x, y| Flip { x, y }.pixels(&px, 3);
        assert_eq!(got(true, false), [2.0, 1.0, 0.0, 5.0, 4.0, 3.0]);
        assert_eq!(got(false, true), [3.0, 4.0, 5.0, 0.0, 1.0, 2.0]);
        assert_eq!(got(true, true), [5.0, 4.0, 3.0, 2.0, 1.0, 0.0]);
    }

    /// RoIAlign of a flipped box on the flipped feature map, its grid
    /// brought back, gives the box's pooled features.
    #[test]
    fn pooling_a_view_gives_the_grid_reordered() {
        let d = Device::flex();
        let map: Tensor<4> = Tensor::random([1, 3, 14, 16], Distribution::Normal(0.0, 1.0), &d);
        let image = CpuMap::new(&map);
        let op = RoiAlignRotated {
            size: 7,
            sampling: 2,
        };
        for f in flips() {
            let flipped = match (f.x, f.y) {
                (true, false) => map.clone().flip([3]),
                (false, true) => map.clone().flip([2]),
                _ => map.clone().flip([2, 3]),
            };
            let view = CpuMap::new(&flipped);
            for b in boxes() {
                let want = op.pool_cpu(&image, &[b.to_array()], 4.0);
                let mut got = op.pool_cpu(&view, &[f.rbox(&b, W, H).to_array()], 4.0);
                // Three channels of 7 × 7.
                f.undo_grids(&mut got, 7);
                for (p, q) in want.iter().zip(&got) {
                    assert!((p - q).abs() < 1e-5, "{f:?} {b:?}: {p} vs {q}");
                }
            }
        }
    }

    /// Deltas that move a box's view to a target's view move the box to
    /// the target.
    #[test]
    fn a_views_deltas_decode_to_the_same_box() {
        let src = RBox::new(30.0, 20.0, 24.0, 8.0, 25.0);
        let dst = RBox::new(33.0, 18.5, 27.0, 7.0, 31.0);
        for axes in [DeltaAxes::Image, DeltaAxes::Box] {
            let coder = BoxCoder {
                weights: [10.0, 10.0, 5.0, 5.0, 1.0],
                axes,
            };
            for f in flips() {
                let (ms, md) = (f.rbox(&src, W, H), f.rbox(&dst, W, H));
                let mut d: Vec<f32> = coder.encode(&ms, &md).iter().map(|&v| v as f32).collect();
                f.undo_deltas(&mut d);
                let back = coder.decode(&src, std::array::from_fn(|k| d[k] as f64));
                assert!(
                    iou(&back, &dst) > 0.9999,
                    "{axes:?} {f:?}: {back:?} vs {dst:?}"
                );
            }
        }
    }

    /// A vector's frame coordinates on the flipped box, brought back, are
    /// its frame coordinates on the box; so is the sibling map of the
    /// flipped siblings.
    #[test]
    fn frame_vectors_and_sibling_maps_come_back() {
        let vs = [[25.0, -4.0], [-10.0, 13.0], [3.0, 60.0]];
        for f in flips() {
            for b in boxes() {
                let m = f.rbox(&b, W, H);
                let flipped: Vec<[f64; 2]> = vs.iter().map(|&v| seen(f, v, [0.0, 0.0])).collect();
                for (v, fv) in vs.iter().zip(&flipped) {
                    let want = frame::to_frame(&b, *v);
                    let g = frame::to_frame(&m, *fv);
                    let mut got = [g[0] as f32, g[1] as f32];
                    f.undo_vectors(&mut got);
                    for k in 0..2 {
                        assert!((got[k] as f64 - want[k]).abs() < 1e-5, "{f:?} {b:?}");
                    }
                }
                let ctx = RBox::new(b.cx, b.cy, 96.0, 96.0, b.angle);
                let want = siblings::targets(&ctx, 12, &vs);
                let mut got = siblings::targets(&f.rbox(&ctx, W, H), 12, &flipped);
                f.undo_grids(&mut got.cells, 12);
                f.undo_cell_vectors(&mut got.offsets, 12);
                assert_eq!(got.cells, want.cells, "{f:?} {b:?}");
                for (p, q) in got.offsets.iter().zip(&want.offsets) {
                    assert!((p - q).abs() < 1e-4, "{f:?} {b:?}: {p} vs {q}");
                }
            }
        }
    }
}
