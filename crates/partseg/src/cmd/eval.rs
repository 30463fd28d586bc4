//! `partseg eval`: COCO mask AP50 / AP75 / AP and mIoU per class against a
//! ground truth, printed like the paper's Table II. See `partseg_core::eval`
//! for the exact semantics.

use anyhow::Context;
use partseg_core::coco::{Dataset, DatasetDir, ResultEntry, ResultResolver};
use partseg_core::eval::evaluate;
use partseg_core::fsio::{read_json, write_json};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Ground truth: a COCO instances file, or a dataset folder holding
    /// `annotations.json` (the images themselves are not read).
    #[arg(long)]
    pub gt: PathBuf,
    /// Predictions: a COCO results file (RLE masks, scores, category ids,
    /// and an `image_id` or a `file_name` per entry).
    #[arg(long)]
    pub pred: PathBuf,
    /// Also write the summary as JSON (keys AP50, AP75, AP, mIoU, per_class).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Detections kept per image and class, by score (COCOeval's maxDets).
    /// Larger than COCO's 100 because a bin holds up to 100 objects.
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u32).range(1..))]
    pub max_dets: u32,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let gt_file = if args.gt.is_dir() {
        args.gt.join(DatasetDir::ANNOTATIONS)
    } else {
        args.gt.clone()
    };
    let gt = Dataset::load(&gt_file)?;
    let results: Vec<ResultEntry> = read_json(&args.pred)?;
    let resolver = ResultResolver::new(&gt);
    let others = results.iter().filter(|r| !resolver.has_category(r)).count();
    if others > 0 {
        eprintln!(
            "note: {others} results of categories not in {} are ignored (as COCOeval does)",
            gt_file.display()
        );
    }
    let summary = evaluate(&gt, &results, args.max_dets as usize)
        .with_context(|| args.pred.display().to_string())?;
    print!("{}", summary.table());
    if let Some(path) = &args.json {
        write_json(path, &summary)?;
    }
    Ok(())
}
