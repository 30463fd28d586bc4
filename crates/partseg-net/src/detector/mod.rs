//! The network's two passes over [`PartNet`]: the training loss on a batch
//! of annotated images ([`train_loss()`], `loss`) and the detection of parts
//! in one image ([`detect()`], `detect`). This module holds what both share:
//! the ground-truth and training-image types, RoI pooling from the FPN
//! level that suits a box's size, and the frames the heads see beside a
//! part's box (its context square and its mask frame).
//!
//! The correlation head sees each part's own RoI features and those of a
//! context square around it ([`context_box`]); it is trained on the
//! positives and run on the kept detections only. Its targets live in the
//! frames the features were pooled in, so they are what they can predict:
//! u is expressed in the RoI's rotated frame and divided by its √(w·h)
//! ([`crate::frame`]); the v's are a sibling map over the context square
//! ([`crate::siblings`]), BCE on its cells and smooth L1 on the sub-cell
//! offsets of the cells that hold a sibling.

mod detect;
mod loss;

pub use detect::{detect, part_score, PartDetection};
pub use loss::{nearest_form, train_loss, LossParts};

use crate::config::NetConfig;
use crate::model::PartNet;
use crate::roi_align::{CpuMap, RoiAlignRotated};
use burn::tensor::{Device, Int, Tensor, TensorData};
use partseg_core::mask::Mask;
use partseg_core::rbox::RBox;

/// A ground-truth part of a training image (image pixels, image axes).
#[derive(Clone, Debug)]
pub struct GtPart {
    /// The rotated box the detector is trained to draw: of the part's
    /// visible pixels (what can be seen is what it boxes), or of the
    /// complete part ([`crate::config::NetConfig::complete_boxes`]).
    pub rbox: RBox,
    /// Class index in `0..num_classes`.
    pub class: usize,
    /// Visible pixels.
    pub mask: Mask,
    /// u = φ − φ̂.
    pub u: [f64; 2],
    /// v to each sibling part's complete centre.
    pub v: Vec<[f64; 2]>,
}

/// A training image: pixels already normalised ([`normalise`]), row-major.
#[derive(Clone, Debug)]
pub struct TrainImage {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<f32>,
    pub parts: Vec<GtPart>,
}

/// Gray level (0–255) → network input.
pub fn normalise(v: u8) -> f32 {
    (v as f32 / 255.0 - 0.5) / 0.25
}

fn floats<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .expect("f32 tensor")
}

fn ints(idx: &[usize], device: &Device) -> Tensor<1, Int> {
    let v: Vec<i64> = idx.iter().map(|&i| i as i64).collect();
    Tensor::from_data(TensorData::new(v, [idx.len()]), device)
}

fn tensor<const D: usize>(v: Vec<f32>, shape: [usize; D], device: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(v, shape), device)
}

/// The FPN level (0-based) a box is pooled from: level
/// ⌊log2(√(wh) / canonical)⌋, clamped to the levels there are
/// ([`crate::config::RoiConfig::pool_canonical`]).
fn level_of(b: &RBox, canonical: f64, levels: usize) -> usize {
    let l = ((b.w * b.h).sqrt().max(1e-6) / canonical).log2().floor();
    l.clamp(0.0, (levels - 1) as f64) as usize
}

/// The indices of `boxes` at each of `levels` levels ([`level_of`]), each
/// ascending.
fn by_level(boxes: &[RBox], canonical: f64, levels: usize) -> Vec<Vec<usize>> {
    let mut out = vec![Vec::new(); levels];
    for (i, b) in boxes.iter().enumerate() {
        out[level_of(b, canonical, levels)].push(i);
    }
    out
}

