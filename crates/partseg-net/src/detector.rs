//! The network's two passes over [`PartNet`]: the training loss on a batch
//! of annotated images, and detection of parts in one image.
//!
//! Per image, the RPN is trained on 256 anchors sampled by rotated IoU;
//! its proposals (plus the ground-truth boxes, so that the RoI heads see
//! positives from the first step) are matched to the ground-truth parts at
//! IoU ≥ 0.5 and sampled (64 per image, up to half positives). RoIs are
//! pooled from the FPN level that suits their size.
//!
//! The correlation head sees each part's own RoI features and those of a
//! context square around it ([`context_box`]); it is trained on the
//! positives and run on the kept detections only. Its targets live in the
//! frames the features were pooled in, so they are what they can predict:
//! u is expressed in the RoI's rotated frame and divided by its √(w·h)
//! ([`crate::frame`]); the v's are a sibling map over the context square
//! ([`crate::siblings`]), BCE on its cells and smooth L1 on the sub-cell
//! offsets of the cells that hold a sibling.

use crate::config::{NetConfig, ROI_BOX_WEIGHTS, RPN_BOX_WEIGHTS};
use crate::frame;
use crate::losses::{bce_with_logits, cross_entropy, smooth_l1};
use crate::matcher::{match_boxes, sample, Label};
use crate::mirror::Flip;
use crate::model::{PartNet, FINE_STRIDE};
use crate::proposals::{deltas_at, proposals_of};
use crate::roi_align::{CpuMap, RoiAlignRotated};
use crate::siblings::{self, SiblingMap};
use burn::tensor::activation::{sigmoid, softmax};
use burn::tensor::{Device, Int, Tensor, TensorData};
use partseg_core::mask::Mask;
use partseg_core::rbox::{decode_deltas, encode_deltas, nms, RBox};
use rand::Rng;
use std::borrow::Cow;

/// A ground-truth part of a training image (image pixels, image axes).
#[derive(Clone, Debug)]
pub struct GtPart {
    /// Rotated box of the part's visible pixels (what can be seen is what
    /// the detector is trained to box).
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

/// The loss terms of one step, for logs.
#[derive(Clone, Copy, Debug, Default)]
pub struct LossParts {
    pub rpn_cls: f32,
    pub rpn_box: f32,
    pub cls: f32,
    pub rbox: f32,
    pub mask: f32,
    /// u and the sibling offsets.
    pub offset: f32,
    /// The sibling map's cells.
    pub siblings: f32,
}

impl LossParts {
    pub fn total(&self) -> f32 {
        self.rpn_cls + self.rpn_box + self.cls + self.rbox + self.mask + self.offset + self.siblings
    }

