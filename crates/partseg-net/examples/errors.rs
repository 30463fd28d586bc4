//! Where instance masks go wrong: for each ground-truth instance (crowd
//! regions aside) of a `partseg segment` result, its best-IoU detection,
//! bucketed by IoU; for the near misses (0.5 ≤ IoU < 0.75), where the wrong pixels
//! lie — within 2 px of the true boundary, on another object, or on the
//! background; and the misses (IoU < 0.5) by the instance's visible fraction,
//! to tell the heavily occluded ones from the rest; and the false positives
//! at IoU 0.5 (COCO's greedy matching by score) by kind, to tell whether
//! AP50 is lost to misses or to detections ranked above true ones. `cargo run --release -p
//! partseg-net --example errors -- DATA RESULTS.json`.

use partseg_core::coco::{load_results, DatasetDir, ResultResolver, Segmentation};
use partseg_core::mask::Mask;
use partseg_core::rle::json_to_mask;
use std::collections::HashMap;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let ds = DatasetDir::load(&args[1])?;
    let res = load_results(std::path::Path::new(&args[2]))?;
    // Each image's detected masks, found as `eval` finds them.
    let resolver = ResultResolver::new(&ds.coco);
    let mut dets: HashMap<u64, Vec<(f64, Mask)>> = HashMap::new();
    for (i, r) in res.iter().enumerate() {
        let img = resolver
            .image(r)
            .map_err(|e| anyhow::anyhow!("{}: result {i}: {e}", args[2]))?;
        dets.entry(img.id)
            .or_default()
            .push((r.score, json_to_mask(&r.segmentation)?));
    }
    let mut buckets = [0usize; 4];
    // [missing near boundary, missing far, extra near boundary, extra on
    // another object, extra on background], pixels of the near misses.
    let mut px = [0u64; 5];
    let mut gt_px = 0u64;
    // [misses, hits] at IoU 0.5 per band of VISIBLE_BANDS.
    let mut by_visible = [[0usize; 2]; VISIBLE_BANDS.len()];
    let mut fps = FalsePositives::default();
    for info in &ds.coco.images {
        let gts = annotated(&ds, info.id, false);
        let crowd = annotated(&ds, info.id, true)
            .iter()
            .fold(Mask::empty(info.width, info.height), |a, c| a.or(&c.0));
        let dets = dets.get(&info.id).map_or(&[][..], |d| &d[..]);
        // ious[g][d]: true instance g against detection d.
        let ious: Vec<Vec<f64>> = gts
            .iter()
            .map(|g| dets.iter().map(|d| g.0.iou(&d.1)).collect())
            .collect();
        fps.add(dets, &ious, &crowd);
        let all = gts
            .iter()
            .fold(Mask::empty(info.width, info.height), |a, g| a.or(&g.0));
        for ((g, visible), row) in gts.iter().zip(&ious) {
            let best = row
                .iter()
                .zip(dets)
                .map(|(&iou, d)| (iou, &d.1))
                .max_by(|a, b| a.0.total_cmp(&b.0));
            let iou = best.map_or(0.0, |b| b.0);
            buckets[(iou >= 0.25) as usize + (iou >= 0.5) as usize + (iou >= 0.75) as usize] += 1;
            if let Some(v) = visible {
                let band = VISIBLE_BANDS
                    .iter()
                    .filter(|&&b| *v >= b)
                    .count()
                    .saturating_sub(1);
                by_visible[band][(iou >= 0.5) as usize] += 1;
            }
            let Some((_, d)) = best.filter(|_| (0.5..0.75).contains(&iou)) else {
                continue;
            };
            let band = g.dilate(2).and_not(&g.erode(2));
            let missing = g.and_not(d);
            let extra = d.and_not(g);
            let others = all.and_not(g);
            let missing_near = missing.intersection_area(&band);
            px[0] += missing_near;
            px[1] += missing.area() - missing_near;
            let extra_far = extra.and_not(&band);
            let extra_on_others = extra_far.intersection_area(&others);
            px[2] += extra.intersection_area(&band);
            px[3] += extra_on_others;
            px[4] += extra_far.area() - extra_on_others;
            gt_px += g.area();
        }
    }
    let n: usize = buckets.iter().sum();
    println!(
        "best IoU of {n} instances: <0.25 {} / 0.25-0.5 {} / 0.5-0.75 {} / ≥0.75 {}",
        buckets[0], buckets[1], buckets[2], buckets[3]
    );
    let f = |x: u64| x as f64 / gt_px.max(1) as f64;
    println!(
        "near misses, wrong pixels per true pixel: missing {:.3} near the boundary, {:.3} far; \
         extra {:.3} near the boundary, {:.3} on another object, {:.3} on the background",
        f(px[0]),
        f(px[1]),
        f(px[2]),
        f(px[3]),
        f(px[4])
    );
    for (i, [miss, hit]) in by_visible.iter().enumerate() {
        let hi = VISIBLE_BANDS
            .get(i + 1)
            .map_or("1".into(), |b| b.to_string());
        println!(
            "visible {}-{hi}: {miss} of {} without a detection at IoU 0.5",
            VISIBLE_BANDS[i],
            miss + hit
        );
    }
    fps.print();
    Ok(())
}

