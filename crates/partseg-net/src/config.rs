//! Network configuration with named presets. Saved beside the weights in
//! every checkpoint, so a model file always knows its own shape.

use crate::anchors::AnchorSpec;
use partseg_core::rbox::{BoxCoder, DeltaAxes};
use serde::{Deserialize, Serialize};

/// Everything that fixes the network's shape and its training/inference
/// sampling. Sizes are pixels, angles degrees. A setting this partseg does
/// not know is an error, not ignored: a model of a later partseg with, say,
/// a new head must not load with the head silently left out.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetConfig {
    /// Preset name this config started from.
    pub preset: String,
    /// Output channels of the four backbone stages (strides 2, 4, 8, 16).
    pub backbone_channels: [usize; 4],
    /// FPN channels; the FPN levels are the stride 4, 8 and 16 stages.
    pub fpn_channels: usize,
    /// GroupNorm groups (batches are a few images, so no BatchNorm).
    pub norm_groups: usize,
    /// Anchors; `sizes` has one entry per FPN level.
    pub anchors: AnchorSpec,
    pub rpn: RpnConfig,
    pub roi: RoiConfig,
    /// Object categories (part classes); background is extra.
    pub num_classes: usize,
    /// The most parts an object has (N_max): a part gets at most
    /// N_max − 1 v's (at least one).
    pub max_parts: usize,
    /// Side of the square training crops. Smaller crops make cheaper
    /// steps with as many sampled anchors and RoIs: the wrench model
    /// trained at 192 (session 26, 13332 steps in 60 minutes, 0.27 s a
    /// step) beat the one trained at 256 (10604 steps on another day)
    /// on its test set, 0.616 / 0.285 / 0.598 against 0.599 / 0.268 /
    /// 0.592 (both tuned), and ships; one run, within what two runs of
    /// one recipe have differed by, so the presets keep 256.
    pub train_size: usize,
    /// Box targets: the complete part's rotated box (the annotation's
    /// `rbox`, of the amodal part where synth knew it) instead of the box
    /// of its visible pixels. A part that a neighbour lying over it cuts
    /// in pieces, or whose end it hides, is then boxed as one whole, as
    /// when nothing covers it, and its mask (still the visible pixels) is
    /// read in the frame of the whole part, where its shape sits as it
    /// does on an unoccluded one. The valve with it (session 49, the
    /// shipped valve's recipe and step count, 16338 steps) led the shipped
    /// run's validation AP75 from step 10000 on (0.337 against 0.256 at
    /// 14000) and, tuned, beat it on its 40 validation, 10 test and 20
    /// fresh scenes alike: test 0.712 / 0.432 / 0.637 against 0.707 /
    /// 0.406 / 0.629 (AP50 / AP75 / mIoU), and ships so; so does the
    /// T-screw's (its shipped recipe, 13500 steps): test 0.945 / 0.834 /
    /// 0.851 against 0.929 / 0.803 / 0.846, level on its fresh scenes;
    /// so do the L-connector's and the handle's (sessions 51 and 52).
    /// It hurts the wrench (session 50, validation AP50 0.400 against
    /// 0.541): its long handle's whole box must be guessed from the
    /// fragment a pile leaves of it, and 0.39 of the handles got a mask
    /// at IoU 0.5 against 0.64. The tri-sleeve ran level (val40 0.935 /
    /// 0.780 against 0.946 / 0.781). So presets false, a per-model
    /// choice, and per class in a model of several (`[true, false, …]`
    /// in class order), so that a mixed bin's model can box whole valves
    /// and fragments of wrenches; models saved before the field have none.
    #[serde(default)]
    pub complete_boxes: PerClass,
    /// The axes of the box deltas' centre shift, for the RPN and the box
    /// head alike: `box`, the source box's own (the presets'), which
    /// measures a thin part's shift across it by its short side at any
    /// angle, or `image`, detectron2's and that of models saved before
    /// the field ([`partseg_core::rbox::DeltaAxes`]). With each shipped
    /// recipe and step count, `box` raised AP50 + AP75 on the 40 tuning
    /// scenes by 0.056 for the handle, 0.050 for the T-screw (sessions
    /// 53–54), 0.045 for the valve (session 58) and 0.017 for the
    /// L-connector (session 55), and ran level
    /// on the wrench (−0.024 there, +0.052 on its test scenes; session
    /// 53), the tri-sleeve (+0.006; session 55) and the six mixed (−0.008;
    /// session 57), so the presets use it.
    #[serde(default)]
    pub box_deltas: DeltaAxes,
}

/// A switch for every class at once (`true`) or for each (`[true, false]`,
/// in the model's class order).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum PerClass {
    All(bool),
    Each(Vec<bool>),
}

impl Default for PerClass {
    fn default() -> Self {
        PerClass::All(false)
    }
}

