//! Choosing a model's inference settings on a validation set (`partseg
//! tune`): the test-time flip ([`crate::config::RoiConfig::flip_test`]),
//! the box head's extra passes
//! ([`crate::config::RoiConfig::refine_passes`]), the RoI NMS IoU
//! ([`crate::config::RoiConfig::nms`]), the mask frame's margin
//! ([`crate::config::RoiConfig::mask_margin`]), the pasted masks'
//! threshold ([`crate::config::RoiConfig::mask_thresh`]), ε
//! ([`crate::config::RoiConfig::aggregate_eps`]), each class's sibling-map
//! threshold ([`crate::config::RoiConfig::class_sibling_thresh`]) and the
//! mask-quality power of the scores
//! ([`crate::config::RoiConfig::mask_score_power`]), the score weight of
//! aggregation's link order
//! ([`crate::config::RoiConfig::aggregate_score_weight`]) and one owner per
//! pixel ([`crate::config::RoiConfig::exclusive`]), one after the other.
//!
//! The flip, the passes, the NMS, the margin and the mask threshold change
//! what the heads give (the threshold: the pasted masks, their centres and
//! their quality), so each value runs the network once per image, scored
//! at the model's other settings (the passes at the chosen flip, the NMS at
//! the chosen passes, the margin at the chosen NMS, the threshold at the
//! chosen margin); the rest act
//! after the network: every setting of the
//! ε × threshold grid only reads the kept sibling maps again
//! ([`crate::siblings::SiblingMap`]), regroups and scores, each power
//! only rescores the kept detections, each link order's weight regroups,
//! and the pixel owners only redraw
//! the instances' masks. A threshold mostly changes the
//! objects of its own class, so each class takes the threshold of its
//! best AP50 + AP75 (`merit`) with all classes at that threshold, for
//! each ε; the ε with the best mean of those wins. Each stage keeps its
//! choice only if it beats what it started from, and the caller writes
//! the result only if it beats the model's settings.

use crate::checkpoint::Model;
use crate::detector::part_score;
use crate::infer::{instances, results, segment, Segmented};
use crate::train::ValSet;
use anyhow::Result;
use partseg_core::coco::ResultEntry;
use partseg_core::eval::{evaluate, ClassMetrics, Summary};
use rayon::prelude::*;

/// Detections kept per image and class by the scoring, as in validation.
const MAX_DETS: usize = 200;

/// The settings tried.
#[derive(Clone, Debug)]
pub struct Grid {
    pub flip: Vec<bool>,
    pub refine: Vec<usize>,
    pub nms: Vec<f64>,
    pub margin: Vec<f64>,
    pub mask_thresh: Vec<f64>,
    pub eps: Vec<f64>,
    pub thresh: Vec<f64>,
    pub power: Vec<f64>,
    pub score_weight: Vec<f64>,
    pub exclusive: Vec<bool>,
}

impl Default for Grid {
    fn default() -> Self {
        Grid {
            flip: vec![false, true],
            refine: vec![0, 1, 2],
            nms: vec![0.3, 0.4, 0.5, 0.6, 0.7, 0.8],
            margin: vec![0.0, 0.03, 0.06],
            mask_thresh: vec![0.3, 0.35, 0.4, 0.45, 0.5],
            eps: vec![10.0, 12.0, 15.0, 20.0, 25.0, 30.0, 40.0],
            thresh: vec![0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7],
            power: vec![0.0, 1.0, 2.0, 4.0],
            score_weight: vec![0.0, 1.0, 2.0, 4.0, 8.0],
            exclusive: vec![false, true],
        }
    }
}

/// Inference settings: the test-time flip, the box head's extra passes,
/// the NMS IoU, the mask frame's margin, the mask threshold, ε, the
/// sibling threshold of each network class, the mask-quality power, the
/// link order's score weight and one owner per pixel.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    pub flip: bool,
    pub refine: usize,
    pub nms: f64,
    pub margin: f64,
    pub mask_thresh: f64,
    pub eps: f64,
    pub thresh: Vec<f64>,
    pub power: f64,
    pub score_weight: f64,
    pub exclusive: bool,
}

