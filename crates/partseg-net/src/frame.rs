//! The rotated frame of a RoI: where the mask head's 28×28 cells, the
//! mask targets and the correlation offsets live.
//!
//! A box `(cx, cy, w, h, θ)` has its w side along `a = (cos θ, −sin θ)`
//! and its h side along `b = (sin θ, cos θ)` (detectron2, as in
//! [`crate::roi_align`]). An image point is `c + xx·a + yy·b`; mask cell
//! `(i, j)` of an `M × M` grid has its centre at
//! `xx = (j + ½)·w/M − w/2`, `yy = (i + ½)·h/M − h/2` — the same points the
//! RoIAlign samples, so targets, predictions and pasting agree to the
//! sub-pixel.

use partseg_core::mask::{Mask, Rect};
use partseg_core::rbox::RBox;

/// The scale that offsets are divided by: √(w·h) of the RoI.
pub fn scale(b: &RBox) -> f64 {
    (b.w * b.h).sqrt().max(1.0)
}

/// An image-axes vector expressed in the RoI frame, divided by [`scale`].
pub fn to_frame(b: &RBox, d: [f64; 2]) -> [f64; 2] {
    let (p, q) = b.to_local((d[0], d[1]));
    let s = scale(b);
    [p / s, q / s]
}

/// The inverse of [`to_frame`].
pub fn from_frame(b: &RBox, f: [f64; 2]) -> [f64; 2] {
    let (x, y) = b.from_local((f[0], f[1]));
    let s = scale(b);
    [s * x, s * y]
}

/// Bilinear value of a 0/1 mask at continuous image point `(x, y)`
/// (pixel centres at +0.5; outside the image reads 0).
fn sample_mask(m: &Mask, x: f64, y: f64) -> f64 {
    let (px, py) = (x - 0.5, y - 0.5);
    let (x0, y0) = (px.floor(), py.floor());
    let (fx, fy) = (px - x0, py - y0);
    let (x0, y0) = (x0 as i64, y0 as i64);
    let g = |xi: i64, yi: i64| m.get(xi, yi) as u8 as f64;
    (1.0 - fy) * ((1.0 - fx) * g(x0, y0) + fx * g(x0 + 1, y0))
        + fy * ((1.0 - fx) * g(x0, y0 + 1) + fx * g(x0 + 1, y0 + 1))
}

/// The mask target of a RoI: `m` sampled bilinearly at the `side × side`
/// cell centres of box `b`, thresholded at 0.5 (detectron2's rule), row-major.
pub fn mask_target(m: &Mask, b: &RBox, side: usize) -> Vec<u8> {
    let (a, bb) = b.axes();
    let mut out = Vec::with_capacity(side * side);
    for i in 0..side {
        let yy = (i as f64 + 0.5) * b.h / side as f64 - b.h / 2.0;
        for j in 0..side {
            let xx = (j as f64 + 0.5) * b.w / side as f64 - b.w / 2.0;
            let x = b.cx + xx * a.0 + yy * bb.0;
            let y = b.cy + xx * a.1 + yy * bb.1;
            out.push((sample_mask(m, x, y) >= 0.5) as u8);
        }
    }
    out
}

/// Pastes a `side × side` grid of probabilities in the frame of `b` into a
/// `width × height` image: the pixels whose [`sampler`] value is ≥ `thresh`.
pub fn paste(probs: &[f32], side: usize, b: &RBox, width: u32, height: u32, thresh: f64) -> Mask {
    let (xs, ys): (Vec<f64>, Vec<f64>) = b.corners().iter().cloned().unzip();
    let lo = |v: &[f64], max: u32| {
        v.iter()
            .cloned()
            .fold(f64::MAX, f64::min)
            .floor()
            .clamp(0.0, max as f64) as u32
    };
    let hi = |v: &[f64], max: u32| {
        v.iter()
            .cloned()
            .fold(f64::MIN, f64::max)
            .ceil()
            .clamp(0.0, max as f64) as u32
    };
    let (x0, x1, y0, y1) = (
        lo(&xs, width),
        hi(&xs, width),
        lo(&ys, height),
        hi(&ys, height),
    );
    let win = Rect::new(x0, y0, x1 - x0, y1 - y0);
    let prob = sampler(probs, side, b);
    Mask::from_fn(width, height, win, |x, y| {
        prob(x, y).is_some_and(|v| v >= thresh)
    })
}

