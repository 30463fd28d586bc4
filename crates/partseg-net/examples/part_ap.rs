//! Part-level mask AP of a model on a decoupled dataset: every ground-truth
//! part with a mask is an instance, every detected part a result — the
//! network's quality before aggregation. `cargo run --release -p
//! partseg-net --example part_ap -- MODEL DATA [agnostic]`; with
//! `agnostic`, classes are ignored (all parts one category).
//!
//! It also prints the correlation errors of the detected parts that match
//! a ground-truth part (mask IoU ≥ 0.5): how far the predicted complete
//! centre φ̂ + u and each sibling's φ + v land from the truth, in pixels,
//! and how often within the aggregation's ε = 20 px (apart, too, for the
//! siblings beyond the part's context square, which its sibling map can
//! only place by a border cell's offset); and the share of each
//! matched part's pixels that its mask frame leaves out (a mask cannot
//! reach past its frame, [`partseg_net::detector::mask_box`]).
//!
//! The parts are those of `partseg segment` (the same pasted masks, and
//! its aggregation's groups): how many pairs of two matched parts of one
//! object it groups (duplicates, two detections of one part, counted
//! apart), why it missed the others (an offset more than ε off, or a link
//! lost under the part cap), and how many of its grouped pairs are of one
//! object.
//!
//! Then how many ground-truth parts some detection covers, by shape (bars,
//! short side under a fifth of the long, against the rest): the share
//! whose best detected mask, and best detected box (rotated IoU with the
//! part's box), reach IoU 0.5 and 0.75. A bar's box IoU falls fast with
//! its angle ([`partseg_net::config::RoiConfig::refine_passes`]).
//!
//! Last, the instance AP of oracle grouping: each matched part joins the
//! ground-truth object it matches, masks united and closed as `aggregate`
//! does, score the mean — what perfect aggregation would make of these
//! parts, to compare with `partseg eval` on `segment`'s output.

