//! The test-time flip ([`crate::config::RoiConfig::flip_test`]): the RoI
//! heads also see the image's mirror (x → W − x), and each output of the
//! mirror is brought back into the image's terms before the two are
//! averaged.
//!
//! A box `(cx, cy, w, h, θ)` has the mirror image `(W − cx, cy, w, h, −θ)`.
//! Its frame's y axis is the mirror of the box's and its x axis the mirror
//! reversed ([`crate::frame`]'s axes `(cos θ, −sin θ)`, `(sin θ, cos θ)`),
//! so a grid on the mirrored box is the box's grid with its columns in
//! reverse order, and a frame vector `(x, y)` of one is `(−x, y)` of the
//! other. The box deltas live on image axes (x / w, y / h, log sizes,
//! angle): the mirror's x and angle deltas change sign.

use partseg_core::rbox::RBox;

/// The mirror image of `b` in an image `width` pixels wide.
pub fn mirrored_box(b: &RBox, width: f64) -> RBox {
    RBox {
        cx: width - b.cx,
        angle: -b.angle,
        ..*b
    }
}

/// The image pixels (`width` per row) mirrored.
pub fn mirrored_pixels(pixels: &[f32], width: usize) -> Vec<f32> {
    pixels
        .chunks(width)
        .flat_map(|row| row.iter().rev().copied())
        .collect()
}

/// Box deltas (`[R, 5]`) of mirrored boxes as deltas of the boxes.
pub fn unmirror_deltas(deltas: &mut [f32]) {
    for d in deltas.chunks_mut(5) {
        (d[0], d[4]) = (-d[0], -d[4]);
    }
}

/// Square grids `side` wide (masks, sibling probabilities) on mirrored
/// boxes as grids on the boxes.
pub fn unmirror_grids(values: &mut [f32], side: usize) {
    values.chunks_mut(side).for_each(|row| row.reverse());
}

/// Frame vectors (`(x, y)` pairs: u) of mirrored boxes as the boxes'.
pub fn unmirror_vectors(values: &mut [f32]) {
    values.chunks_mut(2).for_each(|v| v[0] = -v[0]);
}

/// A frame vector per cell of square grids `side` wide (the sibling
/// offsets, `[R, side², 2]`) on mirrored boxes as the boxes': the cells of
/// each row reversed, each vector's x negated.
pub fn unmirror_cell_vectors(values: &mut [f32], side: usize) {
    for row in values.chunks_mut(2 * side) {
        let cells: Vec<[f32; 2]> = row.chunks(2).rev().map(|c| [-c[0], c[1]]).collect();
        row.copy_from_slice(cells.as_flattened());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame;
    use crate::roi_align::{CpuMap, RoiAlignRotated};
    use crate::siblings;
    use burn::tensor::{Device, Distribution, Tensor};
    use partseg_core::rbox::{decode_deltas, iou};

    fn boxes() -> Vec<RBox> {
        vec![
            RBox::new(40.3, 22.0, 30.0, 9.0, 0.0),
            RBox::new(21.0, 30.5, 17.0, 6.0, 33.0),
            RBox::new(55.0, 40.0, 12.0, 25.0, -71.0),
            RBox::new(30.0, 20.0, 40.0, 5.0, -180.0),
        ]
    }

    /// The corners of the mirrored box are the mirrored corners.
    #[test]
    fn a_mirrored_box_covers_the_mirrored_corners() {
        for b in boxes() {
            let m = mirrored_box(&b, 64.0);
            let mirrored: Vec<(f64, f64)> =
                b.corners().iter().map(|&(x, y)| (64.0 - x, y)).collect();
            for c in m.corners() {
                let near = |p: &(f64, f64)| (p.0 - c.0).hypot(p.1 - c.1) < 1e-9;
                assert!(
                    mirrored.iter().any(near),
                    "{b:?}: {c:?} not in {mirrored:?}"
                );
            }
        }
    }

    /// RoIAlign of a mirrored box on the mirrored feature map, its columns
    /// reversed, gives the box's pooled features (stride 4, a map 16 wide:
    /// a 64-px image).
    #[test]
    fn pooling_the_mirror_gives_the_grid_with_columns_reversed() {
        let d = Device::flex();
        let map: Tensor<4> = Tensor::random([1, 3, 14, 16], Distribution::Normal(0.0, 1.0), &d);
        let flipped = map.clone().flip([3]);
        let (image, mirror) = (CpuMap::new(&map), CpuMap::new(&flipped));
        let op = RoiAlignRotated {
            size: 7,
            sampling: 2,
        };
        for b in boxes() {
            let want = op.pool_cpu(&image, &[b.to_array()], 4.0);
            let mut got = op.pool_cpu(&mirror, &[mirrored_box(&b, 64.0).to_array()], 4.0);
            unmirror_grids(&mut got, 7);
            for (p, q) in want.iter().zip(&got) {
                assert!((p - q).abs() < 1e-5, "{b:?}: {p} vs {q}");
            }
        }
    }

    /// Deltas that move a box's mirror to a target's mirror move the box to
    /// the target.
    #[test]
    fn mirrored_deltas_decode_to_the_same_box() {
        let w = [10.0, 10.0, 5.0, 5.0, 1.0];
        let src = RBox::new(30.0, 20.0, 24.0, 8.0, 25.0);
        let dst = RBox::new(33.0, 18.5, 27.0, 7.0, 31.0);
        let (ms, md) = (mirrored_box(&src, 64.0), mirrored_box(&dst, 64.0));
        let mut d: Vec<f32> = partseg_core::rbox::encode_deltas(&ms, &md, w)
            .iter()
            .map(|&v| v as f32)
            .collect();
        unmirror_deltas(&mut d);
        let back = decode_deltas(&src, std::array::from_fn(|k| d[k] as f64), w);
        assert!(iou(&back, &dst) > 0.9999, "{back:?} vs {dst:?}");
    }

    /// A vector's frame coordinates on the mirrored box, unmirrored, are
    /// its frame coordinates on the box; the sibling map of the mirrored
    /// siblings, unmirrored, is the box's.
    #[test]
    fn frame_vectors_and_sibling_maps_come_back() {
        let vs = [[25.0, -4.0], [-10.0, 13.0], [3.0, 60.0]];
        for b in boxes() {
            let m = mirrored_box(&b, 64.0);
            for v in vs {
                let want = frame::to_frame(&b, v);
                let f = frame::to_frame(&m, [-v[0], v[1]]);
                let mut got = [f[0] as f32, f[1] as f32];
                unmirror_vectors(&mut got);
                assert!(
                    (got[0] as f64 - want[0]).abs() < 1e-5
                        && (got[1] as f64 - want[1]).abs() < 1e-5
                );
            }
            let ctx = RBox::new(b.cx, b.cy, 96.0, 96.0, b.angle);
            let want = siblings::targets(&ctx, 12, &vs);
            let mirrored: Vec<[f64; 2]> = vs.iter().map(|v| [-v[0], v[1]]).collect();
            let mut got = siblings::targets(&mirrored_box(&ctx, 64.0), 12, &mirrored);
            unmirror_grids(&mut got.cells, 12);
            unmirror_cell_vectors(&mut got.offsets, 12);
            assert_eq!(got.cells, want.cells, "{b:?}");
            for (p, q) in got.offsets.iter().zip(&want.offsets) {
                assert!((p - q).abs() < 1e-4, "{b:?}: {p} vs {q}");
            }
        }
    }
}