/// The probability a `side × side` grid in the frame of `b` gives pixel
/// `(x, y)`: its centre mapped into the frame, interpolated bilinearly
/// between cell centres (clamped at the outer half-cells); `None` outside
/// the box.
pub fn sampler<'a>(
    probs: &'a [f32],
    side: usize,
    b: &'a RBox,
) -> impl Fn(u32, u32) -> Option<f64> + 'a {
    let (a, bb) = b.axes();
    let n = side as f64;
    let cell = move |i: i64, j: i64| {
        probs[i.clamp(0, side as i64 - 1) as usize * side + j.clamp(0, side as i64 - 1) as usize]
            as f64
    };
    move |x, y| {
        let (dx, dy) = (x as f64 + 0.5 - b.cx, y as f64 + 0.5 - b.cy);
        let xx = dx * a.0 + dy * a.1;
        let yy = dx * bb.0 + dy * bb.1;
        if xx.abs() > b.w / 2.0 || yy.abs() > b.h / 2.0 {
            return None;
        }
        // Continuous cell coordinates (cell centres at integers).
        let gj = (xx + b.w / 2.0) / b.w * n - 0.5;
        let gi = (yy + b.h / 2.0) / b.h * n - 0.5;
        let (j0, i0) = (gj.floor(), gi.floor());
        let (fj, fi) = (gj - j0, gi - i0);
        let (j0, i0) = (j0 as i64, i0 as i64);
        Some(
            (1.0 - fi) * ((1.0 - fj) * cell(i0, j0) + fj * cell(i0, j0 + 1))
                + fi * ((1.0 - fj) * cell(i0 + 1, j0) + fj * cell(i0 + 1, j0 + 1)),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rotated_rect_mask(b: &RBox, w: u32, h: u32) -> Mask {
        Mask::from_fn(w, h, Rect::new(0, 0, w, h), |x, y| {
            let (p, q) = b.to_local((x as f64 + 0.5 - b.cx, y as f64 + 0.5 - b.cy));
            p.abs() <= b.w / 2.0 && q.abs() <= b.h / 2.0
        })
    }

    #[test]
    fn frame_round_trip_and_axes() {
        let b = RBox::new(10.0, 10.0, 16.0, 4.0, 90.0);
        // θ = 90°: the w axis points up on screen.
        let f = to_frame(&b, [0.0, -8.0]);
        assert!((f[0] - 1.0).abs() < 1e-12 && f[1].abs() < 1e-12, "{f:?}");
        let d = [3.5, -7.25];
        let back = from_frame(&b, to_frame(&RBox { angle: 33.0, ..b }, d));
        let back2 = from_frame(
            &RBox { angle: 33.0, ..b },
            to_frame(&RBox { angle: 33.0, ..b }, d),
        );
        assert!((back2[0] - d[0]).abs() < 1e-12 && (back2[1] - d[1]).abs() < 1e-12);
        assert!((back[0] - d[0]).abs() > 1e-3, "different frames differ");
    }

    #[test]
    fn target_of_a_rectangle_in_its_own_box_is_full() {
        let b = RBox::new(40.0, 30.0, 30.0, 10.0, 30.0);
        let m = rotated_rect_mask(&b, 80, 60);
        let t = mask_target(&m, &b, 28);
        // All cells but possibly the outermost ring (half a pixel from the
        // sampled edge) are set.
        let inner: usize = (1..27)
            .flat_map(|i| (1..27).map(move |j| (i, j)))
            .map(|(i, j)| t[i * 28 + j] as usize)
            .sum();
        assert_eq!(inner, 26 * 26);
    }

    #[test]
    fn paste_of_a_target_recovers_the_mask() {
        let b = RBox::new(40.3, 31.7, 36.0, 12.0, -57.0);
        let m = rotated_rect_mask(&b, 80, 64);
        // An L: the rectangle plus a blob, boxed by a larger box.
        let blob = Mask::from_fn(80, 64, Rect::new(0, 0, 80, 64), |x, y| {
            (x as f64 - 40.0).hypot(y as f64 - 32.0) < 9.0
        });
        let m = m.or(&blob);
        let roi = RBox::new(40.0, 32.0, 44.0, 22.0, -57.0);
        let t: Vec<f32> = mask_target(&m, &roi, 28)
            .into_iter()
            .map(|v| v as f32)
            .collect();
        let back = paste(&t, 28, &roi, 80, 64, 0.5);
        assert!(back.iou(&m) > 0.9, "IoU {}", back.iou(&m));
        // Nothing outside the RoI.
        assert!(back
            .pixels()
            .all(|(x, y)| roi_contains(&roi, x as f64 + 0.5, y as f64 + 0.5)));
    }

    #[test]
    fn paste_keeps_the_cells_at_least_as_probable_as_the_threshold() {
        let roi = RBox::new(40.0, 32.0, 30.0, 20.0, 20.0);
        let probs = vec![0.45f32; 28 * 28];
        assert!(paste(&probs, 28, &roi, 80, 64, 0.5).is_empty());
        let kept = paste(&probs, 28, &roi, 80, 64, 0.4);
        assert_eq!(kept, rotated_rect_mask(&roi, 80, 64));
    }

    fn roi_contains(b: &RBox, x: f64, y: f64) -> bool {
        let (p, q) = b.to_local((x - b.cx, y - b.cy));
        p.abs() <= b.w / 2.0 + 1e-9 && q.abs() <= b.h / 2.0 + 1e-9
    }
}