use partseg_core::aggregate::{bidirectional_groups, PartPred};
use partseg_core::coco::{Annotation, DatasetDir, Part, ResultEntry, Segmentation};
use partseg_core::eval::evaluate;
use partseg_core::fsio::load_gray;
use partseg_core::mask::Mask;
use partseg_core::rbox::{iou, RBox};
use partseg_core::rle::{json_to_mask, mask_to_json};
use partseg_net::checkpoint;
use partseg_net::detector::nearest_form;
use partseg_net::frame::{paste, to_frame};
use partseg_net::infer::segment;
use std::collections::HashMap;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let model = checkpoint::load(std::path::Path::new(&args[1]), &partseg_net::device())?;
    let ds = DatasetDir::load(&args[2])?;
    let agnostic = args.get(3).is_some_and(|a| a == "agnostic");
    let class_of = |c: u64| if agnostic { 1 } else { c };
    let mut gt = ds.coco.clone();
    if agnostic {
        gt.categories.truncate(1);
        gt.categories[0].id = 1;
    }
    gt.annotations = Vec::new();
    for a in &ds.coco.annotations {
        for p in a.parts.iter().flatten().filter(|p| p.has_mask) {
            gt.annotations.push(Annotation {
                id: gt.annotations.len() as u64 + 1,
                segmentation: Segmentation::Rle(p.segmentation.clone()),
                area: p.area,
                category_id: class_of(a.category_id),
                parts: None,
                amodal_segmentation: None,
                ..a.clone()
            });
        }
    }
    let (mut res, mut oracle) = (Vec::new(), Vec::new());
    let (mut eu, mut ev, mut slots) = (Vec::new(), Vec::new(), [0usize; 3]);
    let mut vlen = Vec::new();
    // v errors of the siblings beyond the context square (`beyond`), whose
    // map can only name a border cell and an offset past it.
    let mut beyond = Vec::new();
    let mut cut = Vec::new();
    let mut links = Links::default();
    let mut cover = Cover::default();
    let params = model.info.aggregate_params();
    for info in &ds.coco.images {
        let parts: Vec<(Mask, &Part, (&Annotation, usize))> = ds
            .coco
            .annotations
            .iter()
            .filter(|a| a.image_id == info.id)
            .flat_map(|a| {
                a.parts
                    .iter()
                    .flatten()
                    .enumerate()
                    .map(move |(k, p)| (k, p, a))
            })
            .filter(|(_, p, _)| p.has_mask)
            .map(|(k, p, a)| Ok((json_to_mask(&p.segmentation)?, p, (a, k))))
            .collect::<anyhow::Result<_>>()?;
        let mut grouped: HashMap<u64, (Mask, Vec<f64>, u64)> = HashMap::new();
        let img = load_gray(&ds.image_path(info))?;
        let (w, h) = (img.width(), img.height());
        let seg = segment(&model, &img, &params, None);
        // The ground-truth object of each kept part that matches one.
        let mut owner = vec![None; seg.parts.len()];
        for (k, (d, q)) in seg.detections.iter().zip(&seg.parts).enumerate() {
            let m = &q.mask;
            let best = parts
                .iter()
                .map(|(g, p, a)| (g.iou(m), (g, p), a))
                .max_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((_, (g_mask, gt), &(obj, part))) = best.filter(|b| b.0 >= 0.5) {
                owner[k] = Some((obj.id, part));
                let ones = vec![1.0; d.side * d.side];
                let inside = paste(&ones, d.side, &d.mask_box, w, h, 0.5);
                let kept = g_mask.intersection_area(&inside) as f64;
                cut.push(1.0 - kept / g_mask.area().max(1) as f64);
                let g = grouped
                    .entry(obj.id)
                    .or_insert_with(|| (Mask::empty(w, h), Vec::new(), obj.category_id));
                g.0 = g.0.or(m);
                g.1.push(d.score);
                let c = q.visible_centre;
                let phi = [c.0 + d.u[0], c.1 + d.u[1]];
                eu.push((phi[0] - gt.centre[0]).hypot(phi[1] - gt.centre[1]));
                for v in &gt.v {
                    vlen.push(v[0].hypot(v[1]));
                    let e =
                        d.v.iter()
                            .map(|q| (q[0] - v[0]).hypot(q[1] - v[1]))
                            .fold(f64::INFINITY, f64::min);
                    let f = to_frame(&d.siblings.ctx, *v);
                    if f[0].abs().max(f[1].abs()) > 0.5 {
                        beyond.push(e);
                    }
                    ev.push(e);
                }
                slots[d.v.len().cmp(&gt.v.len()) as usize + 1] += 1;
            }
            res.push(ResultEntry {
                image_id: info.id,
                category_id: class_of(model.info.classes[d.class].id),
                segmentation: mask_to_json(m),
                score: d.score,
                file_name: None,
            });
        }
        for (g, p, _) in &parts {
            let truth = RBox::from_array(p.rbox);
            let mask = seg.parts.iter().map(|q| g.iou(&q.mask)).fold(0.0, f64::max);
            let best = seg
                .detections
                .iter()
                .map(|d| (iou(&d.rbox, &truth), d.rbox))
                .max_by(|a, b| a.0.total_cmp(&b.0));
            cover.add(&truth, mask, best);
        }
        links.add(
            &owner,
            &seg.parts,
            params.eps,
            &bidirectional_groups(&seg.parts, &params),
        );
        oracle.extend(grouped.into_values().map(|(m, s, c)| (info.id, m, s, c)));
    }
    let s = evaluate(&gt, &res, 300)?;
    print!("{}", s.table());
    let oracle: Vec<ResultEntry> = oracle
        .into_iter()
        .map(|(image_id, m, scores, c)| ResultEntry {
            image_id,
            category_id: class_of(c),
            segmentation: mask_to_json(&m.close(1)),
            score: scores.iter().sum::<f64>() / scores.len() as f64,
            file_name: None,
        })
        .collect();
    let mut objects = ds.coco.clone();
    if agnostic {
        objects.categories = gt.categories.clone();
        objects
            .annotations
            .iter_mut()
            .for_each(|a| a.category_id = 1);
    }
    println!("oracle grouping of these parts:");
    print!("{}", evaluate(&objects, &oracle, 300)?.table());
    let stat = |name: &str, e: &mut Vec<f64>| {
        e.sort_by(f64::total_cmp);
        if let Some(&med) = e.get(e.len() / 2) {
            let within = e.iter().filter(|&&x| x <= 20.0).count() as f64 / e.len() as f64;
            let q = |f: f64| e[((e.len() - 1) as f64 * f) as usize];
            println!(
                "{name}: error p25 {:.1} / median {med:.1} / p75 {:.1} / p90 {:.1} px, {:.0}% within 20 px ({} cases)",
                q(0.25),
                q(0.75),
                q(0.9),
                100.0 * within,
                e.len()
            );
        }
    };
    cut.sort_by(f64::total_cmp);
    println!(
        "ground-truth pixels outside the mask frame: mean {:.3}, p50 {:.3}, p90 {:.3}",
        cut.iter().sum::<f64>() / cut.len().max(1) as f64,
        cut.get(cut.len() / 2).unwrap_or(&0.0),
        cut.get(cut.len() * 9 / 10).unwrap_or(&0.0)
    );
    stat("complete centre (u)", &mut eu);
    stat("sibling centre (v)", &mut ev);
    stat("sibling centre (v) beyond the context square", &mut beyond);
    stat("sibling distance |v| (for scale)", &mut vlen);
    println!(
        "v's vs siblings: fewer {} / equal {} / more {}",
        slots[0], slots[1], slots[2]
    );
    links.print();
    cover.print();
    Ok(())
}