/// Unmatched detections at IoU 0.5, counted as COCOeval matches: each
/// image's detections by falling score, each taking the free true instance
/// it overlaps most (IoU ≥ 0.5); one lying mostly on a crowd region is
/// ignored.
#[derive(Default)]
struct FalsePositives {
    /// [duplicate of a matched instance, a poor mask (best IoU 0.25–0.5),
    /// on nothing], over all detections and over those that rank above
    /// the image's last true positive.
    all: [usize; 3],
    above_last_hit: [usize; 3],
    hits: usize,
}

impl FalsePositives {
    fn add(&mut self, dets: &[(f64, Mask)], ious: &[Vec<f64>], crowd: &Mask) {
        let mut order: Vec<usize> = (0..dets.len()).collect();
        order.sort_by(|&a, &b| dets[b].0.total_cmp(&dets[a].0));
        let mut taken = vec![false; ious.len()];
        let mut kinds = Vec::new();
        for d in order {
            let free = (0..ious.len())
                .filter(|&g| !taken[g] && ious[g][d] >= 0.5)
                .max_by(|&a, &b| ious[a][d].total_cmp(&ious[b][d]));
            if let Some(g) = free {
                taken[g] = true;
                kinds.push(None);
                continue;
            }
            let mask = &dets[d].1;
            if mask.intersection_area(crowd) * 2 >= mask.area() {
                continue;
            }
            let best = ious.iter().map(|row| row[d]).fold(0.0, f64::max);
            kinds.push(Some(if best >= 0.5 {
                0
            } else if best >= 0.25 {
                1
            } else {
                2
            }));
        }
        let last_hit = kinds.iter().rposition(Option::is_none).unwrap_or(0);
        for (rank, kind) in kinds.iter().enumerate() {
            match kind {
                None => self.hits += 1,
                Some(k) => {
                    self.all[*k] += 1;
                    if rank < last_hit {
                        self.above_last_hit[*k] += 1;
                    }
                }
            }
        }
    }

    fn print(&self) {
        let [dup, poor, none] = self.all;
        let [dup_a, poor_a, none_a] = self.above_last_hit;
        println!(
            "false positives at IoU 0.5 beside {} true: {dup} duplicates, {poor} poor masks \
             (IoU 0.25-0.5), {none} on nothing; ranked above their image's last true one: \
             {dup_a}, {poor_a}, {none_a}",
            self.hits
        );
    }
}

/// The masks of image `image_id`'s annotations that are crowd regions or
/// not, with their visible fractions.
fn annotated(ds: &DatasetDir, image_id: u64, crowd: bool) -> Vec<(Mask, Option<f64>)> {
    ds.coco
        .annotations
        .iter()
        .filter(|a| a.image_id == image_id && (a.iscrowd == 1) == crowd)
        .filter_map(|a| match &a.segmentation {
            Segmentation::Rle(r) => json_to_mask(r).ok().map(|m| (m, a.visible_fraction)),
            _ => None,
        })
        .collect()
}

/// Lower edges of the visible-fraction bands (synth marks instances under
/// 0.15 visible as crowd).
const VISIBLE_BANDS: [f64; 5] = [0.0, 0.3, 0.5, 0.7, 0.9];