/// RoIAlign of `boxes` from one image's FPN maps (`[1, F, H, W]` each), each
/// box from its level, in the order of `boxes`.
fn pool(
    feats: &[Tensor<4>],
    strides: &[f64],
    canonical: f64,
    boxes: &[RBox],
    op: RoiAlignRotated,
) -> Tensor<4> {
    let device = feats[0].device();
    let f = feats[0].dims()[1];
    let mut order = Vec::with_capacity(boxes.len());
    let mut parts = Vec::new();
    let levels = by_level(boxes, canonical, feats.len());
    for (l, (feat, idx)) in feats.iter().zip(levels).enumerate() {
        if idx.is_empty() {
            continue;
        }
        let arr: Vec<[f64; 5]> = idx.iter().map(|&i| boxes[i].to_array()).collect();
        parts.push(op.pool(feat.clone(), &arr, strides[l]));
        order.extend(idx);
    }
    if parts.is_empty() {
        return Tensor::zeros([0, f, op.size, op.size], &device);
    }
    let pooled = Tensor::cat(parts, 0);
    // pooled row k holds box order[k]; invert.
    let mut inv = vec![0; boxes.len()];
    for (k, &i) in order.iter().enumerate() {
        inv[i] = k;
    }
    pooled.select(0, ints(&inv, &device))
}

/// [`pool`] at inference, from CPU copies of the FPN maps
/// ([`CpuMap`]): the same values, without gather tensors or gradients.
fn pool_cpu(
    maps: &[CpuMap],
    strides: &[f64],
    canonical: f64,
    boxes: &[RBox],
    op: RoiAlignRotated,
    device: &Device,
) -> Tensor<4> {
    let (c, p) = (maps[0].channels(), op.size);
    let per_roi = c * p * p;
    let mut out = vec![0.0f32; boxes.len() * per_roi];
    let levels = by_level(boxes, canonical, maps.len());
    for (l, (map, idx)) in maps.iter().zip(levels).enumerate() {
        let arr: Vec<[f64; 5]> = idx.iter().map(|&i| boxes[i].to_array()).collect();
        let pooled = op.pool_cpu(map, &arr, strides[l]);
        for (k, &i) in idx.iter().enumerate() {
            out[i * per_roi..(i + 1) * per_roi]
                .copy_from_slice(&pooled[k * per_roi..(k + 1) * per_roi]);
        }
    }
    tensor(out, [boxes.len(), c, p, p], device)
}

/// The square around part box `b` that the correlation head sees beside
/// the box itself (side: [`crate::config::RoiConfig::corr_context`]),
/// turned like `b` so that its features share `b`'s frame.
pub fn context_box(cfg: &NetConfig, b: &RBox) -> RBox {
    let side = (cfg.roi.corr_context * b.w.max(b.h)).max(cfg.roi.corr_min_context);
    RBox::new(b.cx, b.cy, side, side, b.angle)
}

/// The pooling of the first backbone stage for a `mask_fine` head: one
/// bilinear sample per cell of the mask's grid, whose cells (1–3 px on the
/// catalog's parts) are about the stage's 2-px stride.
fn fine_op(cfg: &NetConfig) -> RoiAlignRotated {
    RoiAlignRotated {
        size: cfg.roi.mask_side(),
        sampling: 1,
    }
}

/// The frame of the mask head for part box `b`: `b` grown on every side by
/// [`crate::config::RoiConfig::mask_margin`] · √(wh), so that a box a
/// little short of its part does not cut the part's mask.
pub fn mask_box(cfg: &NetConfig, b: &RBox) -> RBox {
    grown(b, cfg.roi.mask_margin)
}

/// The frame the box head pools for part box `b`: `b` grown on every side
/// by [`crate::config::RoiConfig::box_margin`] · √(wh), so that the head
/// sees the part's surroundings.
pub fn box_frame(cfg: &NetConfig, b: &RBox) -> RBox {
    grown(b, cfg.roi.box_margin)
}

/// `b` grown on every side by `margin` · √(wh), turned like `b`.
fn grown(b: &RBox, margin: f64) -> RBox {
    let pad = 2.0 * margin * (b.w * b.h).sqrt();
    RBox::new(b.cx, b.cy, b.w + pad, b.h + pad, b.angle)
}

