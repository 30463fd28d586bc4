//! Rotated RoIAlign with detectron2's `ROIAlignRotated` semantics,
//! differentiable w.r.t. the features: on autodiff flex (training on the
//! CPU) as one operation with a hand-written gradient (`flex.rs`), on every
//! other backend from burn tensor ops (no custom kernel).
//!
//! Semantics (detectron2 `layers/csrc/ROIAlignRotated`, always "aligned"):
//! a box `(cx, cy, w, h, angle°)` in image pixels is scaled by `1/stride`
//! and shifted by −0.5 so that feature cell `i` has its centre at `i`; the
//! box is split into `P×P` bins, each bin sampled at `s×s` regularly placed
//! points that are averaged. A bin-frame point `(xx, yy)` maps to the
//! feature map by a rotation of `angle` counter-clockwise on screen:
//! `x = yy·sin θ + xx·cos θ + cx`, `y = yy·cos θ − xx·sin θ + cy`.
//! Points with `x < −1`, `x > W`, `y < −1` or `y > H` read 0; others are
//! clamped into `[0, W−1] × [0, H−1]` and interpolated bilinearly.
//!
//! Implementation: like detectron2's CPU kernel, the bilinear corners and
//! weights of every sample point are precomputed on the CPU (boxes are
//! constants: no gradient flows to them, as in detectron2). From tensor
//! ops ([`RoiAlignRotated::pool_tensor`]) the pooling is then a single
//! `select` of all corner cells from the channels-last `[H·W, C]` map
//! and, per bin, a `[1, taps] × [taps, C]` product with the
//! weights (which carry the 1/(s·s) of the bin mean and are 0 for points
//! beyond the map). Its gradient is burn's scatter-add of `select`, on
//! every backend, with none of the index arithmetic that a generic
//! `grid_sample_2d` would differentiate through.
//!
//! Why channels last and a product: `select` then copies and scatters whole
//! rows of C values instead of single values C times, and the product's
//! gradient needs no broadcast of the weights, where a multiply-and-sum's
//! builds a tensor of ones the size of all taps. Pooling and its gradient
//! on a training crop's load (11 000 bins of 16 taps, 64 channels, 20
//! passes) took 1.2 s of CPU against 1.9 s for the `[C, H·W]` select with
//! a multiply-and-sum (with [`crate::keep_freed_memory`] for both).

use burn::tensor::{Int, Tensor, TensorData};
use rayon::prelude::*;

mod flex;

/// Pooling geometry: output `size × size` bins, `sampling` × `sampling`
/// points per bin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoiAlignRotated {
    pub size: usize,
    pub sampling: usize,
}

impl RoiAlignRotated {
    /// Pools `boxes` (image pixels, `[cx, cy, w, h, angle°]`) from one
    /// image's feature map `features` of shape `[1, C, H, W]` whose cells
    /// are `stride` pixels wide. Returns `[R, C, size, size]`. On autodiff
    /// flex (training on the CPU) this is one operation with a hand-written
    /// gradient (`flex.rs`); elsewhere [`RoiAlignRotated::pool_tensor`].
    pub fn pool(&self, features: Tensor<4>, boxes: &[[f64; 5]], stride: f64) -> Tensor<4> {
        match flex::pool(*self, &features, boxes, stride) {
            Some(out) => out,
            None => self.pool_tensor(features, boxes, stride),
        }
    }

    /// [`RoiAlignRotated::pool`] from burn tensor ops, differentiable on
    /// every backend.
    pub fn pool_tensor(&self, features: Tensor<4>, boxes: &[[f64; 5]], stride: f64) -> Tensor<4> {
        let [_, c, h, w] = features.dims();
        let device = features.device();
        let p = self.size;
        if boxes.is_empty() {
            return Tensor::zeros([0, c, p, p], &device);
        }
        let (idx, wts) = self.corners(boxes, stride, h, w);
        let per_bin = 4 * self.sampling * self.sampling;
        let bins = boxes.len() * p * p;
        let idx = Tensor::<1, Int>::from_data(TensorData::new(idx, [bins * per_bin]), &device);
        let wts = Tensor::<3>::from_data(TensorData::new(wts, [bins, 1, per_bin]), &device);
        let cells = features
            .reshape([c, h * w])
            .swap_dims(0, 1)
            .select(0, idx)
            .reshape([bins, per_bin, c]);
        wts.matmul(cells)
            .reshape([boxes.len(), p * p, c])
            .swap_dims(1, 2)
            .reshape([boxes.len(), c, p, p])
    }

