//! COCO mask evaluation as in the paper's Table II (section IV-B): AP50, AP75,
//! AP@[.50:.95] and mIoU, per class and averaged over classes.
//!
//! # AP: hotcoco, after judging it
//!
//! The AP figures are pycocotools' `COCOeval` (iouType `segm`) semantics, and
//! they come from the crate [`hotcoco`], a port of `cocoeval.py` to Rust,
//! rather than from a re-implementation here. It was judged before use
//! (December 2026, hotcoco 1.3.1), in a scratch crate and then by this
//! crate's tests:
//! - it takes in-memory data (`COCO::from_dataset`, `load_res_anns`), reads
//!   RLE (compressed and uncompressed) and polygon segmentations, and exposes
//!   the accumulated precision array per IoU threshold, recall threshold and
//!   category, which is all that per-class AP needs;
//! - on the fixtures of `tools/fixtures_eval.py` (crowd regions, a polygon,
//!   duplicates, misses, false positives, a class with detections but no
//!   ground truth, an image with neither, more detections per image than
//!   `maxDets`), every AP, AP50 and AP75, overall and per class, agreed with
//!   pycocotools 2.0.11 to 1e-6 (`tests/eval_fixtures.rs` holds it to 1e-4),
//!   and on the 100-image scene of `tests/eval_speed.rs` (8000 ground truths,
//!   10 000 predictions) to 1e-14, overall and for each of its 6 classes;
//! - it is fast: that whole scene, mIoU included, evaluates in about 0.2 s
//!   on 2 cores, where pycocotools' evaluate + accumulate alone take 0.7 s.
//!
//! One trap found while judging, on pycocotools' side: `COCOeval.evaluate`
//! *sorts* `params.maxDets`, so `[1, 10, 5]` evaluates at 10, and
//! `summarize()` looks for a limit of exactly 100. Here the limit is passed
//! alone (`max_dets = [n]`) to both tools, and figures are read from the
//! precision array, so `--max-dets n` means n.
//!
//! The semantics, for the record: per image and category, detections sorted
//! by score (stable) and cut at `max_dets`; ground truths with crowds last;
//! greedy matching at each IoU threshold .50:.05:.95, crowd regions matchable
//! any number of times with IoU = intersection / detection area, detections
//! matched to a crowd ignored; area range "all"; precision at 101 recall
//! points from the monotone precision envelope; AP of a class = mean over
//! thresholds and recall points, -1 for a class without (non-crowd) ground
//! truth; averages over the classes that have ground truth.
//!
//! # mIoU
//!
//! pycocotools has none, so it is defined here: for each non-crowd ground
//! truth, the IoU of the prediction matched to it one-to-one by the Hungarian
//! method on mask IoU (maximum total IoU) among the predictions of the same
//! image and class (the same top-`max_dets` ones that AP sees), 0 when it gets
//! none. A class's mIoU is the mean over its ground truths; the average, like
//! every column of Table II's "Average", is the mean over classes. Matching
//! within a class keeps the figure honest: a well-shaped mask with the wrong
//! class does not count.

use crate::coco::{Dataset, ResultEntry, ResultResolver, RleCounts, RleJson, Segmentation};
use crate::hungarian;
use crate::mask::Mask;
use crate::rle::Rle;
use anyhow::{anyhow, bail, Context, Result};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};

/// The four figures of one class (or of the average); -1 where undefined
/// (a class without ground truth), as COCO reports it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClassMetrics {
    #[serde(rename = "AP50")]
    pub ap50: f64,
    #[serde(rename = "AP75")]
    pub ap75: f64,
    #[serde(rename = "AP")]
    pub ap: f64,
    #[serde(rename = "mIoU")]
    pub miou: f64,
}

/// Averages over classes with ground truth, and every class by name.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The class average, serialised at the top level (keys AP50, AP75, AP, mIoU).
    #[serde(flatten)]
    pub average: ClassMetrics,
    pub per_class: BTreeMap<String, ClassMetrics>,
}

/// A validated prediction: its image resolved, its mask decoded.
struct Det {
    image_id: u64,
    category_id: u64,
    score: f64,
    segmentation: RleJson,
    mask: Mask,
}