impl PartNet {
    /// The device the parameters live on.
    pub fn box_head_device(&self) -> Device {
        use burn::module::Module;
        self.devices()
            .into_iter()
            .next()
            .expect("a module with parameters")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boxes_are_pooled_from_the_finest_level_they_span_enough_cells_of() {
        let sq = |s: f64| RBox::new(0.0, 0.0, s, s, 20.0);
        let lv = |s: f64| level_of(&sq(s), 56.0, 3);
        assert_eq!((lv(20.0), lv(72.0), lv(111.0)), (0, 0, 0));
        assert_eq!((lv(112.0), lv(223.0)), (1, 1));
        assert_eq!((lv(224.0), lv(2000.0)), (2, 2), "clamped to the last level");
        let thin = RBox::new(0.0, 0.0, 200.0, 16.0, 0.0);
        assert_eq!(level_of(&thin, 56.0, 3), 0, "√(wh) = 57, not the long side");
    }

    #[test]
    fn models_without_pool_canonical_keep_the_anchor_level_rule() {
        let mut json = serde_json::to_value(NetConfig::preset("default", 1, 2).unwrap()).unwrap();
        json["roi"]
            .as_object_mut()
            .unwrap()
            .remove("pool_canonical");
        let old: NetConfig = serde_json::from_value(json).unwrap();
        for s in (4..400).map(|s| s as f64 + 0.3) {
            // The rule of format 4: the level whose anchor size (16, 32,
            // 64) is nearest in log scale.
            let anchor_rule = ((s / 16.0).log2().round()).clamp(0.0, 2.0) as usize;
            let b = RBox::new(0.0, 0.0, s, s, 0.0);
            assert_eq!(
                level_of(&b, old.roi.pool_canonical, 3),
                anchor_rule,
                "side {s}"
            );
        }
    }

    #[test]
    fn context_square_is_centred_turned_and_at_least_the_minimum() {
        let cfg = NetConfig::preset("default", 1, 2).unwrap();
        let long = RBox::new(100.0, 50.0, 120.0, 12.0, 30.0);
        let c = context_box(&cfg, &long);
        assert_eq!((c.cx, c.cy, c.angle), (100.0, 50.0, 30.0));
        assert_eq!((c.w, c.h), (300.0, 300.0), "2.5 × the long side");
        let small = context_box(&cfg, &RBox::new(0.0, 0.0, 20.0, 10.0, -45.0));
        assert_eq!((small.w, small.h), (256.0, 256.0), "the minimum side");
    }

    #[test]
    fn mask_frame_grows_every_side_by_the_margin() {
        let mut cfg = NetConfig::preset("default", 1, 2).unwrap();
        let b = RBox::new(100.0, 50.0, 60.0, 15.0, 30.0);
        cfg.roi.mask_margin = 0.1;
        let m = mask_box(&cfg, &b);
        assert_eq!((m.cx, m.cy, m.angle), (100.0, 50.0, 30.0));
        // √(60 · 15) = 30: 3 px more on each side.
        assert!(
            (m.w - 66.0).abs() < 1e-12 && (m.h - 21.0).abs() < 1e-12,
            "{m:?}"
        );
        cfg.roi.mask_margin = 0.0;
        assert_eq!(mask_box(&cfg, &b), b);
    }

    #[test]
    fn box_frame_grows_by_its_own_margin_only() {
        let mut cfg = NetConfig::preset("default", 1, 2).unwrap();
        let b = RBox::new(100.0, 50.0, 60.0, 15.0, 30.0);
        assert_eq!(box_frame(&cfg, &b), b, "the presets pool the box itself");
        cfg.roi.box_margin = 0.25;
        let f = box_frame(&cfg, &b);
        // 7.5 px more on each side; the mask frame keeps its own margin.
        assert_eq!(
            (f.cx, f.cy, f.w, f.h, f.angle),
            (100.0, 50.0, 75.0, 30.0, 30.0)
        );
        assert_eq!(mask_box(&cfg, &b), b);
    }
}