    /// Adds `w` times every term of `o` (a batch's mean of per-image terms).
    pub fn add_scaled(&mut self, o: &LossParts, w: f32) {
        self.rpn_cls += w * o.rpn_cls;
        self.rpn_box += w * o.rpn_box;
        self.cls += w * o.cls;
        self.rbox += w * o.rbox;
        self.mask += w * o.mask;
        self.offset += w * o.offset;
        self.siblings += w * o.siblings;
    }
}

/// One detected part.
#[derive(Clone, Debug)]
pub struct PartDetection {
    pub class: usize,
    /// `class_prob` times `mask_quality` to the power
    /// [`crate::config::RoiConfig::mask_score_power`].
    pub score: f64,
    pub class_prob: f64,
    /// The mean probability of the mask pixels kept (`mask_quality`), kept
    /// apart so that `partseg tune` can rescore without the network.
    pub mask_quality: f64,
    pub rbox: RBox,
    /// The frame of the mask: `rbox` grown by the margin ([`mask_box`]).
    pub mask_box: RBox,
    /// Mask probabilities on the `side × side` grid of `mask_box`'s frame
    /// (paste with [`frame::paste`]).
    pub probs: Vec<f32>,
    pub side: usize,
    /// u, image axes, pixels.
    pub u: [f64; 2],
    /// The valid v's, image axes, pixels: `siblings` read at the class's
    /// threshold ([`crate::config::RoiConfig::sibling_thresh_of`]).
    pub v: Vec<[f64; 2]>,
    pub siblings: SiblingMap,
}

fn scalar(t: &Tensor<1>) -> f32 {
    t.clone().into_scalar::<f32>()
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

/// `dst` rewritten as the equivalent rectangle — `(w, h, θ + k·180°)` or
/// `(h, w, θ + 90° + k·180°)` — whose angle is nearest `src`'s, so that
/// the regression target's angle delta lies in [−45°, 45°]. Without it a
/// box at 89° and its match at −89° (two degrees apart) would be told to
/// turn by 178°, and near-square parts by up to 90°.
pub fn nearest_form(src: &RBox, dst: &RBox) -> RBox {
    let wrap = |a: f64| (a + 180.0).rem_euclid(360.0) - 180.0;
    let d = wrap(dst.angle - src.angle);
    // Quarter turns (k) that bring d into [−45, 45].
    let k = (d / 90.0).round();
    let angle = src.angle + d - k * 90.0;
    if (k as i64).rem_euclid(2) == 1 {
        RBox::new(dst.cx, dst.cy, dst.h, dst.w, angle)
    } else {
        RBox::new(dst.cx, dst.cy, dst.w, dst.h, angle)
    }
}

/// The FPN level (0-based) a box is pooled from: level
/// ⌊log2(√(wh) / canonical)⌋, clamped to the levels there are
/// ([`RoiConfig::pool_canonical`]).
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

/// Everything the RPN gives for a batch, on the CPU, per image and level.
struct RpnCpu {
    anchors: Vec<Vec<RBox>>,
    logits: Vec<Vec<Vec<f32>>>,
    deltas: Vec<Vec<Vec<f32>>>,
}

impl RpnCpu {
    fn proposals(&self, b: usize, pre: usize, post: usize, nms_thresh: f64) -> Vec<(RBox, f32)> {
        let tables: Vec<_> = (0..self.anchors.len())
            .map(|l| move |k: usize| (self.anchors[l][k], deltas_at(&self.deltas[b][l], k)))
            .collect();
        proposals_of(&self.logits[b], &tables, pre, post, nms_thresh)
    }
}

/// The RPN of one image at inference: every anchor's objectness, and the
/// head's hidden map (channels last) from which [`RpnLazy::proposals`]
/// computes the box deltas of the anchors ranked into the pre-NMS best
/// only. The deltas 1×1 convolution over every cell of the stride-4 map,
/// and copying its million rows out, took ~15% of the backbone + RPN time.
struct RpnLazy {
    logits: Vec<Vec<f32>>,
    hidden: Vec<CpuMap>,
    /// The deltas convolution as `[5A, F]` weights and `[5A]` biases.
    weights: Vec<f32>,
    bias: Vec<f32>,
}

impl RpnLazy {
    fn new(net: &PartNet, feats: &[Tensor<4>]) -> RpnLazy {
        let (weights, bias) = net.rpn.delta_params();
        let (logits, hidden) = net
            .rpn
            .objectness(feats)
            .into_iter()
            .map(|(obj, t)| (floats(obj), CpuMap::new(&t)))
            .unzip();
        RpnLazy {
            logits,
            hidden,
            weights,
            bias,
        }
    }

    /// Deltas of anchor `k` of a level whose hidden map is `t`: kind
    /// `k / cells` at cell `k % cells` ([`crate::anchors`]' order).
    fn deltas(&self, t: &CpuMap, k: usize) -> [f64; 5] {
        let (kind, cell) = (k / t.cells(), k % t.cells());
        let x = t.cell(cell);
        std::array::from_fn(|j| {
            let o = 5 * kind + j;
            let w = &self.weights[o * x.len()..(o + 1) * x.len()];
            let dot: f32 = w.iter().zip(x).map(|(a, b)| a * b).sum();
            (dot + self.bias[o]) as f64
        })
    }

    fn proposals(&self, cfg: &NetConfig) -> Vec<RBox> {
        let strides = cfg.strides();
        let tables: Vec<_> = self
            .hidden
            .iter()
            .enumerate()
            .map(|(l, t)| {
                move |k: usize| {
                    let anchor = cfg.anchors.anchor(l, strides[l], t.cols(), k, t.cells());
                    (anchor, self.deltas(t, k))
                }
            })
            .collect();
        let (pre, post) = (cfg.rpn.pre_nms_test, cfg.rpn.post_nms_test);
        proposals_of(&self.logits, &tables, pre, post, cfg.rpn.nms)
            .into_iter()
            .map(|p| p.0)
            .collect()
    }
}

fn rpn_to_cpu(cfg: &NetConfig, feats: &[Tensor<4>], rpn: &[(Tensor<2>, Tensor<3>)]) -> RpnCpu {
    let strides = cfg.strides();
    let batch = rpn[0].0.dims()[0];
    let mut out = RpnCpu {
        anchors: Vec::new(),
        logits: vec![Vec::new(); batch],
        deltas: vec![Vec::new(); batch],
    };
    for (l, (obj, del)) in rpn.iter().enumerate() {
        let [_, _, h, w] = feats[l].dims();
        out.anchors.push(cfg.anchors.level(l, strides[l], h, w));
        let n = obj.dims()[1];
        let o = floats(obj.clone().detach());
        let d = floats(del.clone().detach());
        for b in 0..batch {
            out.logits[b].push(o[b * n..(b + 1) * n].to_vec());
            out.deltas[b].push(d[b * n * 5..(b + 1) * n * 5].to_vec());
        }
    }
    out
}

/// The image batch as a `[B, 1, H, W]` tensor.
fn batch_tensor(images: &[&TrainImage], device: &Device) -> Tensor<4> {
    let (h, w) = (images[0].height, images[0].width);
    let mut v = Vec::with_capacity(images.len() * h * w);
    for im in images {
        assert_eq!(
            (im.height, im.width),
            (h, w),
            "a batch holds images of one size"
        );
        v.extend_from_slice(&im.pixels);
    }
    tensor(v, [images.len(), 1, h, w], device)
}

/// Per-image sampled RoIs and their targets.
struct RoiTargets {
    boxes: Vec<RBox>,
    classes: Vec<usize>,
    /// (row in `boxes`, ground-truth part index) of the positives.
    positives: Vec<(usize, usize)>,
}

fn roi_targets(
    cfg: &NetConfig,
    props: &[(RBox, f32)],
    gts: &[GtPart],
    rng: &mut impl Rng,
) -> RoiTargets {
    let mut cand: Vec<RBox> = props.iter().map(|p| p.0).collect();
    cand.extend(gts.iter().map(|g| g.rbox));
    let gt_boxes: Vec<RBox> = gts.iter().map(|g| g.rbox).collect();
    let labels = match_boxes(&cand, &gt_boxes, cfg.roi.iou_fg, cfg.roi.iou_fg, false);
    let (pos, neg) = sample(
        &labels,
        cfg.roi.batch_per_image,
        cfg.roi.positive_fraction,
        rng,
    );
    let mut t = RoiTargets {
        boxes: Vec::new(),
        classes: Vec::new(),
        positives: Vec::new(),
    };
    for &i in &pos {
        if let Label::Positive(g) = labels[i] {
            t.positives.push((t.boxes.len(), g));
            t.boxes.push(cand[i]);
            t.classes.push(gts[g].class);
        }
    }
    for &i in &neg {
        t.boxes.push(cand[i]);
        t.classes.push(cfg.num_classes);
    }
    t
}

/// Sums weighted loss terms into one tensor and logs each term.
struct LossSum {
    total: Option<Tensor<1>>,
    parts: LossParts,
    /// Images in the batch: every term is a mean over them.
    images: f64,
}

impl LossSum {
    /// Adds `t` (already summed over the batch) and logs it in `slot`.
    fn add(&mut self, t: Tensor<1>, slot: fn(&mut LossParts) -> &mut f32) {
        let t = t / self.images;
        *slot(&mut self.parts) += scalar(&t);
        self.total = Some(match self.total.take() {
            None => t,
            Some(s) => s + t,
        });
    }
}

/// The training loss of a batch (mean over images of each term, summed).
pub fn train_loss(
    net: &PartNet,
    cfg: &NetConfig,
    images: &[&TrainImage],
    rng: &mut impl Rng,
) -> (Tensor<1>, LossParts) {
    let device = net.box_head_device();
    let (feats, fine) = net.backbone.forward_fine(batch_tensor(images, &device));
    let rpn = net.rpn.forward(&feats);
    let cpu = rpn_to_cpu(cfg, &feats, &rpn);
    let anchors: Vec<RBox> = cpu.anchors.concat();
    let mut sum = LossSum {
        total: None,
        parts: LossParts::default(),
        images: images.len() as f64,
    };
    let strides = cfg.strides();
    let box_op = RoiAlignRotated {
        size: cfg.roi.box_pool,
        sampling: cfg.roi.sampling,
    };
    let mask_op = RoiAlignRotated {
        size: cfg.roi.mask_pool,
        sampling: cfg.roi.sampling,
    };
    let side = cfg.roi.mask_side();
    let (mut box_pooled, mut mask_pooled, mut targets, mut mask_targets) =
        (vec![], vec![], vec![], vec![]);
    let (mut ctx_pooled, mut fine_pooled) = (vec![], vec![]);
    let mut mask_classes = vec![];
    for (b, im) in images.iter().enumerate() {
        rpn_loss(&mut sum, cfg, &rpn, b, &anchors, im, rng);
        let props = cpu.proposals(
            b,
            cfg.rpn.pre_nms_train,
            cfg.rpn.post_nms_train,
            cfg.rpn.nms,
        );
        let t = roi_targets(cfg, &props, &im.parts, rng);
        let fb: Vec<Tensor<4>> = feats.iter().map(|f| f.clone().narrow(0, b, 1)).collect();
        box_pooled.push(pool(
            &fb,
            &strides,
            cfg.roi.pool_canonical,
            &t.boxes,
            box_op,
        ));
        let ctx: Vec<RBox> = t
            .positives
            .iter()
            .map(|&(r, _)| context_box(cfg, &t.boxes[r]))
            .collect();
        if !ctx.is_empty() {
            ctx_pooled.push(pool(&fb, &strides, cfg.roi.pool_canonical, &ctx, box_op));
        }
        let mask_rows = &t.positives[..t.positives.len().min(cfg.roi.mask_rois_per_image)];
        let mboxes: Vec<RBox> = mask_rows
            .iter()
            .map(|&(r, _)| mask_box(cfg, &t.boxes[r]))
            .collect();
        for (&(_, g), mb) in mask_rows.iter().zip(&mboxes) {
            mask_targets.extend(frame::mask_target(&im.parts[g].mask, mb, side));
            mask_classes.push(im.parts[g].class);
        }
        if !mboxes.is_empty() {
            mask_pooled.push(pool(
                &fb,
                &strides,
                cfg.roi.pool_canonical,
                &mboxes,
                mask_op,
            ));
            if cfg.roi.mask_fine {
                let map = fine.clone().narrow(0, b, 1);
                fine_pooled.push(pool(&[map], &[FINE_STRIDE], 1.0, &mboxes, fine_op(cfg)));
            }
        }
        targets.push(t);
    }
    // No RoI at all only when there are neither proposals nor parts.
    if targets.iter().any(|t| !t.boxes.is_empty()) {
        let pooled = Tensor::cat(box_pooled, 0);
        let classes: Vec<usize> = targets.iter().flat_map(|t| t.classes.clone()).collect();
        let pos = positives(images, &targets);
        box_losses(&mut sum, net, &classes, &pos, pooled.clone());
        if !pos.is_empty() {
            let rows: Vec<usize> = pos.iter().map(|p| p.0).collect();
            let part = pooled.select(0, ints(&rows, &device));
            corr_losses(&mut sum, net, cfg, &pos, part, Tensor::cat(ctx_pooled, 0));
        }
    }
    if !mask_pooled.is_empty() {
        let fine = (!fine_pooled.is_empty()).then(|| Tensor::cat(fine_pooled, 0));
        let logits = net
            .mask_head
            .forward(Tensor::cat(mask_pooled, 0), fine, &mask_classes);
        let [m, s, _] = logits.dims();
        let tgt: Vec<f32> = mask_targets.iter().map(|&v: &u8| v as f32).collect();
        let l = bce_with_logits(logits, tensor(tgt, [m, s, s], &device)).mean();
        sum.add(l * sum.images, |p| &mut p.mask);
    }
    (
        sum.total.expect("the RPN loss is always present"),
        sum.parts,
    )
}

/// The RPN terms of image `b`: objectness BCE on the sampled anchors and
/// smooth L1 (β = 1/9) on the positives' deltas, both over the sample size.
fn rpn_loss(
    sum: &mut LossSum,
    cfg: &NetConfig,
    rpn: &[(Tensor<2>, Tensor<3>)],
    b: usize,
    anchors: &[RBox],
    im: &TrainImage,
    rng: &mut impl Rng,
) {
    let device = rpn[0].0.device();
    let gt_boxes: Vec<RBox> = im.parts.iter().map(|g| g.rbox).collect();
    let labels = match_boxes(anchors, &gt_boxes, cfg.rpn.iou_high, cfg.rpn.iou_low, true);
    let (pos, neg) = sample(
        &labels,
        cfg.rpn.batch_per_image,
        cfg.rpn.positive_fraction,
        rng,
    );
    let obj = Tensor::cat(
        rpn.iter()
            .map(|r| r.0.clone().narrow(0, b, 1).reshape([-1]))
            .collect(),
        0,
    );
    let sampled: Vec<usize> = pos.iter().chain(&neg).cloned().collect();
    let mut y = vec![1.0f32; pos.len()];
    y.resize(sampled.len(), 0.0);
    let logits = obj.select(0, ints(&sampled, &device));
    sum.add(
        bce_with_logits(logits, tensor(y, [sampled.len()], &device)).mean(),
        |p| &mut p.rpn_cls,
    );
    if pos.is_empty() {
        return;
    }
    let del = Tensor::cat(
        rpn.iter()
            .map(|r| r.1.clone().narrow(0, b, 1).reshape([-1, 5]))
            .collect(),
        0,
    );
    let mut tgt = Vec::with_capacity(pos.len() * 5);
    for &i in &pos {
        let Label::Positive(g) = labels[i] else {
            unreachable!("sampled positives are positive")
        };
        tgt.extend(
            encode_deltas(
                &anchors[i],
                &nearest_form(&anchors[i], &gt_boxes[g]),
                RPN_BOX_WEIGHTS,
            )
            .iter()
            .map(|&v| v as f32),
        );
    }
    let pred = del.select(0, ints(&pos, &device));
    let l = smooth_l1(pred, tensor(tgt, [pos.len(), 5], &device), 1.0 / 9.0).sum()
        / sampled.len() as f64;
    sum.add(l, |p| &mut p.rpn_box);
}

/// Every image's positive RoIs in batch order: (row among all images'
/// RoIs, RoI box, ground-truth part).
fn positives<'a>(
    images: &[&'a TrainImage],
    targets: &'a [RoiTargets],
) -> Vec<(usize, &'a RBox, &'a GtPart)> {
    let mut out = Vec::new();
    let mut base = 0;
    for (t, im) in targets.iter().zip(images) {
        for &(r, g) in &t.positives {
            out.push((base + r, &t.boxes[r], &im.parts[g]));
        }
        base += t.boxes.len();
    }
    out
}

/// The box head over all images' RoIs at once: class CE; L1 on the
/// positives' box deltas, over all RoIs (as detectron2).
fn box_losses(
    sum: &mut LossSum,
    net: &PartNet,
    classes: &[usize],
    pos: &[(usize, &RBox, &GtPart)],
    pooled: Tensor<4>,
) {
    let out = net.box_head.forward(pooled);
    let device = out.deltas.device();
    let nb = sum.images;
    sum.add(cross_entropy(out.class_logits, classes) * nb, |p| {
        &mut p.cls
    });
    if pos.is_empty() {
        return;
    }
    let rows: Vec<usize> = pos.iter().map(|p| p.0).collect();
    let box_t: Vec<f32> = pos
        .iter()
        .flat_map(|(_, roi, gt)| encode_deltas(roi, &nearest_form(roi, &gt.rbox), ROI_BOX_WEIGHTS))
        .map(|v| v as f32)
        .collect();
    let pred = out.deltas.select(0, ints(&rows, &device));
    let l =
        smooth_l1(pred, tensor(box_t, [rows.len(), 5], &device), 0.0).sum() / classes.len() as f64;
    sum.add(l * nb, |p| &mut p.rbox);
}

/// The correlation head on the positives (`part`: their RoI features,
/// `context`: their context squares'): smooth L1 on u, BCE on the sibling
/// map's cells (summed over a part's cells) and smooth L1 on the offsets
/// of its sibling cells, each a mean over the positives.
fn corr_losses(
    sum: &mut LossSum,
    net: &PartNet,
    cfg: &NetConfig,
    pos: &[(usize, &RBox, &GtPart)],
    part: Tensor<4>,
    context: Tensor<4>,
) {
    let out = net.corr_head.forward(part, context);
    let device = out.u.device();
    let (np, g, nb) = (pos.len(), cfg.roi.corr_grid, sum.images);
    let u_t: Vec<f32> = pos
        .iter()
        .flat_map(|(_, roi, gt)| frame::to_frame(roi, gt.u))
        .map(|v| v as f32)
        .collect();
    let (mut cells, mut offsets) = (Vec::new(), Vec::new());
    for (_, roi, gt) in pos {
        let t = siblings::targets(&context_box(cfg, roi), g, &gt.v);
        cells.extend(t.cells);
        offsets.extend(t.offsets);
    }
    let lu = smooth_l1(out.u, tensor(u_t, [np, 2], &device), 1.0).sum() / np as f64;
    let weights = tensor(cells.clone(), [np, g * g, 1], &device);
    let off_t = tensor(offsets, [np, g * g, 2], &device);
    let lv = (smooth_l1(out.sibling_offsets, off_t, 1.0 / 9.0) * weights).sum() / np as f64;
    sum.add((lu + lv) * nb, |p| &mut p.offset);
    let cells = tensor(cells, [np, g * g], &device);
    sum.add(
        bce_with_logits(out.sibling_logits, cells).sum() / np as f64
            * (nb * cfg.roi.sibling_weight),
        |p| &mut p.siblings,
    );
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
    let pad = 2.0 * cfg.roi.mask_margin * (b.w * b.h).sqrt();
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

/// Detects parts in one image (`pixels` normalised, `height × width`);
/// masks stay on their box grids (see [`PartDetection::probs`]). With
/// [`crate::config::RoiConfig::flip_test`] (and `flip_test_vertical`)
/// every RoI head's output is the mean over the image and its mirrors
/// ([`crate::mirror`]).
///
/// `only`: class indices the image is known to hold (a bin of one kind of
/// part); a RoI then takes the best of these classes, so a part that the
/// net half takes for another object keeps its own class and score.
pub fn detect(
    net: &PartNet,
    cfg: &NetConfig,
    pixels: &[f32],
    width: usize,
    height: usize,
    only: Option<&[usize]>,
) -> Vec<PartDetection> {
    let device = net.box_head_device();
    let (feats, fine) = net
        .backbone
        .forward_fine(padded(pixels, width, height, &device));
    // Proposals and the CPU copies of the feature maps side by side.
    let (props, image) = rayon::join(
        || RpnLazy::new(net, &feats).proposals(cfg),
        || Maps::new(cfg, &feats, &fine),
    );
    if props.is_empty() {
        return Vec::new();
    }
    let mut maps = vec![(Flip::NONE, image)];
    for flip in Flip::views(cfg.roi.flip_test, cfg.roi.flip_test_vertical)
        .into_iter()
        .skip(1)
    {
        let seen = flip.pixels(pixels, width);
        let (feats, fine) = net
            .backbone
            .forward_fine(padded(&seen, width, height, &device));
        maps.push((flip, Maps::new(cfg, &feats, &fine)));
    }
    let views = Views {
        cfg,
        device,
        maps,
        size: (width as f64, height as f64),
    };
    let (scores, deltas) = box_outputs(net, &views, &props, true);
    let nc = cfg.num_classes;
    // Best foreground class per RoI, thresholded, refined, then one NMS
    // over all classes (see [`crate::config::RoiConfig::nms`]).
    let mut cands: Vec<(usize, usize, f64, RBox)> = Vec::new();
    for (r, prop) in props.iter().enumerate() {
        let row = &scores[r * (nc + 1)..(r + 1) * (nc + 1)];
        let best = row[..nc]
            .iter()
            .enumerate()
            .filter(|(c, _)| only.is_none_or(|o| o.contains(c)))
            .max_by(|a, b| a.1.total_cmp(b.1));
        let Some((c, &s)) = best.filter(|b| *b.1 as f64 >= cfg.roi.score_thresh) else {
            continue;
        };
        let b = decode_deltas(prop, deltas_at(&deltas, r), ROI_BOX_WEIGHTS);
        if usable(&b) {
            cands.push((r, c, s as f64, b));
        }
    }
    let boxes: Vec<RBox> = cands.iter().map(|c| c.3).collect();
    let sc: Vec<f64> = cands.iter().map(|c| c.2).collect();
    // Best first (nms' order).
    let mut kept = nms(&boxes, &sc, cfg.roi.nms, cfg.roi.max_detections);
    let mut boxes: Vec<RBox> = kept.iter().map(|&i| boxes[i]).collect();
    for _ in 0..cfg.roi.refine_passes {
        refine(&mut boxes, |b| box_outputs(net, &views, b, false).1);
        let scores: Vec<f64> = kept.iter().map(|&i| sc[i]).collect();
        let again = nms(&boxes, &scores, cfg.roi.nms, cfg.roi.max_detections);
        kept = again.iter().map(|&j| kept[j]).collect();
        boxes = again.iter().map(|&j| boxes[j]).collect();
    }
    if kept.is_empty() {
        return Vec::new();
    }
    let classes: Vec<usize> = kept.iter().map(|&i| cands[i].1).collect();
    let ctx: Vec<RBox> = boxes.iter().map(|b| context_box(cfg, b)).collect();
    let mboxes: Vec<RBox> = boxes.iter().map(|b| mask_box(cfg, b)).collect();
    // The mask and correlation heads side by side (see `mask_probs`).
    let (probs, corr) = rayon::join(
        || mask_outputs(net, &views, &mboxes, &classes),
        || corr_outputs(net, &views, &boxes, &ctx),
    );
    let (side, cells) = (cfg.roi.mask_side(), cfg.roi.corr_grid.pow(2));
    kept.iter()
        .enumerate()
        .map(|(n, &i)| {
            let (_, class, score, _) = cands[i];
            let rbox = boxes[n];
            let grid = &probs[n * side * side..(n + 1) * side * side];
            let quality = mask_quality(grid, cfg.roi.mask_thresh);
            let siblings = SiblingMap {
                ctx: ctx[n],
                grid: cfg.roi.corr_grid,
                probs: corr.sib_p[n * cells..(n + 1) * cells].to_vec(),
                offsets: corr.sib_off[2 * n * cells..2 * (n + 1) * cells].to_vec(),
            };
            let u = [corr.u[n * 2] as f64, corr.u[n * 2 + 1] as f64];
            PartDetection {
                class,
                score: part_score(score, quality, cfg.roi.mask_score_power),
                class_prob: score,
                mask_quality: quality,
                rbox,
                mask_box: mboxes[n],
                probs: grid.to_vec(),
                side,
                u: frame::from_frame(&rbox, u),
                v: siblings.decode(cfg.roi.sibling_thresh_of(class), cfg.max_vs()),
                siblings,
            }
        })
        .collect()
}

/// CPU copies of one image's FPN maps (and the fine stage's, for a
/// `mask_fine` head).
struct Maps {
    fpn: Vec<CpuMap>,
    fine: Option<CpuMap>,
}

impl Maps {
    fn new(cfg: &NetConfig, feats: &[Tensor<4>], fine: &Tensor<4>) -> Maps {
        Maps {
            fpn: feats.iter().map(CpuMap::new).collect(),
            fine: cfg.roi.mask_fine.then(|| CpuMap::new(fine)),
        }
    }
}

/// What the RoI heads pool from: the maps of the image and, for the
/// test-time flips ([`crate::config::RoiConfig::flip_test`]), of each of
/// its mirrors, the image's first.
struct Views<'a> {
    cfg: &'a NetConfig,
    device: Device,
    maps: Vec<(Flip, Maps)>,
    /// The image's width and height.
    size: (f64, f64),
}

impl Views<'_> {
    /// RoIAlign, from a view's `maps`, of `boxes` as `flip` sees them.
    fn pool(&self, (flip, maps): &(Flip, Maps), boxes: &[RBox], size: usize) -> Tensor<4> {
        let op = RoiAlignRotated {
            size,
            sampling: self.cfg.roi.sampling,
        };
        let canonical = self.cfg.roi.pool_canonical;
        let boxes = self.seen(*flip, boxes);
        pool_cpu(
            &maps.fpn,
            &self.cfg.strides(),
            canonical,
            &boxes,
            op,
            &self.device,
        )
    }

    /// The fine stage pooled on mask frames `boxes` (see [`Views::pool`]).
    fn pool_fine(&self, (flip, maps): &(Flip, Maps), boxes: &[RBox]) -> Option<Tensor<4>> {
        let fine = maps.fine.as_ref()?;
        let boxes = self.seen(*flip, boxes);
        Some(pool_cpu(
            std::slice::from_ref(fine),
            &[FINE_STRIDE],
            1.0,
            &boxes,
            fine_op(self.cfg),
            &self.device,
        ))
    }

    /// `boxes` as `flip` sees them.
    fn seen<'b>(&self, flip: Flip, boxes: &'b [RBox]) -> Cow<'b, [RBox]> {
        if flip == Flip::NONE {
            return Cow::Borrowed(boxes);
        }
        let (w, h) = self.size;
        Cow::Owned(boxes.iter().map(|b| flip.rbox(b, w, h)).collect())
    }
}