impl Settings {
    /// The settings `model` has.
    pub fn of(model: &Model) -> Settings {
        let roi = &model.info.config.roi;
        Settings {
            flip: roi.flip_test,
            refine: roi.refine_passes,
            nms: roi.nms,
            margin: roi.mask_margin,
            mask_thresh: roi.mask_thresh,
            eps: roi.aggregate_eps,
            thresh: (0..model.info.classes.len())
                .map(|c| roi.sibling_thresh_of(c))
                .collect(),
            power: roi.mask_score_power,
            score_weight: roi.aggregate_score_weight,
            exclusive: roi.exclusive,
        }
    }

    /// Writes these settings into `model`'s configuration.
    pub fn apply(&self, model: &mut Model) {
        let roi = &mut model.info.config.roi;
        roi.flip_test = self.flip;
        roi.refine_passes = self.refine;
        roi.nms = self.nms;
        roi.mask_margin = self.margin;
        roi.mask_thresh = self.mask_thresh;
        roi.aggregate_eps = self.eps;
        roi.class_sibling_thresh = self.thresh.clone();
        roi.mask_score_power = self.power;
        roi.aggregate_score_weight = self.score_weight;
        roi.exclusive = self.exclusive;
    }
}

/// A value tried and its scores.
pub type Tried = (f64, Summary);
/// A point of the ε × threshold grid: ε, threshold, scores.
pub type Point = (f64, f64, Summary);
/// Settings and their scores.
pub type Scored = (Settings, Summary);
/// Settings, their scores and the detections they were scored on.
type Best = (Settings, Summary, Vec<Segmented>);

/// What [`tune`] found.
pub struct Tuned {
    pub before: Scored,
    pub after: Scored,
    /// Flip off and on at the model's other settings.
    pub flip: Vec<(bool, Summary)>,
    /// Each number of passes at the chosen flip.
    pub refine: Vec<(usize, Summary)>,
    /// Each NMS value at the chosen passes: (IoU, scores).
    pub nms: Vec<Tried>,
    /// Each margin at the chosen passes and NMS: (margin, scores).
    pub margin: Vec<Tried>,
    /// Each mask threshold at the chosen margin: (threshold, scores).
    pub mask_thresh: Vec<Tried>,
    /// Every grid point at the chosen mask threshold, all classes at one
    /// sibling threshold: (ε, threshold, scores).
    pub grid: Vec<Point>,
    /// Each power at the chosen NMS, mask threshold, ε and sibling
    /// thresholds: (power, scores).
    pub power: Vec<Tried>,
    /// Each link order's score weight at the chosen power: (weight, scores).
    pub score_weight: Vec<Tried>,
    /// Pixel owners off and on at the chosen power and weight.
    pub exclusive: Vec<(bool, Summary)>,
}

impl Tuned {
    /// Whether the chosen settings beat the model's own on the validation
    /// set (AP50 + AP75, `merit`).
    pub fn improves(&self) -> bool {
        better(&self.after.1, &self.before.1)
    }
}

/// What `tune` maximises: AP50 + AP75, both targets of a picking cell.
/// On AP50 alone the L-connector model's validation scenes chose NMS 0.6
/// for 0.002 AP50 at a cost of 0.011 AP75, and its test scenes lost
/// both (0.827 / 0.597 → 0.806 / 0.552).
fn merit(m: &ClassMetrics) -> f64 {
    m.ap50 + m.ap75
}

/// Whether `a` scores better than `b`: [`merit`], then AP50 on a tie.
fn better(a: &Summary, b: &Summary) -> bool {
    let key = |s: &Summary| (merit(&s.average), s.average.ap50);
    key(a) > key(b)
}