    /// For every (roi, bin row, bin column, sample, corner): the flat cell
    /// index and the bilinear weight divided by the samples per bin.
    fn corners(&self, boxes: &[[f64; 5]], stride: f64, h: usize, w: usize) -> (Vec<i64>, Vec<f32>) {
        let n = boxes.len() * self.size * self.size * self.sampling * self.sampling * 4;
        let (mut idx, mut wts) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for b in boxes {
            self.box_corners(b, stride, h, w, &mut idx, &mut wts);
        }
        (idx, wts)
    }

    /// [`RoiAlignRotated::corners`] of one box, appended to `idx` and `wts`.
    fn box_corners(
        &self,
        b: &[f64; 5],
        stride: f64,
        h: usize,
        w: usize,
        idx: &mut Vec<i64>,
        wts: &mut Vec<f32>,
    ) {
        let (p, s) = (self.size, self.sampling);
        let count = (s * s) as f64;
        let cx = b[0] / stride - 0.5;
        let cy = b[1] / stride - 0.5;
        let (bw, bh) = (b[2] / stride, b[3] / stride);
        let (sin, cos) = b[4].to_radians().sin_cos();
        // Sample k of bin `bin` along an axis of length `len`.
        let at = |len: f64, bin: usize, k: usize| {
            -len / 2.0 + bin as f64 * len / p as f64 + (k as f64 + 0.5) * len / (p * s) as f64
        };
        for ph in 0..p {
            for pw in 0..p {
                for iy in 0..s {
                    let yy = at(bh, ph, iy);
                    for ix in 0..s {
                        let xx = at(bw, pw, ix);
                        let y = yy * cos - xx * sin + cy;
                        let x = yy * sin + xx * cos + cx;
                        for (i, wt) in bilinear(x, y, w, h) {
                            idx.push(i as i64);
                            wts.push((wt / count) as f32);
                        }
                    }
                }
            }
        }
    }
}

/// A `[1, C, H, W]` feature map copied to the CPU channels-last, for
/// pooling at inference without building gather tensors: each bilinear
/// corner then reads C contiguous values.
pub struct CpuMap {
    c: usize,
    h: usize,
    w: usize,
    hwc: Vec<f32>,
}

impl CpuMap {
    pub fn new(features: &Tensor<4>) -> CpuMap {
        let [_, c, h, w] = features.dims();
        // The backend lays the channels last (one contiguous run per cell,
        // what the pooling reads) faster than a loop here would.
        let hwc = features
            .clone()
            .permute([0, 2, 3, 1])
            .into_data()
            .convert::<f32>()
            .try_to_vec::<f32>()
            .expect("f32 features");
        CpuMap { c, h, w, hwc }
    }

    pub fn channels(&self) -> usize {
        self.c
    }

    /// Cells in the map (rows × columns).
    pub fn cells(&self) -> usize {
        self.h * self.w
    }

    pub fn cols(&self) -> usize {
        self.w
    }

    /// The C values of cell `index` (row-major: `row · W + column`).
    pub fn cell(&self, index: usize) -> &[f32] {
        &self.hwc[index * self.c..(index + 1) * self.c]
    }
}