/// The image as a `[1, 1, H', W']` tensor padded to a multiple of 16 at
/// the bottom and right, so that coordinates are unchanged.
fn padded(pixels: &[f32], width: usize, height: usize, device: &Device) -> Tensor<4> {
    let (pw, ph) = (width.div_ceil(16) * 16, height.div_ceil(16) * 16);
    let mut out = vec![normalise(0); pw * ph];
    for y in 0..height {
        out[y * pw..y * pw + width].copy_from_slice(&pixels[y * width..(y + 1) * width]);
    }
    tensor(out, [1, 1, ph, pw], device)
}

/// The element-wise mean of one head's outputs over the views.
fn mean(outputs: Vec<Vec<f32>>) -> Vec<f32> {
    let n = outputs.len() as f32;
    let mut it = outputs.into_iter();
    let mut sum = it.next().unwrap_or_default();
    for o in it {
        sum.iter_mut().zip(o).for_each(|(a, b)| *a += b);
    }
    sum.iter_mut().for_each(|a| *a /= n);
    sum
}

/// The box head's class probabilities (`[R, classes + 1]`, empty unless
/// `classes`: the refinement passes need only the deltas) and deltas
/// (`[R, 5]`) for `boxes`, averaged over the views.
fn box_outputs(
    net: &PartNet,
    views: &Views,
    boxes: &[RBox],
    classes: bool,
) -> (Vec<f32>, Vec<f32>) {
    let (mut probs, mut deltas) = (Vec::new(), Vec::new());
    for view in &views.maps {
        let out = net
            .box_head
            .forward(views.pool(view, boxes, views.cfg.roi.box_pool));
        let mut d = floats(out.deltas);
        view.0.undo_deltas(&mut d);
        if classes {
            probs.push(floats(softmax(out.class_logits, 1)));
        }
        deltas.push(d);
    }
    (mean(probs), mean(deltas))
}