/// Each ground-truth part's best mask IoU and best box IoU with any
/// detection, bars (`[0]`) apart from the rest (`[1]`); and the bars' box
/// IoUs by the tilt of their long side from the image's x axis (0–30°,
/// 30–60°, 60–90°), where image-axes box deltas
/// ([`partseg_net::config::NetConfig::box_deltas`]) measure a shift across
/// a bar by its short side, by both, or by its long side. For the bars
/// whose best box falls under IoU 0.5, what is wrong with it: the angle
/// error, and which of its angle, centre and size, set to the truth's,
/// would lift it to 0.5 (the box head's delta weights,
/// [`partseg_net::config::RoiConfig::box_weights`], price these errors).
#[derive(Default)]
struct Cover {
    best: [Vec<(f64, f64)>; 2],
    bars_by_tilt: [Vec<f64>; 3],
    /// The near-missed bars' angle errors (degrees) and whether each of
    /// [`FIXES`] would lift them to IoU 0.5.
    bar_misses: Vec<(f64, [bool; 6])>,
}

/// Which of a near-missed box's angle, centre and size [`Cover`] sets to
/// the truth's, by the name it prints.
const FIXES: [(&str, [bool; 3]); 6] = [
    ("angle", [true, false, false]),
    ("centre", [false, true, false]),
    ("size", [false, false, true]),
    ("angle and centre", [true, true, false]),
    ("angle and size", [true, false, true]),
    ("centre and size", [false, true, true]),
];

impl Cover {
    fn add(&mut self, truth: &RBox, mask: f64, best: Option<(f64, RBox)>) {
        let rbox = best.map_or(0.0, |b| b.0);
        let bar = truth.w.min(truth.h) < 0.2 * truth.w.max(truth.h);
        self.best[!bar as usize].push((mask, rbox));
        if !bar {
            return;
        }
        let long = truth.angle + if truth.w >= truth.h { 0.0 } else { 90.0 };
        let tilt = 90.0 - (long.rem_euclid(180.0) - 90.0).abs();
        self.bars_by_tilt[((tilt / 30.0) as usize).min(2)].push(rbox);
        if let Some((v, det)) = best.filter(|b| b.0 > 0.0 && b.0 < 0.5) {
            // The detection written in the truth's form: w, h and an
            // angle within 45° of the truth's.
            let d = nearest_form(truth, &det);
            let t = truth;
            let fixed = FIXES.map(|(_, [a, c, s])| {
                let pick = |on: bool, t: f64, d: f64| if on { t } else { d };
                let f = RBox::new(
                    pick(c, t.cx, d.cx),
                    pick(c, t.cy, d.cy),
                    pick(s, t.w, d.w),
                    pick(s, t.h, d.h),
                    pick(a, t.angle, d.angle),
                );
                iou(&f, t) >= 0.5
            });
            debug_assert!((iou(&d, t) - v).abs() < 1e-6);
            self.bar_misses.push(((d.angle - t.angle).abs(), fixed));
        }
    }