impl RoiAlignRotated {
    /// [`RoiAlignRotated::pool`] on a [`CpuMap`], without gradients:
    /// `[R, C, size, size]` values, row-major. Boxes are independent, so
    /// they are pooled in chunks across the cores, straight into the
    /// output, 16 channels at a time in registers (a dense scene's 1 500
    /// proposals on 2 cores: 60 ms on one core, 30 ms in chunks, 20 ms
    /// with the blocks; `cargo run --release -p partseg-net --example
    /// poolbench`).
    pub fn pool_cpu(&self, map: &CpuMap, boxes: &[[f64; 5]], stride: f64) -> Vec<f32> {
        let per_roi = map.c * self.size * self.size;
        let mut out = vec![0.0f32; boxes.len() * per_roi];
        let chunk = boxes.len().div_ceil(rayon::current_num_threads()).max(1);
        out.par_chunks_mut(chunk * per_roi)
            .zip(boxes.par_chunks(chunk))
            .for_each(|(out, b)| self.pool_chunk(map, b, stride, out));
        out
    }

    /// Pools `boxes` into `out` (`[boxes, C, size, size]`).
    fn pool_chunk(&self, map: &CpuMap, boxes: &[[f64; 5]], stride: f64, out: &mut [f32]) {
        let (c, cells) = (map.c, self.size * self.size);
        let per_bin = 4 * self.sampling * self.sampling;
        let (mut idx, mut wts) = (Vec::new(), Vec::new());
        for (b, roi) in boxes.iter().zip(out.chunks_mut(c * cells)) {
            idx.clear();
            wts.clear();
            self.box_corners(b, stride, map.h, map.w, &mut idx, &mut wts);
            for cell in 0..cells {
                let taps = cell * per_bin..(cell + 1) * per_bin;
                let (idx, wts) = (&idx[taps.clone()], &wts[taps]);
                // Channel blocks of BLOCK keep the sums in registers;
                // every channel adds its taps in tap order, as before.
                let mut c0 = 0;
                while c0 < c {
                    let n = BLOCK.min(c - c0);
                    let acc = if n == BLOCK {
                        block_sum::<BLOCK>(map, c0, idx, wts)
                    } else {
                        let mut acc = [0.0f32; BLOCK];
                        for (&i, &wt) in idx.iter().zip(wts).filter(|t| *t.1 != 0.0) {
                            let v = &map.hwc[i as usize * c + c0..][..n];
                            acc.iter_mut().zip(v).for_each(|(a, &v)| *a += wt * v);
                        }
                        acc
                    };
                    for (j, &a) in acc[..n].iter().enumerate() {
                        roi[(c0 + j) * cells + cell] = a;
                    }
                    c0 += n;
                }
            }
        }
    }
}

/// Channels summed at once by [`RoiAlignRotated::pool_cpu`].
const BLOCK: usize = 16;

/// Σ over taps of weight × the `N` channels from `c0` of the tap's cell.
fn block_sum<const N: usize>(map: &CpuMap, c0: usize, idx: &[i64], wts: &[f32]) -> [f32; N] {
    let mut acc = [0.0f32; N];
    for (&i, &wt) in idx.iter().zip(wts) {
        if wt != 0.0 {
            let v: &[f32; N] = map.hwc[i as usize * map.c + c0..][..N]
                .try_into()
                .expect("N channels");
            for j in 0..N {
                acc[j] += wt * v[j];
            }
        }
    }
    acc
}