/// Mask probabilities on the mask frames `mboxes`, averaged over the views.
fn mask_outputs(net: &PartNet, views: &Views, mboxes: &[RBox], classes: &[usize]) -> Vec<f32> {
    let cfg = views.cfg;
    let outs = views.maps.iter().map(|view| {
        let pooled = views.pool(view, mboxes, cfg.roi.mask_pool);
        let mut p = mask_probs(net, pooled, views.pool_fine(view, mboxes), classes);
        view.0.undo_grids(&mut p, cfg.roi.mask_side());
        p
    });
    mean(outs.collect())
}

/// The correlation head's outputs for the kept parts.
struct Corr {
    u: Vec<f32>,
    sib_p: Vec<f32>,
    sib_off: Vec<f32>,
}

/// The correlation head on the parts' boxes and context squares `ctx`,
/// averaged over the views.
fn corr_outputs(net: &PartNet, views: &Views, boxes: &[RBox], ctx: &[RBox]) -> Corr {
    let (size, g) = (views.cfg.roi.box_pool, views.cfg.roi.corr_grid);
    let (mut u, mut sib_p, mut sib_off) = (Vec::new(), Vec::new(), Vec::new());
    for view in &views.maps {
        let c = net
            .corr_head
            .forward(views.pool(view, boxes, size), views.pool(view, ctx, size));
        let (mut cu, mut cp, mut co) = (
            floats(c.u),
            floats(sigmoid(c.sibling_logits)),
            floats(c.sibling_offsets),
        );
        let flip = view.0;
        flip.undo_vectors(&mut cu);
        flip.undo_grids(&mut cp, g);
        flip.undo_cell_vectors(&mut co, g);
        u.push(cu);
        sib_p.push(cp);
        sib_off.push(co);
    }
    Corr {
        u: mean(u),
        sib_p: mean(sib_p),
        sib_off: mean(sib_off),
    }
}

