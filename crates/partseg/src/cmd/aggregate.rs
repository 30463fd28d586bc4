//! `partseg aggregate`: the oracle test of part grouping. The dataset's
//! ground-truth parts (from `partseg decouple`), optionally with noisy
//! offsets and some parts dropped, are aggregated into instances and written
//! as COCO results that `partseg eval` scores.

use anyhow::{bail, Result};
use partseg_core::aggregate::{
    bidirectional, hungarian, oracle_parts, HungarianParams, Instance, Params,
};
use partseg_core::coco::{save_results, DatasetDir, ResultEntry};
use partseg_core::rle::mask_to_json;
use rayon::prelude::*;
use std::path::PathBuf;

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// The paper's bidirectional ε-matching of the u and v offsets.
    Bidirectional,
    /// The baseline: distance + overlap cost, Hungarian assignment.
    Hungarian,
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Dataset folder whose annotations have parts (run `partseg decouple` first).
    #[arg(long)]
    pub data: PathBuf,
    #[arg(long, value_enum, default_value_t = Method::Bidirectional)]
    pub method: Method,
    /// Standard deviation, in pixels, of Gaussian noise added to every u and v coordinate.
    #[arg(long, default_value_t = 0.0)]
    pub noise: f64,
    /// Fraction of parts left out at random.
    #[arg(long, default_value_t = 0.0)]
    pub drop: f64,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// ε of the bidirectional matching, in pixels.
    #[arg(long, default_value_t = Params::default().eps)]
    pub eps: f64,
    /// Closing radius applied to every instance mask.
    #[arg(long, default_value_t = Params::default().close_radius)]
    pub close_radius: u32,
    /// Drop parts paired with nothing (the paper's rule) instead of keeping
    /// them as low-scoring instances.
    #[arg(long)]
    pub drop_unpaired: bool,
    /// COCO results file to write.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    if !(args.noise.is_finite() && args.noise >= 0.0) {
        bail!("--noise must be ≥ 0 pixels, not {}", args.noise);
    }
    if !(0.0..=1.0).contains(&args.drop) {
        bail!("--drop must be a fraction in [0, 1], not {}", args.drop);
    }
    if !(args.eps.is_finite() && args.eps > 0.0) {
        bail!(
            "--eps must be a positive number of pixels, not {}",
            args.eps
        );
    }
    let ds = DatasetDir::load(&args.data)?;
    if ds.coco.annotations.iter().all(|a| a.parts.is_none()) {
        bail!(
            "{}: no annotation has parts; run `partseg decouple --data {}` first",
            ds.annotations_path().display(),
            args.data.display()
        );
    }
    let start = std::time::Instant::now();
    let per_image: Vec<(usize, Vec<ResultEntry>)> = ds
        .coco
        .images
        .par_iter()
        .map(|img| {
            let anns: Vec<_> = ds
                .coco
                .annotations
                .iter()
                .filter(|a| a.image_id == img.id)
                .collect();
            // One stream per image, so results do not depend on thread scheduling.
            let seed = args.seed ^ img.id.wrapping_mul(0x9E37_79B9_7F4A_7C15);
            let parts = oracle_parts(&anns, args.noise, args.drop, seed)?;
            let inst = group(&parts, &args);
            let entries = inst.iter().map(|i| entry(i, img)).collect();
            Ok((parts.len(), entries))
        })
        .collect::<Result<_>>()?;
    let n_parts: usize = per_image.iter().map(|p| p.0).sum();
    let results: Vec<ResultEntry> = per_image.into_iter().flat_map(|p| p.1).collect();
    save_results(&args.out, &results)?;
    println!(
        "{:?}: {} parts → {} instances ({} in the ground truth) in {:.2} s; wrote {}",
        args.method,
        n_parts,
        results.len(),
        ds.coco.annotations.len(),
        start.elapsed().as_secs_f64(),
        args.out.display()
    );
    // Scored as `partseg eval` does by default (200 detections per image and class).
    let summary = partseg_core::eval::evaluate(&ds.coco, &results, 200)?;
    print!("{}", summary.table());
    Ok(())
}

fn group(parts: &[partseg_core::aggregate::PartPred], args: &Args) -> Vec<Instance> {
    match args.method {
        Method::Bidirectional => bidirectional(
            parts,
            &Params {
                eps: args.eps,
                close_radius: args.close_radius,
                drop_unpaired: args.drop_unpaired,
                ..Params::default()
            },
        ),
        Method::Hungarian => hungarian(
            parts,
            &HungarianParams {
                close_radius: args.close_radius,
                drop_unpaired: args.drop_unpaired,
                ..HungarianParams::default()
            },
        ),
    }
}

fn entry(i: &Instance, img: &partseg_core::coco::ImageInfo) -> ResultEntry {
    ResultEntry {
        image_id: img.id,
        category_id: i.class,
        segmentation: mask_to_json(&i.mask),
        score: i.score,
        file_name: Some(img.file_name.clone()),
    }
}