/// Runs `model` on `val`'s images (restricted to the classes `only`, as
/// `segment --objects` does) with and without the flip, then once per
/// number of passes at the better, then once per NMS
/// value of `grid` at the best, then once per margin at the best NMS, then
/// once per mask threshold at the best margin, and searches the rest at the
/// best threshold;
/// `progress` is told of each network pass and each scoring as they are
/// done (done, total).
pub fn tune(
    model: &Model,
    val: &ValSet,
    grid: &Grid,
    only: Option<&[usize]>,
    mut progress: impl FnMut(usize, usize),
) -> Result<Tuned> {
    let before = Settings::of(model);
    let flips = with_own(&grid.flip, before.flip);
    let refine_values = with_own(&grid.refine, before.refine);
    let nms_values = with_own(&grid.nms, before.nms);
    let margins = with_own(&grid.margin, before.margin);
    let mask_thresholds = with_own(&grid.mask_thresh, before.mask_thresh);
    let powers = with_own(&grid.power, before.power);
    let weights = with_own(&grid.score_weight, before.score_weight);
    let owners = with_own(&grid.exclusive, before.exclusive);
    let runs = flips.len()
        + refine_values.len()
        + nms_values.len()
        + margins.len()
        + mask_thresholds.len();
    let scorings =
        runs + grid.eps.len() * grid.thresh.len() + 1 + powers.len() + weights.len() + owners.len();
    let total = runs * val.images.len() + scorings;
    let mut done = 0;
    let mut tick = || {
        done += 1;
        progress(done, total);
    };
    let tries = each(&flips, &before, |s, v| s.flip = v);
    let (by_flip, (at_flip, ..)) = by_network(model, val, &tries, &before, only, &mut tick)?;
    let tries = each(&refine_values, &at_flip, |s, v| s.refine = v);
    let (by_refine, (at_refine, ..)) = by_network(model, val, &tries, &before, only, &mut tick)?;
    let tries = each(&nms_values, &at_refine, |s, v| s.nms = v);
    let (by_nms, (at_nms, ..)) = by_network(model, val, &tries, &at_refine, only, &mut tick)?;
    let tries = each(&margins, &at_nms, |s, v| s.margin = v);
    let (by_margin, (at_margin, ..)) = by_network(model, val, &tries, &at_nms, only, &mut tick)?;
    let tries = each(&mask_thresholds, &at_margin, |s, v| s.mask_thresh = v);
    let (by_mask_thresh, (at_mask, at_mask_summary, mut segs)) =
        by_network(model, val, &tries, &at_margin, only, &mut tick)?;
    let (points, grouped) = by_grouping(
        model,
        val,
        grid,
        &mut segs,
        at_mask,
        &at_mask_summary,
        &mut tick,
    )?;
    let tries = each(&powers, &grouped, |s, v| s.power = v);
    let own = Settings {
        power: before.power,
        ..grouped
    };
    let (power, (at_power, _)) = by_scoring(model, val, &mut segs, &tries, &own, &mut tick)?;
    let tries = each(&weights, &at_power, |s, v| s.score_weight = v);
    let (score_weight, (at_weight, _)) =
        by_scoring(model, val, &mut segs, &tries, &at_power, &mut tick)?;
    let tries = each(&owners, &at_weight, |s, v| s.exclusive = v);
    let (exclusive, after) = by_scoring(model, val, &mut segs, &tries, &at_weight, &mut tick)?;
    let own = by_flip.iter().find(|s| s.0 == before);
    let own = own.expect("the model's flip is tried").1.clone();
    Ok(Tuned {
        before: (before, own),
        after,
        flip: tried(by_flip, |s| s.flip),
        refine: tried(by_refine, |s| s.refine),
        nms: tried(by_nms, |s| s.nms),
        margin: tried(by_margin, |s| s.margin),
        mask_thresh: tried(by_mask_thresh, |s| s.mask_thresh),
        grid: points,
        power: tried(power, |s| s.power),
        score_weight: tried(score_weight, |s| s.score_weight),
        exclusive: tried(exclusive, |s| s.exclusive),
    })
}

/// The scores of each of `tries` (settings that change what the network
/// gives: a network pass over `val` each), and the best of them with its
/// detections (a tie goes to `own`).
fn by_network(
    model: &Model,
    val: &ValSet,
    tries: &[Settings],
    own: &Settings,
    only: Option<&[usize]>,
    tick: &mut impl FnMut(),
) -> Result<(Vec<Scored>, Best)> {
    let mut all = Vec::new();
    let mut best: Option<Best> = None;
    for s in tries {
        let mut variant = model.clone();
        s.apply(&mut variant);
        let params = variant.info.aggregate_params();
        let mut segs = Vec::with_capacity(val.images.len());
        for img in &val.images {
            segs.push(segment(&variant, img, &params, only));
            tick();
        }
        let summary = score(model, val, &mut segs, s)?;
        tick();
        all.push((s.clone(), summary.clone()));
        if wins(&summary, best.as_ref().map(|b| &b.1), s == own) {
            best = Some((s.clone(), summary, segs));
        }
    }
    Ok((all, best.expect("at least one setting tried")))
}