/// Whether a decoded box can be pooled and pasted: finite, and at least a
/// pixel on each side.
fn usable(b: &RBox) -> bool {
    b.w >= 1.0 && b.h >= 1.0 && b.to_array().iter().all(|x| x.is_finite())
}

/// Moves each box by the box head's deltas (`deltas`, `[R, 5]`) for its
/// own pooled features, once ([`crate::config::RoiConfig::refine_passes`]);
/// a box whose refinement is not [`usable`] stays where it was.
fn refine(boxes: &mut [RBox], deltas: impl Fn(&[RBox]) -> Vec<f32>) {
    if boxes.is_empty() {
        return;
    }
    let deltas = deltas(boxes);
    for (n, b) in boxes.iter_mut().enumerate() {
        let moved = decode_deltas(b, deltas_at(&deltas, n), ROI_BOX_WEIGHTS);
        if usable(&moved) {
            *b = moved;
        }
    }
}

/// A detection's score: its class probability times its mask quality to
/// `power` ([`crate::config::RoiConfig::mask_score_power`]).
pub fn part_score(class_prob: f64, mask_quality: f64, power: f64) -> f64 {
    class_prob * mask_quality.powf(power)
}

/// The mean probability of the mask pixels kept at `thresh` (0 when none
/// is): how sure the mask head is of the mask it gives
/// ([`crate::config::RoiConfig::mask_score_power`]).
fn mask_quality(probs: &[f32], thresh: f64) -> f64 {
    let (sum, n) = probs
        .iter()
        .map(|&p| p as f64)
        .filter(|&p| p >= thresh)
        .fold((0.0, 0usize), |(s, n), p| (s + p, n + 1));
    if n == 0 {
        0.0
    } else {
        sum / n as f64
    }
}

