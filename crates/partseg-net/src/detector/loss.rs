//! The training loss of a batch. Per image, the RPN is trained on
//! `rpn.batch_per_image` anchors sampled by rotated IoU; its proposals
//! (plus the ground-truth boxes, so that the RoI heads see positives from
//! the first step) are matched to the ground-truth parts at IoU ≥
//! `roi.iou_fg` and sampled (`roi.batch_per_image` per image, at most
//! `roi.positive_fraction` of them positive); the mask head trains on the
//! first `roi.mask_rois_per_image` positives, the correlation head on all.

use super::{
    box_frame, context_box, fine_op, floats, ints, mask_box, pool, tensor, GtPart, TrainImage,
};
use crate::anchors::AnchorLattice;
use crate::config::NetConfig;
use crate::frame;
use crate::losses::{bce_with_logits, cross_entropy, smooth_l1};
use crate::matcher::{match_anchors, match_boxes, sample, Label};
use crate::model::{PartNet, FINE_STRIDE};
use crate::proposals::{deltas_at, proposals_of};
use crate::roi_align::RoiAlignRotated;
use crate::siblings;
use burn::tensor::{Device, Tensor};
use partseg_core::rbox::{BoxCoder, RBox};
use rand::Rng;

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

fn scalar(t: &Tensor<1>) -> f32 {
    t.clone().into_scalar::<f32>()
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

/// Everything the RPN gives for a batch, on the CPU, per image and level.
pub(super) struct RpnCpu {
    coder: BoxCoder,
    anchors: AnchorLattice,
    logits: Vec<Vec<Vec<f32>>>,
    deltas: Vec<Vec<Vec<f32>>>,
}

impl RpnCpu {
    pub(super) fn proposals(
        &self,
        b: usize,
        pre: usize,
        post: usize,
        nms_thresh: f64,
    ) -> Vec<(RBox, f32)> {
        let tables: Vec<_> = (0..self.logits[b].len())
            .map(|l| {
                move |k: usize| {
                    let d = deltas_at(&self.deltas[b][l], k);
                    self.coder.decode(&self.anchors.level(l)[k], d)
                }
            })
            .collect();
        proposals_of(&self.logits[b], &tables, pre, post, nms_thresh)
    }
}

pub(super) fn rpn_to_cpu(
    cfg: &NetConfig,
    feats: &[Tensor<4>],
    rpn: &[(Tensor<2>, Tensor<3>)],
) -> RpnCpu {
    let strides = cfg.strides();
    let batch = rpn[0].0.dims()[0];
    let maps: Vec<_> = feats
        .iter()
        .zip(&strides)
        .map(|(f, &s)| (s, f.dims()[2], f.dims()[3]))
        .collect();
    let mut out = RpnCpu {
        coder: cfg.rpn_coder(),
        anchors: AnchorLattice::new(&cfg.anchors, &maps),
        logits: vec![Vec::new(); batch],
        deltas: vec![Vec::new(); batch],
    };
    for (obj, del) in rpn {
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
    let labels = match_boxes(&cand, &gt_boxes, cfg.roi.iou_fg, cfg.roi.iou_fg);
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
        rpn_loss(&mut sum, cfg, &rpn, b, &cpu.anchors, im, rng);
        let props = cpu.proposals(
            b,
            cfg.rpn.pre_nms_train,
            cfg.rpn.post_nms_train,
            cfg.rpn.nms,
        );
        let t = roi_targets(cfg, &props, &im.parts, rng);
        let fb: Vec<Tensor<4>> = feats.iter().map(|f| f.clone().narrow(0, b, 1)).collect();
        let frames: Vec<RBox> = t.boxes.iter().map(|b| box_frame(cfg, b)).collect();
        box_pooled.push(pool(&fb, &strides, cfg.roi.pool_canonical, &frames, box_op));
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
        box_losses(
            &mut sum,
            net,
            cfg.roi_coder(),
            &classes,
            &pos,
            pooled.clone(),
        );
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
    lattice: &AnchorLattice,
    im: &TrainImage,
    rng: &mut impl Rng,
) {
    let device = rpn[0].0.device();
    let gt_boxes: Vec<RBox> = im.parts.iter().map(|g| g.rbox).collect();
    let labels = match_anchors(lattice, &gt_boxes, cfg.rpn.iou_high, cfg.rpn.iou_low);
    let anchors = lattice.boxes();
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
    let coder = cfg.rpn_coder();
    for &i in &pos {
        let Label::Positive(g) = labels[i] else {
            unreachable!("sampled positives are positive")
        };
        tgt.extend(
            coder
                .encode(&anchors[i], &nearest_form(&anchors[i], &gt_boxes[g]))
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
    coder: BoxCoder,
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
        .flat_map(|(_, roi, gt)| coder.encode(roi, &nearest_form(roi, &gt.rbox)))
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

#[cfg(test)]
mod tests {
    use super::*;
    use partseg_core::rbox::iou;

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