/// Every ε × threshold point of `grid` (all classes at one threshold) and
/// the settings [`choose`] makes of them, kept only if they beat `base`'s
/// ε and thresholds (which score `base_summary`).
fn by_grouping(
    model: &Model,
    val: &ValSet,
    grid: &Grid,
    segs: &mut [Segmented],
    base: Settings,
    base_summary: &Summary,
    tick: &mut impl FnMut(),
) -> Result<(Vec<Point>, Settings)> {
    let mut points = Vec::new();
    for &t in &grid.thresh {
        for &eps in &grid.eps {
            let s = Settings {
                eps,
                thresh: vec![t; base.thresh.len()],
                ..base.clone()
            };
            points.push((eps, t, score(model, val, segs, &s)?));
            tick();
        }
    }
    let names: Vec<&str> = model.info.classes.iter().map(|c| c.name.as_str()).collect();
    let chosen = choose(&names, &base, grid, &points);
    let beats = better(&score(model, val, segs, &chosen)?, base_summary);
    tick();
    Ok((points, if beats { chosen } else { base }))
}

/// The scores of each of `tries` (settings that act after the network:
/// a rescoring of `segs` each), and the best of them (a tie goes to
/// `own`, the try with the model's own value).
fn by_scoring(
    model: &Model,
    val: &ValSet,
    segs: &mut [Segmented],
    tries: &[Settings],
    own: &Settings,
    tick: &mut impl FnMut(),
) -> Result<(Vec<Scored>, Scored)> {
    let mut all = Vec::new();
    let mut best: Option<Scored> = None;
    for s in tries {
        let summary = score(model, val, segs, s)?;
        tick();
        all.push((s.clone(), summary.clone()));
        if wins(&summary, best.as_ref().map(|b| &b.1), s == own) {
            best = Some((s.clone(), summary));
        }
    }
    Ok((all, best.expect("at least one setting tried")))
}

/// The value of one setting (`get`) and the scores of each of `scored`.
fn tried<T>(scored: Vec<Scored>, get: impl Fn(&Settings) -> T) -> Vec<(T, Summary)> {
    scored.into_iter().map(|(s, m)| (get(&s), m)).collect()
}

/// `base` with one setting (`set`) at each of `values`.
fn each<T: Copy>(values: &[T], base: &Settings, set: impl Fn(&mut Settings, T)) -> Vec<Settings> {
    values
        .iter()
        .map(|&v| {
            let mut s = base.clone();
            set(&mut s, v);
            s
        })
        .collect()
}

/// `values` with the model's `own` value added if they lack it.
fn with_own<T: PartialEq + Copy>(values: &[T], own: T) -> Vec<T> {
    let mut v = values.to_vec();
    if !v.contains(&own) {
        v.push(own);
    }
    v
}

/// Whether a setting scoring `s` takes the place of the best so far: it
/// scores better, or as well and is the model's `own` (ties otherwise go
/// to the first tried).
fn wins(s: &Summary, best: Option<&Summary>, own: bool) -> bool {
    best.is_none_or(|b| better(s, b) || (own && !better(b, s)))
}

/// Per ε, each class's best threshold; then the ε whose classes do best
/// on average. A class the validation set lacks keeps its threshold; the
/// NMS and the power stay `before`'s.
fn choose(names: &[&str], before: &Settings, grid: &Grid, points: &[Point]) -> Settings {
    let mut best: Option<(f64, Settings)> = None;
    for &eps in &grid.eps {
        let at_eps: Vec<&Point> = points.iter().filter(|p| p.0 == eps).collect();
        let mut thresh = before.thresh.clone();
        let mut sum = 0.0;
        let mut n = 0;
        for (c, &name) in names.iter().enumerate() {
            let ap = |p: &Point| p.2.per_class.get(name).map_or(-1.0, merit);
            // The first best in grid order: ties go to the lower threshold.
            let top = at_eps
                .iter()
                .copied()
                .reduce(|b, p| if ap(p) > ap(b) { p } else { b });
            if let Some(p) = top.filter(|p| ap(p) >= 0.0) {
                thresh[c] = p.1;
                sum += ap(p);
                n += 1;
            }
        }
        let mean = if n > 0 { sum / n as f64 } else { -1.0 };
        if best.as_ref().is_none_or(|b| mean > b.0) {
            let s = Settings {
                eps,
                thresh,
                ..before.clone()
            };
            best = Some((mean, s));
        }
    }
    best.map_or_else(|| before.clone(), |b| b.1)
}