/// Mask probabilities (`[R, S, S]`, flattened) of pooled RoIs `[R, F, P, P]`
/// of classes `classes`, the two halves of the batch side by side: one flex
/// forward of these small convolutions keeps about one core of two busy
/// (mask head 68 → 49 ms for 120 RoIs). GroupNorm works per RoI, so the
/// halves give the values of one batch.
fn mask_probs(
    net: &PartNet,
    pooled: Tensor<4>,
    fine: Option<Tensor<4>>,
    classes: &[usize],
) -> Vec<f32> {
    let n = pooled.dims()[0];
    let forward = |x: Tensor<4>, f: Option<Tensor<4>>, c: &[usize]| {
        floats(sigmoid(net.mask_head.forward(x, f, c)))
    };
    if n < 2 {
        return forward(pooled, fine, classes);
    }
    let halves = |t: Tensor<4>| (t.clone().narrow(0, 0, n / 2), t.narrow(0, n / 2, n - n / 2));
    let (a, b) = halves(pooled);
    let (fa, fb) = fine.map(halves).unzip();
    let (ca, cb) = classes.split_at(n / 2);
    let (pa, pb) = rayon::join(|| forward(a, fa, ca), || forward(b, fb, cb));
    [pa, pb].concat()
}

#[cfg(test)]
mod tests {
    use super::*;
    use partseg_core::rbox::iou;