impl PerClass {
    /// Whether the switch is on for class `class`.
    pub fn on(&self, class: usize) -> bool {
        match self {
            PerClass::All(on) => *on,
            PerClass::Each(each) => each.get(class).copied().unwrap_or(false),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RpnConfig {
    pub iou_high: f64,
    pub iou_low: f64,
    pub batch_per_image: usize,
    pub positive_fraction: f64,
    /// Best anchors per level before NMS, and proposals kept after it, on
    /// a training crop (`train_size²`).
    pub pre_nms_train: usize,
    pub post_nms_train: usize,
    /// The same on a whole image at inference. A 640×480 scene of 40–80
    /// objects has 120–400 visible parts and NMS at 0.7 leaves several
    /// proposals on each, so the counts scale with the area: 4 000 / 1 500
    /// are the training crop's 1 000 / 300 times the 4.7 × larger image.
    /// Measured on the previous model (6333 steps, 128-px context), val6
    /// AP50 / AP75 / mIoU and the mean AP50 over the six one-object test
    /// sets: 800 / 400
    /// (the old setting) 0.376 / 0.164 / 0.425, 0.324; 2 000 / 1 000 0.432
    /// / 0.183 / 0.504, 0.396; 2 000 / 1 500 0.441, 0.404; 4 000 / 1 500
    /// 0.474 / 0.193 / 0.526, 0.406; 4 000 / 2 000 0.483, 0.400; 6 000 /
    /// 3 000 0.488, 0.396 (the tri-sleeve loses AP75 to low-scored
    /// duplicates from 1 500 on). Fewer candidates on the coarse levels
    /// (4 000 / 2 000 / 1 000) lowered val6 to 0.428; RPN NMS at 0.6 or
    /// 0.8 instead of 0.7 was worse too.
    pub pre_nms_test: usize,
    pub post_nms_test: usize,
    pub nms: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoiConfig {
    pub iou_fg: f64,
    /// The box head's delta weights `(wx, wy, ww, wh, wa)`
    /// ([`BoxCoder::weights`]): detectron2's `(10, 10, 5, 5, 1)`, the
    /// presets' and that of every model saved before the field, or e.g.
    /// Oriented R-CNN's `(10, 10, 5, 5, 10)` (mmrotate's target stds 0.1,
    /// 0.1, 0.2, 0.2, 0.1 on radians). With `wa` 1 the L1 loss prices a 5°
    /// turn like a shift of 0.9% of the box's side, where on a 1:8 bar it
    /// costs more IoU than a shift of 10%: a thin part's angle is what the
    /// loss barely sees. A training setting: inference decodes with the
    /// weights the model was trained on.
    #[serde(default = "detectron2_box_weights")]
    pub box_weights: [f64; 5],
    /// RoIs sampled per training crop for the box, class and correlation
    /// heads (at most `positive_fraction` of them positive). A dense crop
    /// holds 40–120 parts, so 64 trained at most 32 of their boxes a step.
    /// With 128 (sessions 29–32, an hour each) the wrench, L-connector,
    /// T-screw, tri-sleeve, handle and mixed six-object models led their
    /// 64-RoI runs at (nearly) every validation and gained on test, e.g.
    /// the handle 0.845 / 0.636 / 0.777 against 0.808 / 0.602 / 0.755
    /// AP50 / AP75 / mIoU; the valve ran level. The wrench with 256
    /// (session 32, 1.2× the time a step) gained again: 0.659 / 0.335 /
    /// 0.625 against 0.633 / 0.327 / 0.618, and so did the L-connector
    /// (session 33, 1.17×, both tuned on the same 40 scenes): 0.906 /
    /// 0.701 / 0.794 against 0.892 / 0.696 / 0.798, and the T-screw
    /// (session 34, 1.2×): 0.906 / 0.770 / 0.824 against 0.899 / 0.740 /
    /// 0.816, and the tri-sleeve (1.05×): 0.929 / 0.794 / 0.828 against
    /// 0.919 / 0.776 / 0.818. The mixed model's step took 1.55× the time
    /// (its crops fill 128 positives): 756 s in, it had val AP50 0.408
    /// where the 128-RoI run had 0.461, so it was stopped. Training the
    /// correlation head on only 64 of those positives saved just 7% of
    /// it (session 34); a profile puts most of the rest in the loss's
    /// forward pass, where the RoIs are pooled. The handle's step took 2×
    /// (four parts an object) and it was behind at 1000 steps, so it was
    /// stopped too: 256 pays where a crop's positives stay few. Since
    /// session 35 training pools RoIs with a hand-written gradient, and a
    /// step takes about 0.7× the time at 256. With it the mixed model at 256
    /// led the shipped 128-RoI run by the clock for half an hour and
    /// ended level (val 0.719 / 0.389 against 0.730 / 0.404, on a slower
    /// VM; tuned, test 0.768 / 0.477 against 0.778 / 0.469, fresh 0.736 /
    /// 0.457 against 0.718 / 0.445: not shipped).
    /// The handle at 256 with session 40's training fixes (session 41,
    /// 14958 steps in the hour against 13624 at 128): tuned, test 0.869 /
    /// 0.680 / 0.790 against 0.852 / 0.655 / 0.778, fresh 0.832 / 0.622 /
    /// 0.762 against 0.816 / 0.577 / 0.750.
    /// The valve at 256 was behind at equal steps in session 35 (3350
    /// steps, stopped); its later recipe (complete boxes, box-axes deltas,
    /// 16338 steps) at 256 led at every validation and gained (session 59,
    /// tuned: test 0.786 / 0.504 / 0.678 against 0.753 / 0.458 / 0.657,
    /// fresh 0.789 / 0.503 / 0.667 against 0.737 / 0.434 / 0.640), so
    /// every shipped model now trains with 256. docs/experiments.md has
    /// each run.
    pub batch_per_image: usize,
    pub positive_fraction: f64,
    /// RoIAlign output side for the box/class/correlation head.
    pub box_pool: usize,
    /// A box of side √(wh) is pooled from FPN level
    /// ⌊log2(√(wh) / pool_canonical)⌋ (clamped): the finest level where it
    /// spans fewer than 2 · `pool_canonical` / 4 feature cells. 56 is
    /// detectron2's rule (224 px at stride 16): boxes of 112 px and more
    /// span 14–28 cells, smaller ones come from stride 4, and so do all the
    /// catalog's parts (√(wh) 20–76 px). Models of format 4 and earlier
    /// lack the field and used the anchors' level (`8√2`): a 72-px valve
    /// came from stride 16, 4.5 cells across its thin ring.
    #[serde(default = "legacy_pool_canonical")]
    pub pool_canonical: f64,
    /// RoIAlign output side for the mask head.
    pub mask_pool: usize,
    /// The mask head's 2× upsamplings (transposed convolutions): the mask
    /// is `mask_pool · 2^mask_up` on a side ([`RoiConfig::mask_side`]).
    /// At 28 a perfect mask on the true box reaches a mean IoU of 0.81 on
    /// a valve's thin ring (11% of them under 0.75, AP75's bar), at 56
    /// 0.92 (all above; `--example mask_ceiling`); the other objects' parts
    /// reach 0.94–0.96 at 28 already. Pooling 28 instead of 14 gets there
    /// too but took 1.65× the time per training step; a second upsampling
    /// 1.1–1.2× in short runs. A 60-minute valve run with 2 (session 22,
    /// the README's one-object commands) was ahead of the shipped model's
    /// at every validation (AP50 / AP75 0.466 / 0.113 against 0.394 / 0.075
    /// at 5000 steps, 0.542 / 0.169 against 0.498 / 0.112 at 8000) but made
    /// only 9270 steps on a slower day against its 14931, and ended level
    /// with it (validation 0.575 / 0.195 against 0.577 / 0.193; test, tuned,
    /// 0.612 / 0.260 / 0.533 against 0.659 / 0.272 / 0.578). Run in turn on
    /// one VM (session 23), 60 minutes each made the same 11 380 steps, and
    /// 2 beat 1 on the valve test set (0.629 / 0.268 / 0.576 against 0.621
    /// / 0.231 / 0.559 at the shipped model's settings), still short of the
    /// shipped model's faster hour; a third run (session 24, 10638 steps
    /// on a slow hour) 0.632 / 0.282 / 0.580 there. The presets keep 1,
    /// which the other objects need no more than (`train --set
    /// roi.mask_up=2` for a valve).
    /// Models saved before the field have one.
    #[serde(default = "one")]
    pub mask_up: usize,
    /// The mask head's frame is the part box grown on every side by this
    /// fraction of its √(wh) ([`crate::detector::mask_box`]): a mask
    /// cannot reach past its frame, and the shipped model's detected boxes
    /// (no margin) left out a mean 10% (median 6%, p90 26%) of the pixels
    /// of the val6 parts they matched; at 0.1 a perfect 28×28 mask on the
    /// true box loses 0.01–0.02 of IoU on the bar-like parts and 0.03 on
    /// the valve's ring (`--example mask_ceiling`). Trained at 0.1 by the
    /// README's 60-minute run (9464 steps), the boxes left out 5.5%
    /// (median 0), but part-level mask AP75 / mIoU stayed 0.319 / 0.548
    /// (0.318 / 0.554 without), val6 AP50 / AP75 / mIoU 0.582 / 0.291 /
    /// 0.568 (0.585 / 0.283 / 0.570) and the mean AP50 over the six
    /// one-object test sets 0.455 (0.472): the mask head's own errors
    /// dominate, so the presets keep 0 (`train --set roi.mask_margin=0.1`
    /// to try it). Set at inference only on a model trained without one,
    /// the head, trained on proposals that miss their parts' edges, does
    /// segment the part in the grown frame: `partseg tune` tries 0, 0.03
    /// and 0.06 on the validation set. Session 26, AP50 / AP75, the
    /// tri-sleeve model: validation 0.925 / 0.708, 0.925 / 0.719, 0.924 /
    /// 0.717 at 0 / 0.03 / 0.06, test 0.918 / 0.739 at 0 and 0.918 / 0.750
    /// at 0.03 (0.753 at 0.05, 0.751 at 0.1); the wrench's chose 0.03 too
    /// (test 0.591 / 0.270 → 0.599 / 0.268); the T-screw, L-connector,
    /// valve and handle models lose with a margin (valve validation 0.626
    /// / 0.193 → 0.592 / 0.156 at 0.03: a grown frame thickens its thin
    /// ring; T-screw test 0.860 / 0.695 → 0.850 / 0.686 at 0.05). Models
    /// saved before the field have none.
    #[serde(default)]
    pub mask_margin: f64,
    /// The box head, and the correlation head's input of the part itself,
    /// pool the box grown on every side by this fraction of its √(wh)
    /// ([`crate::detector::box_frame`]); the box deltas stay those of the
    /// box. A 6-px shaft or bar spans under two cells of the stride-4 map,
    /// so its 7×7 pooling resamples those cells seven times across, and
    /// a part cut by the bar over it shows nothing of where the cut is:
    /// the grown frame shows the edge of the occluder and the part's
    /// surroundings at no extra cost. A training setting (the heads learn
    /// on their frame). Session 48, the T-screw's shipped recipe (two
    /// densities, 256 RoIs, 13500 steps) with 0.25: ahead on the 12
    /// validation scenes at 13 of 14 validations (the end 0.932 / 0.809
    /// against 0.918 / 0.765), but tuned, AP50 / AP75 / mIoU on val40
    /// 0.920 / 0.810 / 0.829 against 0.918 / 0.806 / 0.838, test 0.917 /
    /// 0.801 / 0.835 against 0.929 / 0.803 / 0.846, fresh 0.910 / 0.787 /
    /// 0.822 against 0.920 / 0.786 / 0.831; `--example part_ap` on val40
    /// found the same share of parts at mask IoU 0.5 (bars 0.936, the
    /// T-bars 0.916 against 0.914) and fewer at 0.75 (bars 0.814 against
    /// 0.837): the coarser bins cost precision and found no more parts.
    /// So the presets keep 0. Models saved before the field have none.
    #[serde(default)]
    pub box_margin: f64,
    /// Test-time flip: the RoI heads also run on the image's mirror, each
    /// RoI's class probabilities, box deltas, mask, u and sibling map the
    /// mean of the two views' ([`crate::mirror`]); the proposals are the
    /// image's. An inference setting, `partseg tune`'s first; `segment
    /// --no-flip` turns it off for speed: it costs a second backbone pass
    /// and doubles the heads (network 168 → 289 ms, `cargo bench -p
    /// partseg-net --bench segment`, session 27). Measured then with the
    /// shipped models at their settings on 20 fresh scenes of each object
    /// (`synth --scenes 20 --per-scene 40-80 --seed 1019`), mean AP50 /
    /// AP75 / mIoU of the six 0.760 / 0.488 / 0.694 without, 0.770 / 0.497
    /// / 0.701 with it (T-screw 0.836 / 0.643 → 0.852 / 0.677, L-connector
    /// 0.818 / 0.602 → 0.834 / 0.613; valve and tri-sleeve AP75 within
    /// 0.01 either way); `models/default` on 20 mixed scenes 0.659 / 0.354
    /// / 0.617 → 0.684 / 0.382 / 0.629. Averaging only the parts kept
    /// after the first box-head pass cost 1.59× instead of 1.72× and
    /// scored the same on one object but less on mixed bins (0.676 / 0.374
    /// / 0.623: the class probabilities of the proposals gain most); one
    /// batch of two images through the backbone was slower than two
    /// passes. Models saved before the field have it off.
    #[serde(default)]
    pub flip_test: bool,
    /// The vertical mirror as another view of the test-time flip (y → H −
    /// y; with [`RoiConfig::flip_test`] also the half turn, four views in
    /// all, `segment --flips 4`): the training augmentation covers
    /// quarter turns and flips, so these views are as familiar to the net
    /// as the mirror. Session 28, the shipped models, four views against
    /// each model's own setting (two views, or one for the tri-sleeve and
    /// L-connector): on 20 fresh scenes of each object (`synth --scenes 20
    /// --per-scene 40-80 --seed 1019`) mean AP50 / AP75 / mIoU 0.769 /
    /// 0.508 / 0.700 → 0.779 / 0.526 / 0.709, every object gaining (handle
    /// AP75 0.516 → 0.557, L-connector AP50 0.818 → 0.841), on the test
    /// sets 0.791 / 0.548 / 0.717 → 0.804 / 0.572 / 0.727; `models/default`
    /// on 20 mixed scenes 0.684 / 0.382 / 0.629 → 0.695 / 0.407 / 0.639.
    /// It costs 2.1× the network time of two views (`cargo bench -p
    /// partseg-net --bench segment`: 406 → 867 ms on a slow hour), so the
    /// shipped models leave it off and `tune` does not choose it. Models
    /// saved before the field have it off.
    #[serde(default)]
    pub flip_test_vertical: bool,
    /// The mask head also reads the stride-2 backbone stage, pooled on
    /// the mask frame at the mask's own resolution and joined to the
    /// upsampled head features by a 1×1 layer ([`crate::model::MaskHead`]):
    /// the FPN's finest map has stride 4, coarse for a valve's 4-px ring
    /// or a 6-px shaft, and a 1×1 join costs a sixth of the head's
    /// multiplies where a 3×3 one would more than double them. One
    /// 60-minute valve-only run each (session 12, README's valve commands):
    /// the same time per step (2000 steps in 715 s vs 737 s; 7484 steps vs
    /// 7689), valve test set AP50 / AP75 / mIoU 0.553 / 0.163 / 0.495
    /// against 0.528 / 0.134 / 0.491 (validation 0.475 / 0.094 / 0.452 vs
    /// 0.481 / 0.072 / 0.451), but the network took 297–309 ms an image of
    /// that set against 245–275 ms (run in turn). The README's six-object
    /// run with it (session 13, on a VM ~20% slower that day: 7839 steps
    /// against the shipped model's 9295) did not show it: val6 AP50 0.531
    /// (0.518 at step 7000, shipped 0.493), 12 other mixed scenes (seed
    /// 1013) 0.585 / 0.307 / 0.589 against 0.657 / 0.340 / 0.605, mean
    /// over the six one-object test sets 0.466 / 0.235 / 0.519 against
    /// 0.472 / 0.250 / 0.522 (wrench 0.311 vs 0.270, handle 0.399 vs
    /// 0.493). So the presets leave it off (`train --set
    /// roi.mask_fine=true` for a one-object model of a thin part).
    /// `models/valve` has it since session 41: with the valve's recipe
    /// (192² crops, 56×56 masks) and both training fixes of session 40,
    /// 16338 steps in 60 minutes gave validation AP50 0.598 (the model
    /// before it, without: 0.578 after 18198 steps), tuned test 0.700 /
    /// 0.372 / 0.620 against 0.653 / 0.352 / 0.579.
    /// Models saved before the field have none.
    #[serde(default)]
    pub mask_fine: bool,
    pub sampling: usize,
    pub fc_dim: usize,
    pub mask_convs: usize,
    pub mask_dim: usize,
    /// At most this many positive RoIs per image train the mask head.
    /// Why not all of them (up to 32 with the presets' RoI sampling): a
    /// 60-minute valve run with 32 was behind the run with 16 at the same
    /// steps (val AP50 0.434 vs 0.440 at 7000) and, with fewer steps in its
    /// time, ended lower on the test set (0.521 / 0.150 / 0.482 against
    /// 0.551 / 0.163 / 0.495).
    pub mask_rois_per_image: usize,
    /// The correlation head's context square around a part box has side
    /// `max(corr_context · max(w, h), corr_min_context)` pixels: the
    /// larger of a multiple of the part and a typical object's reach.
    /// 256 px (a whole wrench, ~150 px long, from any of its parts) on a
    /// 12 × 12 sibling map, against 128 px on 8 × 8, in one 60-minute run
    /// each on the six objects (6174 steps, 13 minutes of it beside a CI
    /// run, vs 6333): val6 AP50 / AP75 / mIoU 0.504 / 0.248 / 0.529 vs
    /// 0.483 / 0.215 / 0.516, mean AP50 over the six one-object test sets
    /// 0.413 vs 0.405; wrench 0.236 vs 0.154, t-screw 0.399 vs 0.446.
    pub corr_context: f64,
    pub corr_min_context: f64,
    /// The sibling map divides the context square into this many cells a
    /// side ([`crate::siblings`]).
    pub corr_grid: usize,
    /// Weight of the sibling map's BCE (summed over its cells, a mean over
    /// the positives) in the training loss. At 1 this term was 3.3–5.0 of
    /// a total loss of 5.8–8.0 late in a run (and 10 of 14 at first), so
    /// it drove the shared features and, through gradient clipping, damped
    /// the other heads. The README's 60-minute run, 1 against 0.25: val6
    /// AP50 by step 2000 0.217 / 0.288, 4000 0.341 / 0.453, 7000 0.414 /
    /// 0.493, end 0.523 / 0.585 (AP75 0.252 / 0.283, mIoU 0.549 / 0.570);
    /// mean AP50 over the six one-object test sets 0.452 / 0.472 (handle
    /// 0.416 → 0.493, valve 0.201 → 0.255, L-connector 0.593 → 0.576).
    #[serde(default = "legacy_sibling_weight")]
    pub sibling_weight: f64,
    /// A sibling-map cell at least this probable is a v. An inference
    /// setting (edit `model.json` to change it). Instance AP50 on the
    /// L-connector at ~900 steps: 0.17 at 0.5, 0.28 at 0.15, 0.30 at 0.08;
    /// on the six-object validation set at 1000 steps: 0.046 at 0.5, 0.083
    /// at 0.1, 0.082 at 0.05, and a per-class cap on the number of v's
    /// (the class's part count − 1) lowered it to 0.076.
    pub sibling_thresh: f64,
    /// The threshold of each class (network class order) where it differs
    /// from `sibling_thresh`'s: `partseg tune` chooses them on a
    /// validation set; empty, every class has `sibling_thresh`. The maps
    /// of one model are not equally sure of each object: the shipped
    /// model's best threshold on the one-object test sets was 0.1 for the
    /// T-screw (AP50 0.510, 0.445 at 0.2) and 0.3 for the wrench (0.329,
    /// 0.270 at 0.1), and a wrench-only model's 0.4 on its validation
    /// scenes (0.416, 0.388 at 0.1).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub class_sibling_thresh: Vec<f64>,
    /// A pasted mask keeps the pixels at least this probable. An inference
    /// setting: on occluded parts the head hedges (a valve's ring comes out
    /// at 0.3–0.55), and on the six-object validation set at 6661 steps
    /// 0.4 gave mask AP50 / AP75 / mIoU 0.221 / 0.122 / 0.239 against
    /// 0.215 / 0.118 / 0.221 at 0.5 and 0.218 / 0.116 / 0.251 at 0.3.
    /// `partseg tune` chooses it (0.3–0.5) since session 66: the shipped
    /// valve's 40 tuning scenes gave AP50 / AP75 0.797 / 0.514 at 0.4,
    /// 0.816 / 0.513 at 0.35 and 0.816 / 0.501 at 0.3; on the wrench and
    /// the T-screw no value gained more than 0.003 AP50 + AP75 (session 66;
    /// the wrench retrained in session 67 took 0.45).
    pub mask_thresh: f64,
    /// A detection's score is its class probability times its mask
    /// quality to this power (0: the class probability alone). The mask
    /// quality is the mean probability of the pixels its mask keeps: the
    /// class head is sure of a part that is there (a valve model's scores
    /// have a median of 0.9999) but not of how well its mask fits, and a
    /// hedged mask — an occluded ring, a part seen through a gap — is the
    /// one that misses, so ranking crisp masks first raises AP. An
    /// inference setting; on the one-object test sets with the shipped
    /// one-object models, AP50 / AP75 at 0 → 1 → 2 → 4: valve 0.551 /
    /// 0.163 → 0.586 / 0.230 (the same at 1, 2 and 4), handle 0.771 / 0.512
    /// → 0.775 / 0.519 → 0.776 / 0.526 → 0.782 / 0.538, wrench 0.517 / 0.194
    /// → 0.524 / 0.200 → 0.529 / 0.203 → 0.534 / 0.205, T-screw 0.843 /
    /// 0.630 → 0.845 / 0.634 → 0.846 / 0.635 → 0.843 / 0.635, tri-sleeve
    /// 0.871 → 0.872 → 0.873 → 0.874, L-connector 0.826 / 0.597 → 0.827 /
    /// 0.598 → 0.827 / 0.597 → 0.826 / 0.594; `models/default` on 12 mixed
    /// scenes (seed 1013) 0.654 / 0.341 → 0.664 / 0.348 → 0.667 / 0.349 →
    /// 0.668 / 0.352. Models written before it get 2 too; `partseg tune`
    /// tries 0, 1, 2 and 4 on a validation set.
    #[serde(default = "default_mask_score_power")]
    pub mask_score_power: f64,
    /// Detections scoring below this are dropped. An inference setting:
    /// with `aggregate_eps` 30, 0.2 beat 0.3 on each of the six one-object
    /// test sets (AP50 e.g. L-connector 0.347 → 0.365, handle 0.159 →
    /// 0.204) at 6661 steps.
    pub score_thresh: f64,
    /// ε (pixels) of the part aggregation for this model's offsets
    /// (`partseg_core::aggregate`). An inference setting: the network's
    /// sibling centres err by a median 9 px and a p90 of 53 px, more than
    /// the σ = 4 px that the oracle test's ε = 20 was chosen for; on the
    /// six-object validation set at 6661 steps AP50 was 0.179 at 15, 0.221
    /// at 20, 0.230 at 30, 0.231 at 40, 0.222 at 50, and 30 raised AP50 on
    /// every one-object test set (tri-sleeve 0.591 → 0.597, wrench 0.090
    /// → 0.111, t-screw 0.194 → 0.221). Rechecked on the model pooled by
    /// `pool_canonical` 56 (6333 steps): 0.311 at 20, 0.329 at 30, 0.325
    /// at 40. The wrench with halved bars (`decouple --max-elongation 5`,
    /// session 64), whose parts are shorter, was best below the 15 that
    /// `tune` then tried first: AP50 / AP75 0.664 / 0.343 at 15 and 0.676 /
    /// 0.351 at 12 on its 40 tuning scenes, 0.705 / 0.391 and 0.716 / 0.394
    /// on its test scenes (0.658 / 0.346 at 10); `tune` tries 10 and 12
    /// since.
    pub aggregate_eps: f64,
    /// How far a weak part's links move down aggregation's order, in ε
    /// (`partseg_core::aggregate::Params::score_weight`): an inference
    /// setting that `partseg tune` chooses (0, 1, 2, 4 or 8). 0, the
    /// presets' and older models', orders links by their offsets' errors.
    #[serde(default)]
    pub aggregate_score_weight: f64,
    /// IoU above which a part detection suppresses a lower-scored one of
    /// any class: one place holds one part, and per-class NMS kept
    /// duplicates of another class. Measured on the previous model (mean
    /// AP50 / AP75 / mIoU over the six one-object test sets; val6 AP50 /
    /// AP75; part detections in a 40-object scene): per class at 0.5
    /// 0.406 / 0.178 / 0.497, 0.474 / 0.193, 215; per class at 0.4 0.404 /
    /// 0.188 / 0.491, 0.473 / 0.195, 171; all classes at 0.5 0.410 / 0.193
    /// / 0.490, 0.484 / 0.204, 198; all classes at 0.4 0.405 / 0.201 /
    /// 0.480, 0.483 / 0.215, 151 — the default: the mask head's cost is
    /// per detection. Rechecked in session 18 with the one-object models
    /// (test AP50 / AP75 at 0.4 → 0.5 → 0.6): a multi-part object loses
    /// as duplicates survive and group into fragments (tri-sleeve 0.873 /
    /// 0.662 → 0.869 / 0.616 → 0.854 / 0.513, wrench 0.529 / 0.203 → 0.528
    /// / 0.183 → 0.481 / 0.123, `models/default` on 12 mixed scenes 0.667 /
    /// 0.349 → 0.655 / 0.323 → 0.597 / 0.257), but the valve, one part
    /// whose rings overlap, gains: on its validation scenes AP50 0.544 /
    /// 0.570 / 0.570 / 0.585 / 0.581 at 0.4 / 0.5 / 0.6 / 0.7 / 0.8, so
    /// `models/valve` had 0.7 (test 0.586 / 0.230 / mIoU 0.495 → 0.620 /
    /// 0.230 / 0.550). `partseg tune` tries 0.3–0.8 on a validation set
    /// (and found the valve's 0.7 again; for session 41's valve model,
    /// 0.8: 40 validation scenes AP50 0.705 at 0.7, 0.712 at 0.8).
    pub nms: f64,
    /// Extra passes of the box head over the kept boxes at inference
    /// (iterative box regression; training is unchanged): each pass moves
    /// every box kept by the NMS by the head's deltas for its own pooled
    /// features, then suppresses again those that now overlap (duplicates
    /// converge). One regression step falls short of a thin part's box (it
    /// is trained on proposals as far as IoU 0.5 off), and a bar's box IoU
    /// drops fast with its angle: with the shipped wrench model only 47% of
    /// the handles (short side under a fifth of the long) had a detected
    /// box at IoU ≥ 0.5, against 66% of its other parts (`--example
    /// part_ap`). Measured with the shipped models (session 25), AP50 /
    /// AP75 at 0 → 1 → 2 passes on the one-object test sets: T-screw 0.846
    /// / 0.685 → 0.870 / 0.707 → 0.860 / 0.695, wrench 0.586 / 0.236 →
    /// 0.581 / 0.269 → 0.591 / 0.270, handle 0.790 / 0.565 → 0.784 / 0.585
    /// → 0.785 / 0.591, L-connector 0.855 / 0.628 → 0.861 / 0.639 → 0.854 /
    /// 0.647, tri-sleeve and valve within 0.01; the mean of the six 0.776 /
    /// 0.521 → 0.781 / 0.536 → 0.779 / 0.538, on their validation scenes
    /// 0.745 / 0.468 → 0.739 / 0.470 → 0.741 / 0.475; `models/default` on
    /// 12 mixed scenes 0.708 / 0.407 → 0.707 / 0.416 → 0.708 / 0.410
    /// (validation 0.671 / 0.337 → 0.674 / 0.341 → 0.671 / 0.355). A pass
    /// costs a box head over the kept boxes: 1% of the network in the
    /// `segment` bench. Refining every candidate before the NMS instead
    /// scored about the same (T-screw 0.872 / 0.715, mixed 0.709 / 0.417)
    /// at 19% more network time. On `demo` scenes (40 objects, seeds 1–8)
    /// `models/default` had 0.867 / 0.573 / mIoU 0.732 at 0, 0.865 / 0.609
    /// / 0.743 at 1 and 0.847 / 0.590 / 0.708 at 2 (without the second
    /// NMS 0.858 / 0.602 / 0.739 and 0.851 / 0.591 / 0.734): a second pass
    /// pulls the boxes of touching parts together, so the presets and
    /// `models/default` have 1; `partseg tune` tries 0, 1 and 2 (the
    /// T-screw, wrench and handle models took 2 on their validation
    /// scenes). Models saved before the field have 0.
    #[serde(default)]
    pub refine_passes: usize,
    /// Whether each pixel that several instances claim goes to one of
    /// them, the one whose part masks are the surest of it
    /// ([`partseg_core::exclusive`]): the ground truth's visible masks do
    /// not overlap, and where a RoI's mask takes in the object over it
    /// the occluded object's mask loses those pixels. Session 42, the
    /// models shipped at its start with it off → on (AP50 / AP75 / mIoU):
    /// on their 40 validation scenes valve 0.712 / 0.361 / 0.618 → 0.720 / 0.389 /
    /// 0.627, handle 0.848 / 0.644 / 0.775 → 0.857 / 0.681 / 0.788,
    /// T-screw 0.898 / 0.757 / 0.812 → 0.899 / 0.778 / 0.824, wrench
    /// 0.634 / 0.338 / 0.622 → 0.645 / 0.352 / 0.629, tri-sleeve 0.945 /
    /// 0.768 / 0.821 → 0.946 / 0.781 / 0.831, L-connector 0.882 / 0.678 /
    /// 0.782 → 0.889 / 0.698 / 0.791, `models/default` on mixed scenes
    /// 0.768 / 0.472 / 0.680 → 0.771 / 0.504 / 0.690; on the test scenes
    /// AP75 +0.011–0.035 for each, AP50 +0.001–0.018. The presets
    /// and every shipped model have it on; it takes the aggregate stage
    /// from 1.7 to 6.5 ms on the `segment` bench's mixed scenes, from 3
    /// to 15 ms on the valve's test scenes. Models saved before
    /// the field have it off; `partseg tune` tries both.
    #[serde(default)]
    pub exclusive: bool,
    /// Part detections kept per image, best first. 200 cut off the parts
    /// of dense scenes (a wrench scene has ~250 visible parts); 500 with
    /// the proposal counts above (see [`RpnConfig::pre_nms_test`]).
    pub max_detections: usize,
}

/// [`RoiConfig::sibling_weight`] of models saved before the field.
fn legacy_sibling_weight() -> f64 {
    1.0
}

/// [`RoiConfig::pool_canonical`] of models saved before the field: the
/// level whose anchor size (16 px at stride 4, doubling) is nearest the
/// box's in log scale.
fn legacy_pool_canonical() -> f64 {
    8.0 * std::f64::consts::SQRT_2
}

/// [`RoiConfig::mask_up`] of the presets and of models saved before it.
fn one() -> usize {
    1
}

/// [`RoiConfig::mask_score_power`], of the presets and of models saved
/// before the field alike (an inference setting that helps them as much).
fn default_mask_score_power() -> f64 {
    2.0
}

/// detectron2's rotated box-regression weights for the RoI head
/// ([`RoiConfig::box_weights`]); the RPN uses all ones.
fn detectron2_box_weights() -> [f64; 5] {
    [10.0, 10.0, 5.0, 5.0, 1.0]
}
const RPN_BOX_WEIGHTS: [f64; 5] = [1.0, 1.0, 1.0, 1.0, 1.0];

impl RoiConfig {
    /// The side of the mask head's output grid.
    pub fn mask_side(&self) -> usize {
        self.mask_pool << self.mask_up
    }

    /// The sibling-map threshold of network class `class`.
    pub fn sibling_thresh_of(&self, class: usize) -> f64 {
        self.class_sibling_thresh
            .get(class)
            .copied()
            .unwrap_or(self.sibling_thresh)
    }
}

impl NetConfig {
    /// The preset called `name`: `tiny` (unit tests, seconds per hundred
    /// steps) or `default` (the shipped models).
    pub fn preset(name: &str, num_classes: usize, max_parts: usize) -> anyhow::Result<NetConfig> {
        let mut c = NetConfig {
            preset: name.to_string(),
            backbone_channels: [16, 32, 64, 96],
            fpn_channels: 64,
            norm_groups: 8,
            anchors: AnchorSpec {
                sizes: vec![16.0, 32.0, 64.0],
                aspect_ratios: vec![1.0, 0.5, 0.25],
                angles: vec![-60.0, -30.0, 0.0, 30.0, 60.0, 90.0],
            },
            rpn: RpnConfig {
                iou_high: 0.6,
                iou_low: 0.3,
                batch_per_image: 256,
                positive_fraction: 0.5,
                pre_nms_train: 1000,
                post_nms_train: 300,
                pre_nms_test: 4000,
                post_nms_test: 1500,
                nms: 0.7,
            },
            roi: RoiConfig {
                iou_fg: 0.5,
                box_weights: detectron2_box_weights(),
                batch_per_image: 128,
                positive_fraction: 0.5,
                box_pool: 7,
                pool_canonical: 56.0,
                mask_pool: 14,
                mask_up: one(),
                mask_margin: 0.0,
                box_margin: 0.0,
                flip_test: false,
                flip_test_vertical: false,
                mask_fine: false,
                sampling: 2,
                fc_dim: 256,
                mask_convs: 3,
                mask_dim: 32,
                mask_rois_per_image: 16,
                corr_context: 2.5,
                corr_min_context: 256.0,
                corr_grid: 12,
                sibling_weight: 0.25,
                sibling_thresh: 0.1,
                class_sibling_thresh: Vec::new(),
                mask_thresh: 0.4,
                mask_score_power: default_mask_score_power(),
                score_thresh: 0.2,
                aggregate_eps: 30.0,
                aggregate_score_weight: 0.0,
                nms: 0.4,
                refine_passes: 1,
                exclusive: true,
                max_detections: 500,
            },
            num_classes,
            max_parts,
            train_size: 256,
            complete_boxes: PerClass::All(false),
            box_deltas: DeltaAxes::Box,
        };
        match name {
            "default" => {}
            "tiny" => {
                c.backbone_channels = [8, 16, 24, 32];
                c.fpn_channels = 32;
                c.norm_groups = 4;
                c.roi.fc_dim = 128;
                c.roi.mask_convs = 2;
                c.rpn.batch_per_image = 128;
                c.train_size = 128;
                // Its test crops are 96–128 px: the small context square.
                c.roi.corr_min_context = 128.0;
                c.roi.corr_grid = 8;
            }
            other => anyhow::bail!("unknown preset '{other}' (known: tiny, default)"),
        }
        Ok(c)
    }

    /// The RPN's deltas from anchors to boxes.
    pub fn rpn_coder(&self) -> BoxCoder {
        BoxCoder {
            weights: RPN_BOX_WEIGHTS,
            axes: self.box_deltas,
        }
    }

    /// The box head's deltas from RoIs to boxes.
    pub fn roi_coder(&self) -> BoxCoder {
        BoxCoder {
            weights: self.roi.box_weights,
            axes: self.box_deltas,
        }
    }

    /// Sets the field at dotted path `key` (e.g. `roi.mask_pool`) to
    /// `value`, read as JSON (a bare word is a string), for `train --set`:
    /// any shape or sampling setting can be tried without a new preset.
    /// The class count, part count and preset name come from the dataset
    /// and the preset, so they cannot be set.
    pub fn set(&mut self, key: &str, value: &str) -> anyhow::Result<()> {
        if matches!(key, "num_classes" | "max_parts" | "preset") {
            anyhow::bail!("{key} cannot be set: it comes from the dataset or the preset");
        }
        let mut tree = serde_json::to_value(&*self)?;
        let mut slot = &mut tree;
        for name in key.split('.') {
            slot = slot
                .as_object_mut()
                .and_then(|o| o.get_mut(name))
                .ok_or_else(|| anyhow::anyhow!("no setting '{key}' (see model.json's config)"))?;
        }
        *slot = serde_json::from_str(value).unwrap_or_else(|_| value.into());
        let cfg: NetConfig =
            serde_json::from_value(tree).map_err(|e| anyhow::anyhow!("{key}={value}: {e}"))?;
        cfg.check()?;
        *self = cfg;
        Ok(())
    }

    /// Checks what the network's construction and the training loop rely
    /// on, so that a bad `--set` or an edited `model.json` is an error
    /// rather than a panic.
    pub fn check(&self) -> anyhow::Result<()> {
        use anyhow::ensure;
        let g = self.norm_groups;
        let mut chans = self.backbone_channels.to_vec();
        chans.extend([self.fpn_channels, self.roi.mask_dim]);
        ensure!(g >= 1, "norm_groups must be at least 1");
        for c in chans {
            ensure!(
                c >= 1 && c.is_multiple_of(g.min(c)),
                "channel count {c} is not a multiple of norm_groups {g}"
            );
        }
        let a = &self.anchors;
        ensure!(
            a.sizes.len() == self.strides().len(),
            "anchors.sizes needs one size per FPN level ({})",
            self.strides().len()
        );
        ensure!(
            !a.aspect_ratios.is_empty() && !a.angles.is_empty(),
            "anchors need aspect ratios and angles"
        );
        let positive = a.sizes.iter().chain(&a.aspect_ratios).all(|&v| v > 0.0);
        ensure!(positive, "anchor sizes and aspect ratios must be positive");
        let r = &self.roi;
        for (name, v) in [
            ("roi.box_pool", r.box_pool),
            ("roi.mask_pool", r.mask_pool),
            ("roi.sampling", r.sampling),
            ("roi.fc_dim", r.fc_dim),
            ("roi.corr_grid", r.corr_grid),
            ("roi.batch_per_image", r.batch_per_image),
            ("roi.mask_rois_per_image", r.mask_rois_per_image),
            ("rpn.batch_per_image", self.rpn.batch_per_image),
        ] {
            ensure!(v >= 1, "{name} must be at least 1");
        }
        ensure!(
            r.box_weights.iter().all(|&w| w.is_finite() && w > 0.0),
            "roi.box_weights must be 5 positive numbers, not {:?}",
            r.box_weights
        );
        ensure!(
            r.refine_passes <= 2,
            "roi.refine_passes must be 0, 1 or 2, not {}",
            r.refine_passes
        );
        ensure!(
            (1..=3).contains(&r.mask_up),
            "roi.mask_up must be 1, 2 or 3, not {}",
            r.mask_up
        );
        for (name, v) in [
            ("rpn.iou_high", self.rpn.iou_high),
            ("rpn.iou_low", self.rpn.iou_low),
            ("rpn.positive_fraction", self.rpn.positive_fraction),
            ("rpn.nms", self.rpn.nms),
            ("roi.iou_fg", r.iou_fg),
            ("roi.positive_fraction", r.positive_fraction),
            ("roi.sibling_thresh", r.sibling_thresh),
            ("roi.mask_thresh", r.mask_thresh),
            ("roi.score_thresh", r.score_thresh),
            ("roi.nms", r.nms),
        ]
        .into_iter()
        .chain(
            r.class_sibling_thresh
                .iter()
                .map(|&v| ("roi.class_sibling_thresh", v)),
        ) {
            ensure!(
                (0.0..=1.0).contains(&v),
                "{name} must lie in [0, 1], not {v}"
            );
        }
        let t = r.class_sibling_thresh.len();
        ensure!(
            t == 0 || t == self.num_classes,
            "roi.class_sibling_thresh needs one threshold per class ({}), not {t}",
            self.num_classes
        );
        if let PerClass::Each(each) = &self.complete_boxes {
            ensure!(
                each.len() == self.num_classes,
                "complete_boxes needs true or one true/false per class ({}), not {}",
                self.num_classes,
                each.len()
            );
        }
        for (name, v) in [
            ("roi.mask_margin", r.mask_margin),
            ("roi.box_margin", r.box_margin),
            ("roi.sibling_weight", r.sibling_weight),
            ("roi.aggregate_eps", r.aggregate_eps),
            ("roi.aggregate_score_weight", r.aggregate_score_weight),
            ("roi.corr_context", r.corr_context),
            ("roi.corr_min_context", r.corr_min_context),
            ("roi.pool_canonical", r.pool_canonical),
            ("roi.mask_score_power", r.mask_score_power),
        ] {
            ensure!(v.is_finite() && v >= 0.0, "{name} must be ≥ 0, not {v}");
        }
        ensure!(
            self.train_size >= 64 && self.train_size.is_multiple_of(16),
            "train_size must be a multiple of 16, at least 64, not {}",
            self.train_size
        );
        Ok(())
    }

    /// The most v's a part gets (N_max − 1, at least one).
    pub fn max_vs(&self) -> usize {
        self.max_parts.saturating_sub(1).max(1)
    }

    /// Strides of the FPN levels.
    pub fn strides(&self) -> [f64; 3] {
        [4.0, 8.0, 16.0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A model saved before `box_deltas` was trained on image-axes deltas.
    #[test]
    fn models_without_box_deltas_read_them_on_image_axes() {
        let c = NetConfig::preset("default", 1, 2).unwrap();
        let mut json = serde_json::to_value(&c).unwrap();
        assert_eq!(json["box_deltas"], "box");
        json.as_object_mut().unwrap().remove("box_deltas");
        let old: NetConfig = serde_json::from_value(json).unwrap();
        assert_eq!(old.box_deltas, DeltaAxes::Image);
    }

    /// Every model saved before `roi.box_weights` decodes with
    /// detectron2's weights, and so do the presets.
    #[test]
    fn models_without_box_weights_read_detectron2_s() {
        let c = NetConfig::preset("default", 1, 2).unwrap();
        assert_eq!(c.roi_coder().weights, [10.0, 10.0, 5.0, 5.0, 1.0]);
        let mut json = serde_json::to_value(&c).unwrap();
        json["roi"].as_object_mut().unwrap().remove("box_weights");
        let old: NetConfig = serde_json::from_value(json).unwrap();
        assert_eq!(old.roi.box_weights, c.roi.box_weights);
    }

    #[test]
    fn set_changes_one_field_and_refuses_what_would_not_build() {
        let mut c = NetConfig::preset("default", 6, 6).unwrap();
        let base = c.clone();
        c.set("roi.mask_pool", "28").unwrap();
        c.set("backbone_channels", "[16, 32, 64, 128]").unwrap();
        assert_eq!((c.roi.mask_pool, c.backbone_channels[3]), (28, 128));
        assert_eq!(c.roi.box_pool, base.roi.box_pool);
        let mut d = c.clone();
        d.set("complete_boxes", "[true,false,true,true,true,true]")
            .unwrap();
        assert_eq!(
            (0..6).map(|k| d.complete_boxes.on(k)).collect::<Vec<_>>(),
            [true, false, true, true, true, true]
        );
        d.set("complete_boxes", "true").unwrap();
        assert!((0..6).all(|k| d.complete_boxes.on(k)));
        assert_eq!(d.box_deltas, DeltaAxes::Box);
        d.set("box_deltas", "image").unwrap();
        assert_eq!(d.roi_coder().axes, DeltaAxes::Image);
        assert_eq!(d.rpn_coder().axes, DeltaAxes::Image);
        d.set("roi.box_weights", "[10, 10, 5, 5, 10]").unwrap();
        assert_eq!(d.roi_coder().weights, [10.0, 10.0, 5.0, 5.0, 10.0]);
        assert_eq!(d.rpn_coder().weights, [1.0; 5]);
        for (key, value, says) in [
            ("roi.mask_pol", "3", "no setting"),
            ("roi", "3", "roi=3"),
            ("roi.mask_pool", "-1", "roi.mask_pool=-1"),
            ("roi.mask_pool", "0", "at least 1"),
            ("roi.mask_rois_per_image", "0", "at least 1"),
            ("roi.mask_up", "0", "roi.mask_up must be 1, 2 or 3"),
            ("roi.mask_up", "4", "roi.mask_up must be 1, 2 or 3"),
            (
                "roi.refine_passes",
                "3",
                "roi.refine_passes must be 0, 1 or 2",
            ),
            ("roi.mask_thresh", "1.5", "[0, 1]"),
            ("norm_groups", "5", "multiple of norm_groups"),
            ("anchors.sizes", "[16, 32]", "one size per FPN level"),
            ("train_size", "100", "multiple of 16"),
            ("num_classes", "3", "cannot be set"),
            (
                "complete_boxes",
                "[true, false]",
                "one true/false per class (6), not 2",
            ),
            ("complete_boxes", "yes", "complete_boxes=yes"),
            ("box_deltas", "frame", "box_deltas=frame"),
            (
                "roi.box_weights",
                "[10, 10, 5, 5]",
                "roi.box_weights=[10, 10, 5, 5]",
            ),
            (
                "roi.box_weights",
                "[10, 10, 5, 5, 0]",
                "roi.box_weights must be 5 positive numbers",
            ),
        ] {
            let mut d = c.clone();
            let e = d.set(key, value).unwrap_err().to_string();
            assert!(e.contains(says), "{key}={value}: {e}");
            assert_eq!(d, c, "a refused setting changes nothing");
        }
    }
}
