//! Choosing a model's aggregation settings on a validation set (`partseg
//! tune`): ε ([`crate::config::RoiConfig::aggregate_eps`]) and each class's
//! sibling-map threshold ([`crate::config::RoiConfig::class_sibling_thresh`]).
//!
//! Both act after the network, so the network runs once per image; every
//! setting of the grid then only reads the kept sibling maps again
//! ([`crate::siblings::SiblingMap`]), regroups and scores. A threshold
//! mostly changes the objects of its own class, so each class takes the
//! threshold of its best AP50 with all classes at that threshold, for each
//! ε; the ε with the best mean of those wins; the combination is then
//! scored as a whole, and the caller keeps it only if it beats the
//! model's settings.

use crate::checkpoint::Model;
use crate::infer::{results, segment, Segmented};
use crate::train::ValSet;
use anyhow::Result;
use partseg_core::aggregate::bidirectional;
use partseg_core::coco::ResultEntry;
use partseg_core::eval::{evaluate, Summary};
use rayon::prelude::*;

/// Detections kept per image and class by the scoring, as in validation.
const MAX_DETS: usize = 200;

/// The settings tried.
#[derive(Clone, Debug)]
pub struct Grid {
    pub eps: Vec<f64>,
    pub thresh: Vec<f64>,
}

impl Default for Grid {
    fn default() -> Self {
        Grid {
            eps: vec![15.0, 20.0, 25.0, 30.0, 40.0],
            thresh: vec![0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7],
        }
    }
}

/// Aggregation settings: ε and the sibling threshold of each network class.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    pub eps: f64,
    pub thresh: Vec<f64>,
}

impl Settings {
    /// The settings `model` has.
    pub fn of(model: &Model) -> Settings {
        let roi = &model.info.config.roi;
        Settings {
            eps: roi.aggregate_eps,
            thresh: (0..model.info.classes.len())
                .map(|c| roi.sibling_thresh_of(c))
                .collect(),
        }
    }
}

/// What [`tune`] found.
pub struct Tuned {
    pub before: (Settings, Summary),
    pub after: (Settings, Summary),
    /// Every grid point, all classes at one threshold: (ε, threshold, scores).
    pub grid: Vec<(f64, f64, Summary)>,
}

impl Tuned {
    /// Whether the chosen settings beat the model's own on the validation
    /// set (AP50, then AP75 on a tie).
    pub fn improves(&self) -> bool {
        let (a, b) = (&self.after.1.average, &self.before.1.average);
        (a.ap50, a.ap75) > (b.ap50, b.ap75)
    }
}

/// Runs `model` on `val`'s images once (restricted to the classes `only`,
/// as `segment --objects` does) and searches `grid`; `progress` is told of
/// each image and each grid point as they are done (done, total).
pub fn tune(
    model: &Model,
    val: &ValSet,
    grid: &Grid,
    only: Option<&[usize]>,
    mut progress: impl FnMut(usize, usize),
) -> Result<Tuned> {
    let total = val.images.len() + grid.eps.len() * grid.thresh.len() + 1;
    let params = model.info.aggregate_params();
    let mut segs: Vec<Segmented> = Vec::with_capacity(val.images.len());
    for img in &val.images {
        segs.push(segment(model, img, &params, only));
        progress(segs.len(), total);
    }
    let mut done = segs.len();
    let before = Settings::of(model);
    let before_summary = score(model, val, &mut segs, &before)?;
    let mut points = Vec::new();
    for &t in &grid.thresh {
        for &eps in &grid.eps {
            let s = Settings {
                eps,
                thresh: vec![t; before.thresh.len()],
            };
            points.push((eps, t, score(model, val, &mut segs, &s)?));
            done += 1;
            progress(done, total);
        }
    }
    let names: Vec<&str> = model.info.classes.iter().map(|c| c.name.as_str()).collect();
    let after = choose(&names, &before, grid, &points);
    let after_summary = score(model, val, &mut segs, &after)?;
    progress(total, total);
    Ok(Tuned {
        before: (before, before_summary),
        after: (after, after_summary),
        grid: points,
    })
}

/// Per ε, each class's best threshold; then the ε whose classes do best
/// on average. A class the validation set lacks keeps its threshold.
fn choose(
    names: &[&str],
    before: &Settings,
    grid: &Grid,
    points: &[(f64, f64, Summary)],
) -> Settings {
    let mut best: Option<(f64, Settings)> = None;
    for &eps in &grid.eps {
        let at_eps: Vec<&(f64, f64, Summary)> = points.iter().filter(|p| p.0 == eps).collect();
        let mut thresh = before.thresh.clone();
        let mut sum = 0.0;
        let mut n = 0;
        for (c, &name) in names.iter().enumerate() {
            let ap = |p: &(f64, f64, Summary)| p.2.per_class.get(name).map_or(-1.0, |m| m.ap50);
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
            best = Some((mean, Settings { eps, thresh }));
        }
    }
    best.map_or_else(|| before.clone(), |b| b.1)
}

/// Regroups every image's parts under `s` and scores the instances.
fn score(model: &Model, val: &ValSet, segs: &mut [Segmented], s: &Settings) -> Result<Summary> {
    let max_vs = model.info.config.max_vs();
    let params = partseg_core::aggregate::Params {
        eps: s.eps,
        ..model.info.aggregate_params()
    };
    let all: Vec<ResultEntry> = segs
        .par_iter_mut()
        .zip(&val.gt.images)
        .flat_map_iter(|(seg, im)| {
            for (part, d) in seg.parts.iter_mut().zip(&seg.detections) {
                part.v = d
                    .siblings
                    .decode(s.thresh[d.class], max_vs)
                    .into_iter()
                    .map(|v| (v[0], v[1]))
                    .collect();
            }
            results(&bidirectional(&seg.parts, &params), im.id, &im.file_name)
        })
        .collect();
    evaluate(&val.gt, &all, MAX_DETS)
}

#[cfg(test)]
mod tests {
    use super::*;
    use partseg_core::eval::ClassMetrics;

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
            eps: 25.0,
            thresh: vec![0.2, 0.2, 0.25],
        };
        let got = choose(&["screw", "wrench", "nut"], &before, &grid, &points);
        assert_eq!(
            got,
            Settings {
                eps: 20.0,
                thresh: vec![0.1, 0.3, 0.25]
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
}