    #[test]
    fn mask_halves_side_by_side_give_the_values_of_one_batch() {
        let d = Device::flex();
        let normal = |dims: [usize; 4]| {
            Tensor::random(dims, burn::tensor::Distribution::Normal(0.0, 1.0), &d)
        };
        for (mask_fine, mask_up) in [(false, 1), (true, 1), (false, 2), (true, 2)] {
            let mut cfg = NetConfig::preset("tiny", 2, 3).unwrap();
            cfg.roi.mask_fine = mask_fine;
            cfg.roi.mask_up = mask_up;
            let net = PartNet::new(&cfg, &d);
            let pooled = normal([5, cfg.fpn_channels, 14, 14]);
            let side = cfg.roi.mask_side();
            assert_eq!(side, 14 << mask_up);
            let fine = mask_fine.then(|| normal([5, cfg.backbone_channels[0], side, side]));
            let classes = [0, 1, 1, 0, 1];
            let one = net
                .mask_head
                .forward(pooled.clone(), fine.clone(), &classes);
            assert_eq!(one.dims(), [5, side, side]);
            let got = mask_probs(&net, pooled, fine, &classes);
            assert_eq!(got, floats(sigmoid(one)));
        }
    }

    #[test]
    fn proposals_from_lazy_deltas_are_those_of_the_full_rpn() {
        let d = Device::flex();
        let mut cfg = NetConfig::preset("tiny", 2, 3).unwrap();
        // Every level keeps candidates, and NMS has work to do.
        (cfg.rpn.pre_nms_test, cfg.rpn.post_nms_test) = (300, 200);
        let net = PartNet::new(&cfg, &d);
        let x: Tensor<4> = Tensor::random(
            [1, 1, 96, 128],
            burn::tensor::Distribution::Normal(0.0, 1.0),
            &d,
        );
        let feats = net.backbone.forward(x);
        let full: Vec<RBox> = rpn_to_cpu(&cfg, &feats, &net.rpn.forward(&feats))
            .proposals(0, 300, 200, cfg.rpn.nms)
            .into_iter()
            .map(|p| p.0)
            .collect();
        let lazy = RpnLazy::new(&net, &feats).proposals(&cfg);
        assert_eq!(full.len(), 200);
        assert_eq!(lazy.len(), full.len());
        for (a, b) in lazy.iter().zip(&full) {
            let (a, b) = (a.to_array(), b.to_array());
            assert!(
                a.iter().zip(&b).all(|(p, q)| (p - q).abs() < 1e-3),
                "{a:?} vs {b:?}"
            );
        }
    }