/// detectron2's `bilinear_interpolate` rule: the four corner cells and
/// weights of point `(x, y)` (cell centres at integers); beyond
/// `[−1, W] × [−1, H]` all weights are 0, otherwise the point is clamped
/// into the map.
fn bilinear(x: f64, y: f64, w: usize, h: usize) -> [(usize, f64); 4] {
    if y < -1.0 || y > h as f64 || x < -1.0 || x > w as f64 {
        return [(0, 0.0); 4];
    }
    let clamp = |v: f64, n: usize| -> (usize, usize, f64) {
        let v = v.max(0.0);
        let lo = v as usize;
        if lo >= n - 1 {
            (n - 1, n - 1, 0.0)
        } else {
            (lo, lo + 1, v - lo as f64)
        }
    };
    let (x0, x1, lx) = clamp(x, w);
    let (y0, y1, ly) = clamp(y, h);
    let (hx, hy) = (1.0 - lx, 1.0 - ly);
    [
        (y0 * w + x0, hy * hx),
        (y0 * w + x1, hy * lx),
        (y1 * w + x0, ly * hx),
        (y1 * w + x1, ly * lx),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Device;

    fn device() -> Device {
        Device::flex()
    }

    fn to_vec(t: Tensor<4>) -> Vec<f32> {
        t.into_data().try_to_vec::<f32>().unwrap()
    }

    /// Feature map f(c, y, x) = a_c + b·x + d·y on cell centres.
    fn ramp(h: usize, w: usize, device: &Device) -> Tensor<4> {
        let mut v = Vec::new();
        for c in 0..2 {
            for y in 0..h {
                for x in 0..w {
                    v.push(c as f32 * 100.0 + 2.0 * x as f32 + 3.0 * y as f32);
                }
            }
        }
        Tensor::from_data(TensorData::new(v, [1, 2, h, w]), device)
    }

    #[test]
    fn axis_aligned_box_on_ramp_gives_bin_centres() {
        // A bilinear ramp is reproduced exactly by bilinear sampling, and the
        // mean of the samples of a bin is the ramp at the bin centre.
        let d = device();
        let op = RoiAlignRotated {
            size: 2,
            sampling: 2,
        };
        // Box 8×4 px centred at (10, 6) on a stride-2 map: feature coords
        // centre (4.5, 2.5), size 4×2, bins 2×1, bin centres x ∈ {3.5, 5.5},
        // y ∈ {2.0, 3.0}.
        let out = to_vec(op.pool(ramp(8, 12, &d), &[[10.0, 6.0, 8.0, 4.0, 0.0]], 2.0));
        let f = |c: f32, x: f32, y: f32| c * 100.0 + 2.0 * x + 3.0 * y;
        let expect = [
            f(0.0, 3.5, 2.0),
            f(0.0, 5.5, 2.0),
            f(0.0, 3.5, 3.0),
            f(0.0, 5.5, 3.0),
            f(1.0, 3.5, 2.0),
            f(1.0, 5.5, 2.0),
            f(1.0, 3.5, 3.0),
            f(1.0, 5.5, 3.0),
        ];
        for (a, b) in out.iter().zip(expect) {
            assert!((a - b).abs() < 1e-4, "{out:?} vs {expect:?}");
        }
    }

    /// Random values in [−1, 1) for a `[C, H, W]` map and `n` random boxes
    /// for a stride of 4, some partly or wholly beyond the map.
    pub(super) fn random_map_and_boxes(
        seed: u64,
        [c, h, w]: [usize; 3],
        n: usize,
    ) -> (Vec<f32>, Vec<[f64; 5]>) {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let v: Vec<f32> = (0..c * h * w).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let boxes = (0..n)
            .map(|_| {
                [
                    rng.gen_range(-10.0..60.0),
                    rng.gen_range(-10.0..40.0),
                    rng.gen_range(2.0..50.0),
                    rng.gen_range(2.0..30.0),
                    rng.gen_range(-180.0..180.0),
                ]
            })
            .collect();
        (v, boxes)
    }

    #[test]
    fn cpu_pooling_equals_tensor_pooling() {
        // Two full channel blocks and a part one.
        let (c, h, w) = (2 * BLOCK + 5, 9, 13);
        let (v, boxes) = random_map_and_boxes(5, [c, h, w], 6);
        let f = Tensor::<4>::from_data(TensorData::new(v, [1, c, h, w]), &device());
        let op = RoiAlignRotated {
            size: 3,
            sampling: 2,
        };
        let want = to_vec(op.pool_tensor(f.clone(), &boxes, 4.0));
        let got = op.pool_cpu(&CpuMap::new(&f), &boxes, 4.0);
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).abs() < 1e-5, "{g} vs {w}");
        }
    }

    #[test]
    fn rotation_by_90_degrees_transposes() {
        // A square box rotated by 90° CCW on screen: the box's x axis points
        // up (−y) and its y axis points right (+x), so the pooled grid is
        // the upright one transposed and flipped.
        let d = device();
        let op = RoiAlignRotated {
            size: 3,
            sampling: 1,
        };
        let feat = ramp(32, 32, &d);
        let b0 = [16.0, 16.0, 6.0, 6.0, 0.0];
        let b90 = [16.0, 16.0, 6.0, 6.0, 90.0];
        let o0 = to_vec(op.pool(feat.clone(), &[b0], 1.0));
        let o90 = to_vec(op.pool(feat, &[b90], 1.0));
        for i in 0..3 {
            for j in 0..3 {
                // Bin (row i, col j) of the rotated box sits where bin
                // (row 2−j, col i) of the upright box sits.
                let a = o90[i * 3 + j];
                let b = o0[(2 - j) * 3 + i];
                assert!((a - b).abs() < 1e-4, "bin ({i},{j}): {a} vs {b}");
            }
        }
        // And explicitly: bin (0, 0) of the 90° box is at screen offset
        // (xx, yy) = (−2, −2) ↦ (x, y) = (yy·1 + 0, −xx·1 + 0) = (−2, +2).
        let (x, y) = (15.5 - 2.0, 15.5 + 2.0);
        assert!((o90[0] - (2.0 * x + 3.0 * y)).abs() < 1e-4, "{o90:?}");
    }

    #[test]
    fn points_beyond_the_map_read_zero_and_border_clamps() {
        let d = device();
        let op = RoiAlignRotated {
            size: 1,
            sampling: 1,
        };
        let feat = ramp(4, 4, &d);
        // Centre at feature coord (−2.5, 1.5): x < −1 → 0.
        let out = to_vec(op.pool(feat.clone(), &[[-2.0, 2.0, 1.0, 1.0, 0.0]], 1.0));
        assert_eq!(out[0], 0.0);
        // Centre at feature coord (−0.5, 1.5): clamped to x = 0.
        let out = to_vec(op.pool(feat, &[[0.0, 2.0, 1.0, 1.0, 0.0]], 1.0));
        assert!((out[0] - 4.5).abs() < 1e-5, "{out:?}");
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let d = device().autodiff();
        let op = RoiAlignRotated {
            size: 2,
            sampling: 2,
        };
        let (h, w) = (6, 7);
        let base: Vec<f32> = (0..h * w).map(|i| ((i * 37) % 11) as f32 * 0.3).collect();
        let boxes = [[6.3, 5.1, 5.0, 3.0, 30.0], [3.0, 9.0, 4.0, 6.0, -75.0]];
        // Loss = Σ weight_k · out_k with fixed distinct weights.
        let loss_of = |feat: Tensor<4>| {
            let out = op.pool(feat, &boxes, 1.5);
            let n = out.dims().iter().product::<usize>();
            let wts: Vec<f32> = (0..n).map(|k| 1.0 + k as f32 * 0.1).collect();
            let wts = Tensor::<1>::from_data(TensorData::new(wts, [n]), &out.device());
            (out.reshape([n]) * wts).sum()
        };
        let feat =
            Tensor::<4>::from_data(TensorData::new(base.clone(), [1, 1, h, w]), &d).require_grad();
        let grads = loss_of(feat.clone()).backward();
        let g = feat
            .grad(&grads)
            .unwrap()
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        let plain = Device::flex();
        let eval = |v: Vec<f32>| {
            let t = Tensor::<4>::from_data(TensorData::new(v, [1, 1, h, w]), &plain);
            loss_of(t).into_scalar::<f32>() as f64
        };
        let eps = 1e-2;
        let mut nonzero = 0;
        for i in 0..h * w {
            let mut up = base.clone();
            up[i] += eps;
            let mut dn = base.clone();
            dn[i] -= eps;
            let fd = (eval(up) - eval(dn)) / (2.0 * eps as f64);
            assert!(
                (fd - g[i] as f64).abs() < 2e-2,
                "cell {i}: fd {fd} vs autodiff {}",
                g[i]
            );
            nonzero += (g[i].abs() > 1e-6) as usize;
        }
        assert!(nonzero > 5, "gradient reaches the sampled cells");
    }
}