/// Rescores and regroups every image's parts under `s` (all but its NMS,
/// which `segs` were detected with) and scores the instances.
fn score(model: &Model, val: &ValSet, segs: &mut [Segmented], s: &Settings) -> Result<Summary> {
    let max_vs = model.info.config.max_vs();
    let params = partseg_core::aggregate::Params {
        eps: s.eps,
        score_weight: s.score_weight,
        ..model.info.aggregate_params()
    };
    let all: Vec<ResultEntry> = segs
        .par_iter_mut()
        .zip(&val.gt.images)
        .flat_map_iter(|(seg, im)| {
            for (part, d) in seg.parts.iter_mut().zip(&seg.detections) {
                part.score = part_score(d.class_prob, d.mask_quality, s.power);
                part.v = d
                    .siblings
                    .decode(s.thresh[d.class], max_vs)
                    .into_iter()
                    .map(|v| (v[0], v[1]))
                    .collect();
            }
            let found = instances(&seg.parts, &seg.detections, &params, s.exclusive);
            results(&found, im.id, &im.file_name)
        })
        .collect();
    evaluate(&val.gt, &all, MAX_DETS)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Scores with the given AP50 per class (AP75 and mIoU left at 0).
    fn summary(per_class: &[(&str, f64)]) -> Summary {
        let m = |ap50| ClassMetrics {
            ap50,
            ap75: 0.0,
            ap: 0.0,
            miou: 0.0,
        };
        let mean = per_class.iter().map(|c| c.1).sum::<f64>() / per_class.len() as f64;
        Summary {
            average: m(mean),
            per_class: per_class
                .iter()
                .map(|&(n, a)| (n.to_string(), m(a)))
                .collect(),
        }
    }

    #[test]
    fn each_class_takes_its_best_threshold_at_the_best_eps() {
        let grid = Grid {
            eps: vec![20.0, 30.0],
            thresh: vec![0.1, 0.3],
            ..Grid::default()
        };
        // At ε 20 the screw prefers 0.1 and the wrench 0.3 (mean 0.6); at
        // ε 30 both are worse. The nut has no ground truth.
        let points = vec![
            (20.0, 0.1, summary(&[("screw", 0.7), ("wrench", 0.3)])),
            (30.0, 0.1, summary(&[("screw", 0.6), ("wrench", 0.2)])),
            (20.0, 0.3, summary(&[("screw", 0.4), ("wrench", 0.5)])),
            (30.0, 0.3, summary(&[("screw", 0.3), ("wrench", 0.45)])),
        ];
        let before = Settings {
            flip: false,
            refine: 0,
            nms: 0.5,
            margin: 0.0,
            mask_thresh: 0.4,
            eps: 25.0,
            thresh: vec![0.2, 0.2, 0.25],
            power: 1.0,
            score_weight: 2.0,
            exclusive: false,
        };
        let got = choose(&["screw", "wrench", "nut"], &before, &grid, &points);
        assert_eq!(
            got,
            Settings {
                flip: false,
                refine: 0,
                nms: 0.5,
                margin: 0.0,
                mask_thresh: 0.4,
                eps: 20.0,
                thresh: vec![0.1, 0.3, 0.25],
                power: 1.0,
                score_weight: 2.0,
                exclusive: false,
            }
        );
        // A tie goes to the lower threshold and the smaller ε.
        let flat: Vec<_> = points
            .iter()
            .map(|p| (p.0, p.1, summary(&[("screw", 0.5), ("wrench", 0.5)])))
            .collect();
        let got = choose(&["screw", "wrench", "nut"], &before, &grid, &flat);
        assert_eq!((got.eps, &got.thresh[..2]), (20.0, &[0.1, 0.1][..]));
    }

    /// A later value must score better to win; the model's own value wins
    /// a tie, so that `tune` changes nothing it cannot improve.
    #[test]
    fn ties_go_to_the_models_own_value_then_to_the_first() {
        let (low, high) = (summary(&[("screw", 0.5)]), summary(&[("screw", 0.6)]));
        assert!(wins(&low, None, false));
        assert!(wins(&high, Some(&low), false));
        assert!(!wins(&low, Some(&high), true), "worse, even if its own");
        assert!(!wins(&low, Some(&low), false), "a tie keeps the first");
        assert!(wins(&low, Some(&low), true), "a tie goes to the model's");
        assert_eq!(with_own(&[0.3, 0.4], 0.4), vec![0.3, 0.4]);
        assert_eq!(with_own(&[0.3, 0.4], 0.65), vec![0.3, 0.4, 0.65]);
    }
}