    #[test]
    fn mask_quality_is_the_mean_probability_of_the_kept_pixels() {
        assert!((mask_quality(&[0.9, 0.5, 0.1, 0.3, 0.4], 0.4) - 0.6).abs() < 1e-6);
        assert_eq!(mask_quality(&[0.1, 0.3], 0.4), 0.0, "nothing kept");
    }

    /// The rescoring only reorders: the same detections, each score the
    /// class probability times its mask's quality squared (the preset's
    /// power); a model saved before the setting gets the same power.
    #[test]
    fn scores_are_class_probability_times_mask_quality_to_the_power() {
        let d = Device::flex();
        let mut cfg = NetConfig::preset("tiny", 2, 3).unwrap();
        assert_eq!(cfg.roi.mask_score_power, 2.0);
        let net = PartNet::new(&cfg, &d);
        let (w, h) = (128, 96);
        let pixels: Vec<f32> = (0..w * h)
            .map(|i| ((i * 37 % 101) as f32 / 50.0) - 1.0)
            .collect();
        let rescored = detect(&net, &cfg, &pixels, w, h, None);
        cfg.roi.mask_score_power = 0.0;
        let plain = detect(&net, &cfg, &pixels, w, h, None);
        assert!(!plain.is_empty());
        assert_eq!(plain.len(), rescored.len());
        let mut reordered = false;
        for (p, r) in plain.iter().zip(&rescored) {
            assert_eq!((p.class, p.rbox.to_array()), (r.class, r.rbox.to_array()));
            let q = mask_quality(&p.probs, cfg.roi.mask_thresh);
            assert!(
                (r.score - p.score * q * q).abs() < 1e-9,
                "{} vs {}",
                r.score,
                p.score
            );
            assert_eq!((r.class_prob, r.mask_quality), (p.score, q));
            reordered |= q < 1.0;
        }
        assert!(reordered, "a random net's masks are not all certain");
        let mut json = serde_json::to_value(&cfg).unwrap();
        json["roi"]
            .as_object_mut()
            .unwrap()
            .remove("mask_score_power");
        let old: NetConfig = serde_json::from_value(json).unwrap();
        assert_eq!(old.roi.mask_score_power, 2.0);
    }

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
    fn nearest_form_is_the_same_box_with_a_small_turn() {
        let src = RBox::new(0.0, 0.0, 40.0, 10.0, 90.0);
        for dst in [
            RBox::new(1.0, 2.0, 38.0, 11.0, -88.0),
            RBox::new(1.0, 2.0, 11.0, 38.0, 3.0),
            RBox::new(1.0, 2.0, 20.0, 19.0, 30.0),
            RBox::new(1.0, 2.0, 20.0, 19.0, -170.0),
        ] {
            let n = nearest_form(&src, &dst);
            assert!((iou(&n, &dst) - 1.0).abs() < 1e-9, "{n:?} is {dst:?}");
            let turn = (n.angle - src.angle).abs();
            assert!(turn <= 45.0 + 1e-9, "{n:?}");
        }
        // The 89°/−89° case: a 2° turn, sides kept.
        let n = nearest_form(&src, &RBox::new(0.0, 0.0, 40.0, 10.0, -89.0));
        assert!((n.angle - 91.0).abs() < 1e-9 && n.w == 40.0, "{n:?}");
    }
}