/// Scores `results` against `gt` (which should have passed
/// [`Dataset::validate`]). A result names its image by `file_name` when it
/// has one, else by `image_id`. Results for unknown images or categories,
/// masks of the wrong size, bad RLE and non-finite scores are errors naming
/// the result's index; `max_dets` must be at least 1.
pub fn evaluate(gt: &Dataset, results: &[ResultEntry], max_dets: usize) -> Result<Summary> {
    if max_dets == 0 {
        bail!("max_dets must be at least 1");
    }
    let dets = resolve(gt, results)?;
    let ap = coco_ap(gt, &dets, max_dets)?;
    let miou = mean_ious(gt, &dets, max_dets)?;
    let mut per_class = BTreeMap::new();
    for (name, cat) in class_names(gt) {
        let [ap50, ap75, ap] = ap.get(&cat).copied().unwrap_or([-1.0; 3]);
        let miou = miou.get(&cat).copied().unwrap_or(-1.0);
        per_class.insert(
            name,
            ClassMetrics {
                ap50,
                ap75,
                ap,
                miou,
            },
        );
    }
    let avg = |f: fn(&ClassMetrics) -> f64| {
        let v: Vec<f64> = per_class.values().map(f).filter(|&x| x > -1.0).collect();
        if v.is_empty() {
            -1.0
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    Ok(Summary {
        average: ClassMetrics {
            ap50: avg(|c| c.ap50),
            ap75: avg(|c| c.ap75),
            ap: avg(|c| c.ap),
            miou: avg(|c| c.miou),
        },
        per_class,
    })
}

/// Category names for the report; a name used by two categories gets its id
/// appended so that neither hides the other.
fn class_names(gt: &Dataset) -> Vec<(String, u64)> {
    let mut count: HashMap<&str, usize> = HashMap::new();
    for c in &gt.categories {
        *count.entry(&c.name).or_default() += 1;
    }
    gt.categories
        .iter()
        .map(|c| match count[c.name.as_str()] {
            1 => (c.name.clone(), c.id),
            _ => (format!("{} (id {})", c.name, c.id), c.id),
        })
        .collect()
}

/// Checks every result against the ground truth and decodes its mask;
/// results of categories the ground truth lacks are left out, as COCOeval
/// does ([`ResultResolver::has_category`]).
fn resolve(gt: &Dataset, results: &[ResultEntry]) -> Result<Vec<Det>> {
    let resolver = ResultResolver::new(gt);
    results
        .par_iter()
        .enumerate()
        .filter(|(_, r)| resolver.has_category(r))
        .map(|(i, r)| {
            let img = resolver.image(r).map_err(|e| anyhow!("result {i}: {e}"))?;
            if !r.score.is_finite() {
                bail!("result {i}: score is {}", r.score);
            }
            if r.segmentation.size != [img.height, img.width] {
                bail!(
                    "result {i}: mask size {:?} is not image {}'s [height, width] = [{}, {}]",
                    r.segmentation.size,
                    img.file_name,
                    img.height,
                    img.width
                );
            }
            let rle = Rle::from_json(&r.segmentation).map_err(|e| anyhow!("result {i}: {e}"))?;
            Ok(Det {
                image_id: img.id,
                category_id: r.category_id,
                score: r.score,
                segmentation: r.segmentation.clone(),
                mask: rle.to_mask(),
            })
        })
        .collect()
}

fn hc_rle(j: &RleJson) -> hotcoco::Segmentation {
    match &j.counts {
        RleCounts::Compressed(c) => hotcoco::Segmentation::CompressedRle {
            size: j.size,
            counts: c.clone(),
        },
        // Counts were range-checked by `Rle::from_json` (results) or by
        // `Dataset::validate` (ground truth), so they fit in u32.
        RleCounts::Uncompressed(c) => hotcoco::Segmentation::UncompressedRle {
            size: j.size,
            counts: c.iter().map(|&n| n.min(u32::MAX as u64) as u32).collect(),
        },
    }
}

fn hc_segmentation(s: &Segmentation) -> hotcoco::Segmentation {
    match s {
        Segmentation::Polygons(p) => hotcoco::Segmentation::Polygon(p.clone()),
        Segmentation::Rle(j) => hc_rle(j),
    }
}

/// The ground truth as hotcoco's dataset.
fn hc_dataset(gt: &Dataset) -> hotcoco::Dataset {
    hotcoco::Dataset {
        images: gt
            .images
            .iter()
            .map(|i| hotcoco::Image {
                id: i.id,
                file_name: i.file_name.clone(),
                height: i.height,
                width: i.width,
                ..Default::default()
            })
            .collect(),
        categories: gt
            .categories
            .iter()
            .map(|c| hotcoco::Category {
                id: c.id,
                name: c.name.clone(),
                ..Default::default()
            })
            .collect(),
        annotations: gt
            .annotations
            .iter()
            .map(|a| hotcoco::Annotation {
                id: a.id,
                image_id: a.image_id,
                category_id: a.category_id,
                segmentation: Some(hc_segmentation(&a.segmentation)),
                area: Some(a.area),
                iscrowd: a.iscrowd != 0,
                ..Default::default()
            })
            .collect(),
        ..Default::default()
    }
}

/// `[AP50, AP75, AP]` per category id, from hotcoco's COCOeval.
fn coco_ap(gt: &Dataset, dets: &[Det], max_dets: usize) -> Result<HashMap<u64, [f64; 3]>> {
    let coco_gt = hotcoco::COCO::from_dataset(hc_dataset(gt));
    let anns: Vec<hotcoco::Annotation> = dets
        .iter()
        .map(|d| hotcoco::Annotation {
            image_id: d.image_id,
            category_id: d.category_id,
            segmentation: Some(hc_rle(&d.segmentation)),
            score: Some(d.score),
            ..Default::default()
        })
        .collect();
    let coco_dt = coco_gt
        .load_res_anns(anns)
        .map_err(|e| anyhow!("cannot load the results for COCO evaluation: {e}"))?;
    let mut ev = hotcoco::COCOeval::new(coco_gt, coco_dt, hotcoco::IouType::Segm);
    ev.params.max_dets = vec![max_dets];
    ev.params.area_ranges.retain(|r| r.label == "all");
    ev.evaluate()
        .map_err(|e| anyhow!("COCO evaluation failed: {e}"))?;
    ev.accumulate();
    let acc = ev
        .accumulated()
        .context("COCO evaluation produced no precision table")?;
    let thr = |t: f64| {
        ev.params
            .iou_thr_idx(t)
            .with_context(|| format!("COCO evaluation has no IoU threshold {t}"))
    };
    let (t50, t75) = (thr(0.5)?, thr(0.75)?);
    let s = &acc.shape;
    let mean_over = |ts: &[usize], k: usize| {
        let v: Vec<f64> = ts
            .iter()
            .flat_map(|&t| (0..s.r).map(move |r| acc.precision[acc.precision_idx(t, r, k, 0, 0)]))
            .filter(|&p| p > -1.0)
            .collect();
        if v.is_empty() {
            -1.0
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    let all: Vec<usize> = (0..s.t).collect();
    Ok(acc
        .cat_ids
        .iter()
        .enumerate()
        .map(|(k, &cat)| {
            (
                cat,
                [
                    mean_over(&[t50], k),
                    mean_over(&[t75], k),
                    mean_over(&all, k),
                ],
            )
        })
        .collect())
}

/// mIoU per category id (absent for a category without non-crowd ground truth).
///
/// Images are summed in id order, so the float result does not depend on
/// thread scheduling or hash order.
fn mean_ious(gt: &Dataset, dets: &[Det], max_dets: usize) -> Result<HashMap<u64, f64>> {
    let mut gts_of: BTreeMap<u64, Vec<(u64, Mask)>> = BTreeMap::new();
    let decoded: Vec<(u64, u64, Mask)> = gt
        .annotations
        .par_iter()
        .filter(|a| a.iscrowd == 0)
        .map(|a| {
            let img = gt
                .image(a.image_id)
                .with_context(|| format!("annotation {}: unknown image id {}", a.id, a.image_id))?;
            let m = a
                .segmentation
                .to_mask(img.height, img.width)
                .with_context(|| format!("annotation {}", a.id))?;
            Ok((a.image_id, a.category_id, m))
        })
        .collect::<Result<_>>()?;
    for (img, cat, m) in decoded {
        gts_of.entry(img).or_default().push((cat, m));
    }
    let mut dets_of: HashMap<u64, Vec<&Det>> = HashMap::new();
    for d in dets {
        dets_of.entry(d.image_id).or_default().push(d);
    }
    let images: Vec<(&u64, &Vec<(u64, Mask)>)> = gts_of.iter().collect();
    let per_image: Vec<BTreeMap<u64, (f64, usize)>> = images
        .par_iter()
        .map(|(img, gts)| image_ious(gts, dets_of.get(img).map_or(&[][..], |v| v), max_dets))
        .collect();
    let mut sums: HashMap<u64, (f64, usize)> = HashMap::new();
    for (cat, (s, n)) in per_image.into_iter().flatten() {
        let e = sums.entry(cat).or_insert((0.0, 0));
        e.0 += s;
        e.1 += n;
    }
    Ok(sums
        .into_iter()
        .map(|(c, (s, n))| (c, s / n as f64))
        .collect())
}

/// Per category: (sum of matched IoUs, number of ground truths) in one image.
fn image_ious(gts: &[(u64, Mask)], dets: &[&Det], max_dets: usize) -> BTreeMap<u64, (f64, usize)> {
    let mut out: BTreeMap<u64, (f64, usize)> = BTreeMap::new();
    let mut cats: Vec<u64> = gts.iter().map(|g| g.0).collect();
    cats.sort_unstable();
    cats.dedup();
    for cat in cats {
        let g: Vec<&Mask> = gts.iter().filter(|g| g.0 == cat).map(|g| &g.1).collect();
        let mut d: Vec<&Det> = dets
            .iter()
            .copied()
            .filter(|d| d.category_id == cat)
            .collect();
        // Stable, like COCOeval's mergesort: equal scores keep file order.
        d.sort_by(|a, b| b.score.total_cmp(&a.score));
        d.truncate(max_dets);
        let d: Vec<&Mask> = d.iter().map(|d| &d.mask).collect();
        let ious = iou_matrix(&g, &d);
        let cost: Vec<Vec<f64>> = ious
            .iter()
            .map(|r| r.iter().map(|x| -x).collect())
            .collect();
        let sum: f64 = hungarian::assign(&cost)
            .iter()
            .enumerate()
            .filter_map(|(i, j)| j.map(|j| ious[i][j]))
            .sum();
        let e = out.entry(cat).or_insert((0.0, 0));
        e.0 += sum;
        e.1 += g.len();
    }
    out
}

/// Mask IoUs, rows = ground truths; pairs whose windows do not meet cost nothing.
fn iou_matrix(gts: &[&Mask], dets: &[&Mask]) -> Vec<Vec<f64>> {
    let det_areas: Vec<u64> = dets.iter().map(|d| d.area()).collect();
    gts.iter()
        .map(|g| {
            let ag = g.area();
            dets.iter()
                .zip(&det_areas)
                .map(|(d, &ad)| {
                    if g.window().intersect(&d.window()).is_empty() {
                        return 0.0;
                    }
                    let i = g.intersection_area(d);
                    let u = ag + ad - i;
                    if u == 0 {
                        0.0
                    } else {
                        i as f64 / u as f64
                    }
                })
                .collect()
        })
        .collect()
}

impl Summary {
    /// The summary as a text table in the manner of the paper's Table II:
    /// one row per class and an "Average" row; `-` where a class has no
    /// ground truth.
    pub fn table(&self) -> String {
        let cell = |v: f64| {
            if v > -1.0 {
                format!("{v:>6.3}")
            } else {
                format!("{:>6}", "-")
            }
        };
        let width = self
            .per_class
            .keys()
            .map(|k| k.chars().count())
            .chain([7])
            .max()
            .unwrap_or(7);
        let row = |name: &str, m: &ClassMetrics| {
            format!(
                "{name:<width$}  {} {} {} {}\n",
                cell(m.ap50),
                cell(m.ap75),
                cell(m.ap),
                cell(m.miou)
            )
        };
        let mut s = format!(
            "{:<width$}  {:>6} {:>6} {:>6} {:>6}\n",
            "class", "AP50", "AP75", "AP", "mIoU"
        );
        for (name, m) in &self.per_class {
            s += &row(name, m);
        }
        s += &format!("{}\n", "-".repeat(width + 30));
        s += &row("Average", &self.average);
        s
    }
}
