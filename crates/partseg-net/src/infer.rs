//! Segmenting an image with a trained model: detection → part masks pasted
//! into the image (the model's `roi.mask_thresh`) → bidirectional aggregation
//! ([`partseg_core::aggregate::bidirectional`]) → instances, one owner per
//! pixel ([`partseg_core::exclusive`]), with the time spent in each stage.

use crate::checkpoint::Model;
use crate::detector::{detect, normalise, PartDetection};
use crate::frame;
use partseg_core::aggregate::{bidirectional, Instance, Params, PartPred};
use partseg_core::coco::ResultEntry;
use partseg_core::rle::mask_to_json;
use std::time::Instant;

/// Seconds spent per stage.
#[derive(Clone, Copy, Debug, Default)]
pub struct Timings {
    pub network: f64,
    pub paste: f64,
    pub aggregate: f64,
}

/// What [`segment`] finds in one image.
pub struct Segmented {
    pub detections: Vec<PartDetection>,
    /// The detections as aggregation input (pasted masks, COCO category
    /// ids), in the same order.
    pub parts: Vec<PartPred>,
    pub instances: Vec<Instance>,
    pub timings: Timings,
}

impl Segmented {
    /// Indices of the instances, best score first: the order the ID map,
    /// the overlay's colours and `serve`'s answer rank them in.
    pub fn best_first(&self) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.instances.len()).collect();
        order.sort_by(|&a, &b| self.instances[b].score.total_cmp(&self.instances[a].score));
        order
    }
}

/// Runs the whole pipeline on a grayscale image; `params` are usually
/// the model's own ([`crate::checkpoint::ModelInfo::aggregate_params`]);
/// `only`: the class indices the image may hold (see [`detect`]).
pub fn segment(
    model: &Model,
    img: &image::GrayImage,
    params: &Params,
    only: Option<&[usize]>,
) -> Segmented {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let t0 = Instant::now();
    let pixels: Vec<f32> = img.as_raw().iter().map(|&v| normalise(v)).collect();
    let detections = detect(&model.net, &model.info.config, &pixels, w, h, only);
    let t1 = Instant::now();
    let classes = &model.info.classes;
    let mask_thresh = model.info.config.roi.mask_thresh;
    let mut kept = Vec::with_capacity(detections.len());
    let mut parts = Vec::with_capacity(detections.len());
    for d in detections {
        let mask = frame::paste(
            &d.probs,
            d.side,
            &d.mask_box,
            w as u32,
            h as u32,
            mask_thresh,
        );
        // A detection whose mask comes out empty has no centre: dropped.
        let Some(c) = mask.centroid() else { continue };
        parts.push(PartPred {
            mask,
            score: d.score,
            class: classes[d.class].id,
            visible_centre: c,
            u: (d.u[0], d.u[1]),
            v: d.v.iter().map(|v| (v[0], v[1])).collect(),
        });
        kept.push(d);
    }
    let t2 = Instant::now();
    let instances = instances(&parts, &kept, params, model.info.config.roi.exclusive);
    let t3 = Instant::now();
    let timings = Timings {
        network: (t1 - t0).as_secs_f64(),
        paste: (t2 - t1).as_secs_f64(),
        aggregate: (t3 - t2).as_secs_f64(),
    };
    Segmented {
        detections: kept,
        parts,
        instances,
        timings,
    }
}

/// The instances of one image's `parts` (detected as `dets`, in the same
/// order): aggregated, then each pixel given to one instance if
/// `exclusive` ([`crate::config::RoiConfig::exclusive`]).
pub fn instances(
    parts: &[PartPred],
    dets: &[PartDetection],
    params: &Params,
    exclusive: bool,
) -> Vec<Instance> {
    let mut instances = bidirectional(parts, params);
    if exclusive {
        let samplers: Vec<_> = dets
            .iter()
            .map(|d| frame::sampler(&d.probs, d.side, &d.mask_box))
            .collect();
        partseg_core::exclusive::exclusive(&mut instances, |p, x, y| {
            samplers[p](x, y).unwrap_or(0.0)
        });
    }
    instances
}

/// COCO results of one image's instances.
pub fn results(instances: &[Instance], image_id: u64, file_name: &str) -> Vec<ResultEntry> {
    instances
        .iter()
        .filter(|i| !i.mask.is_empty())
        .map(|i| ResultEntry {
            image_id,
            category_id: i.class,
            segmentation: mask_to_json(&i.mask),
            score: i.score,
            file_name: Some(file_name.to_string()),
        })
        .collect()
}