    fn print(&self) {
        for (name, best) in ["bars (short side < long / 5)", "other parts"]
            .iter()
            .zip(&self.best)
        {
            let share = |f: fn(&(f64, f64)) -> f64, t: f64| {
                best.iter().filter(|b| f(b) >= t).count() as f64 / best.len().max(1) as f64
            };
            let (mask, rbox) = (|b: &(f64, f64)| b.0, |b: &(f64, f64)| b.1);
            println!(
                "{name}: {} covered by a detected mask at IoU 0.5 / 0.75: {:.3} / {:.3}, by a detected box: {:.3} / {:.3}",
                best.len(),
                share(mask, 0.5),
                share(mask, 0.75),
                share(rbox, 0.5),
                share(rbox, 0.75)
            );
        }
        for (name, ious) in ["0–30°", "30–60°", "60–90°"].iter().zip(&self.bars_by_tilt) {
            let share =
                |t: f64| ious.iter().filter(|&&b| b >= t).count() as f64 / ious.len().max(1) as f64;
            println!(
                "bars tilted {name} from the image's x axis: {} covered by a detected box at IoU 0.5 / 0.75: {:.3} / {:.3}",
                ious.len(),
                share(0.5),
                share(0.75)
            );
        }
        let mut misses = self.bar_misses.clone();
        misses.sort_by(|a, b| a.0.total_cmp(&b.0));
        if let Some(med) = misses.get(misses.len() / 2) {
            let n = misses.len() as f64;
            let lifted: Vec<String> = FIXES
                .iter()
                .enumerate()
                .map(|(k, (name, _))| {
                    let share = misses.iter().filter(|m| m.1[k]).count() as f64 / n;
                    format!("{name} {share:.3}")
                })
                .collect();
            println!(
                "bars whose best box has IoU in (0, 0.5): {}, angle error median {:.1}°, p75 {:.1}°; \
                 lifted to 0.5 by the true {}",
                misses.len(),
                med.0,
                misses[(misses.len() - 1) * 3 / 4].0,
                lifted.join(", ")
            );
        }
    }
}

/// Pairs of matched parts, by whether aggregation grouped them and whether
/// they belong to one ground-truth object: missed links split objects into
/// fragments, wrong ones weld neighbours. Two detections of one part are
/// duplicates, not a pair to group; a missed pair of two parts either had
/// an offset off by more than ε (one way or the other) or lost to another
/// link under the part cap.
#[derive(Default)]
struct Links {
    /// [same object][same group], pairs of two different parts.
    pairs: [[usize; 2]; 2],
    /// Detections of one ground-truth part: how many pairs, how many grouped.
    duplicates: [usize; 2],
    /// Missed pairs whose forward / back offset was off by more than ε, and
    /// those with both within ε.
    missed_by: [usize; 3],
}

impl Links {
    fn add(
        &mut self,
        owner: &[Option<(u64, usize)>],
        parts: &[PartPred],
        eps: f64,
        groups: &[Vec<usize>],
    ) {
        let mut group = vec![0; owner.len()];
        for (g, members) in groups.iter().enumerate() {
            for &k in members {
                group[k] = g;
            }
        }
        // min over i's v's of ‖φ_i + v − φ_j‖.
        let off = |i: usize, j: usize| {
            let (a, b) = (parts[i].centre(), parts[j].centre());
            parts[i]
                .v
                .iter()
                .map(|v| (a.0 + v.0 - b.0).hypot(a.1 + v.1 - b.1))
                .fold(f64::INFINITY, f64::min)
        };
        for i in 0..owner.len() {
            for j in i + 1..owner.len() {
                let (Some(a), Some(b)) = (owner[i], owner[j]) else {
                    continue;
                };
                let together = group[i] == group[j];
                if a == b {
                    self.duplicates[together as usize] += 1;
                    continue;
                }
                self.pairs[(a.0 == b.0) as usize][together as usize] += 1;
                if a.0 == b.0 && !together {
                    let why = if off(i, j) > eps {
                        0
                    } else if off(j, i) > eps {
                        1
                    } else {
                        2
                    };
                    self.missed_by[why] += 1;
                }
            }
        }
    }

    fn print(&self) {
        let [[_, wrong], [missed, right]] = self.pairs;
        let pct = |a: usize, b: usize| 100.0 * a as f64 / (a + b).max(1) as f64;
        println!(
            "grouping of matched parts: {:.0}% of the {} pairs of two parts of one object grouped, \
             {:.0}% of the {} grouped pairs from one object; {} pairs of duplicates, {:.0}% grouped",
            pct(right, missed),
            right + missed,
            pct(right, wrong),
            right + wrong,
            self.duplicates[0] + self.duplicates[1],
            pct(self.duplicates[1], self.duplicates[0]),
        );
        let [fwd, back, cap] = self.missed_by;
        println!(
            "missed pairs: {fwd} with the first part's v off by more than ε, {back} with the second's, \
             {cap} with both within ε (lost to other links under the part cap)"
        );
    }
}
