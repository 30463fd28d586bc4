//! Detection of parts in one image: the RPN's proposals (box deltas
//! computed only for the anchors ranked), the box head and one NMS over
//! all classes, the box head's refinement passes, then the mask and
//! correlation heads on the kept parts, every head averaged over the
//! test-time views ([`crate::mirror`]).

use super::{box_frame, context_box, fine_op, floats, mask_box, normalise, pool_cpu, tensor};
use crate::config::NetConfig;
use crate::frame;
use crate::mirror::Flip;
use crate::model::{PartNet, FINE_STRIDE};
use crate::proposals::{deltas_at, proposals_of};
use crate::roi_align::{CpuMap, RoiAlignRotated};
use crate::siblings::SiblingMap;
use burn::tensor::activation::{sigmoid, softmax};
use burn::tensor::{Device, Tensor};
use partseg_core::rbox::{nms, BoxCoder, RBox};
use rayon::prelude::*;
use std::borrow::Cow;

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
        let coder = cfg.rpn_coder();
        let tables: Vec<_> = self
            .hidden
            .iter()
            .enumerate()
            .map(|(l, t)| {
                move |k: usize| {
                    let anchor = cfg.anchors.anchor(l, strides[l], t.cols(), k, t.cells());
                    coder.decode(&anchor, self.deltas(t, k))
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
    // The mirrors' backbones run beside the image's backbone, RPN and
    // proposals: each stage alone leaves one core of two idle much of the
    // time (the three levels' NMS, the norms, the copies to the CPU).
    let flips = Flip::views(cfg.roi.flip_test, cfg.roi.flip_test_vertical);
    let ((props, image), mirrors) = rayon::join(
        || {
            let (feats, fine) = net
                .backbone
                .forward_fine(padded(pixels, width, height, &device));
            rayon::join(
                || RpnLazy::new(net, &feats).proposals(cfg),
                || Maps::new(cfg, &feats, &fine),
            )
        },
        || {
            flips[1..]
                .par_iter()
                .map(|&flip| {
                    let seen = flip.pixels(pixels, width);
                    let (feats, fine) = net
                        .backbone
                        .forward_fine(padded(&seen, width, height, &device));
                    (flip, Maps::new(cfg, &feats, &fine))
                })
                .collect::<Vec<_>>()
        },
    );
    if props.is_empty() {
        return Vec::new();
    }
    let maps = std::iter::once((Flip::NONE, image))
        .chain(mirrors)
        .collect();
    let views = Views {
        cfg,
        device,
        maps,
        size: (width as f64, height as f64),
    };
    let (scores, deltas) = box_outputs(net, &views, &props, true);
    let nc = cfg.num_classes;
    let coder = cfg.roi_coder();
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
        let b = coder.decode(prop, deltas_at(&deltas, r));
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
        refine(&mut boxes, coder, |b| box_outputs(net, &views, b, false).1);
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
    /// `f` of every view, the views side by side and the results in the
    /// views' order (the image's first), so that [`mean`] sums as one view
    /// after another would: one view's head keeps about one core of two
    /// busy.
    fn each<T: Send>(&self, f: impl Fn(&(Flip, Maps)) -> T + Sync + Send) -> Vec<T> {
        self.maps.par_iter().map(f).collect()
    }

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

    /// The frames the box head pools for `boxes` ([`box_frame`]).
    fn box_frames(&self, boxes: &[RBox]) -> Vec<RBox> {
        boxes.iter().map(|b| box_frame(self.cfg, b)).collect()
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
    // Without `classes` each view gives no probabilities, and their mean
    // is empty.
    let frames = views.box_frames(boxes);
    let (probs, deltas) = views
        .each(|view| {
            let out = net
                .box_head
                .forward(views.pool(view, &frames, views.cfg.roi.box_pool));
            let mut d = floats(out.deltas);
            view.0.undo_deltas(&mut d);
            let p = if classes {
                floats(softmax(out.class_logits, 1))
            } else {
                Vec::new()
            };
            (p, d)
        })
        .into_iter()
        .unzip();
    (mean(probs), mean(deltas))
}

/// Mask probabilities on the mask frames `mboxes`, averaged over the views.
fn mask_outputs(net: &PartNet, views: &Views, mboxes: &[RBox], classes: &[usize]) -> Vec<f32> {
    let cfg = views.cfg;
    let outs = views.each(|view| {
        let pooled = views.pool(view, mboxes, cfg.roi.mask_pool);
        let mut p = mask_probs(net, pooled, views.pool_fine(view, mboxes), classes);
        view.0.undo_grids(&mut p, cfg.roi.mask_side());
        p
    });
    mean(outs)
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
    let frames = views.box_frames(boxes);
    let outs = views.each(|view| {
        let c = net
            .corr_head
            .forward(views.pool(view, &frames, size), views.pool(view, ctx, size));
        let (mut cu, mut cp, mut co) = (
            floats(c.u),
            floats(sigmoid(c.sibling_logits)),
            floats(c.sibling_offsets),
        );
        let flip = view.0;
        flip.undo_vectors(&mut cu);
        flip.undo_grids(&mut cp, g);
        flip.undo_cell_vectors(&mut co, g);
        [cu, cp, co]
    });
    let (mut u, mut sib_p, mut sib_off) = (Vec::new(), Vec::new(), Vec::new());
    for [cu, cp, co] in outs {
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
fn refine(boxes: &mut [RBox], coder: BoxCoder, deltas: impl Fn(&[RBox]) -> Vec<f32>) {
    if boxes.is_empty() {
        return;
    }
    let deltas = deltas(boxes);
    for (n, b) in boxes.iter_mut().enumerate() {
        let moved = coder.decode(b, deltas_at(&deltas, n));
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
    use crate::detector::loss::rpn_to_cpu;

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

    /// The box and correlation heads read the frame grown by
    /// `roi.box_margin`: with a margin they give, for the same boxes, what
    /// no margin gives on the grown boxes, and not what it gives on the
    /// boxes themselves.
    #[test]
    fn box_margin_pools_the_grown_frame() {
        let d = Device::flex();
        let mut cfg = NetConfig::preset("tiny", 2, 3).unwrap();
        let net = PartNet::new(&cfg, &d);
        let x = Tensor::random(
            [1, 1, 96, 128],
            burn::tensor::Distribution::Normal(0.0, 1.0),
            &d,
        );
        let (feats, fine) = net.backbone.forward_fine(x);
        let boxes = [
            RBox::new(40.0, 30.0, 30.0, 8.0, 20.0),
            RBox::new(80.0, 60.0, 20.0, 20.0, -45.0),
        ];
        let ctx: Vec<RBox> = boxes.iter().map(|b| context_box(&cfg, b)).collect();
        let heads = |cfg: &NetConfig, boxes: &[RBox]| {
            let views = Views {
                cfg,
                device: d.clone(),
                maps: vec![(Flip::NONE, Maps::new(cfg, &feats, &fine))],
                size: (128.0, 96.0),
            };
            let (probs, deltas) = box_outputs(&net, &views, boxes, true);
            (probs, deltas, corr_outputs(&net, &views, boxes, &ctx).u)
        };
        let plain = heads(&cfg, &boxes);
        cfg.roi.box_margin = 0.25;
        let frames = boxes.map(|b| box_frame(&cfg, &b));
        let with_margin = heads(&cfg, &boxes);
        cfg.roi.box_margin = 0.0;
        assert_eq!(with_margin, heads(&cfg, &frames));
        assert_ne!(with_margin, plain);
    }
}
