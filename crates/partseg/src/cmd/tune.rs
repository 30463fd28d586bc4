//! `partseg tune`: chooses a model's inference settings — the test-time flip, the box
//! head's extra passes, the RoI NMS IoU, the mask frame's margin, the pasted masks' threshold,
//! ε, each class's sibling-map threshold, the mask-quality power of the scores, the link
//! order's score weight and one owner per pixel — on a validation set, and writes them into
//! its `model.json` when they score better there (see `partseg_net::tune`).

use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use partseg_core::eval::Summary;
use partseg_net::checkpoint;
use partseg_net::train::load_val_set;
use partseg_net::tune::{tune, Grid, Settings};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Model folder written by `partseg train` (its `model.json` is updated).
    #[arg(long)]
    pub model: PathBuf,
    /// Validation dataset folder (scenes the model was not trained on).
    #[arg(long)]
    pub data: PathBuf,
    /// Print what would be chosen without changing the model.
    #[arg(long)]
    pub dry_run: bool,
    /// Score as `segment --objects` would (names, comma-separated): for a
    /// bin of some of the model's objects, segmented with the same flag.
    #[arg(long, value_delimiter = ',')]
    pub objects: Vec<String>,
}

pub fn run(args: Args) -> Result<()> {
    let mut model = checkpoint::load(&args.model, &partseg_net::device())?;
    let only = super::segment::only(&model.info, &args.objects).context("--objects")?;
    let val = load_val_set(&args.data)?;
    if val.images.is_empty() {
        bail!("{}: the dataset has no images", args.data.display());
    }
    for cat in &val.gt.categories {
        let used = val.gt.annotations.iter().any(|a| a.category_id == cat.id);
        if used && !model.info.classes.contains(cat) {
            bail!(
                "{}: category '{}' (id {}) is not a class of the model {}",
                args.data.display(),
                cat.name,
                cat.id,
                args.model.display()
            );
        }
    }
    let grid = Grid::default();
    let bar = ProgressBar::new(1).with_style(
        ProgressStyle::with_template("tune {bar:40} {pos}/{len}  eta {eta}")
            .expect("valid progress template"),
    );
    let tuned = tune(&model, &val, &grid, only.as_deref(), |done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    println!("AP50/AP75 (tune maximises their sum):");
    println!("by test-time flip: {}", row(&tuned.flip));
    println!(
        "at flip {}, by box-head passes: {}",
        tuned.after.0.flip,
        row(&tuned.refine)
    );
    println!(
        "at {} passes, by RoI NMS IoU: {}",
        tuned.after.0.refine,
        row(&tuned.nms)
    );
    println!(
        "at NMS {}, by mask-frame margin: {}",
        tuned.after.0.nms,
        row(&tuned.margin)
    );
    println!(
        "at margin {}, by mask threshold: {}",
        tuned.after.0.margin,
        row(&tuned.mask_thresh)
    );
    println!(
        "at mask threshold {}, at each sibling threshold (every class), by ε:",
        tuned.after.0.mask_thresh
    );
    for &eps in &grid.eps {
        let cells: Vec<String> = tuned
            .grid
            .iter()
            .filter(|p| p.0 == eps)
            .map(|p| cell(format!("{:.2}", p.1), &p.2))
            .collect();
        println!("  ε {eps:>4}  {}", cells.join("  "));
    }
    println!("by mask-quality power: {}", row(&tuned.power));
    println!(
        "at power {}, by the link order's score weight: {}",
        tuned.after.0.power,
        row(&tuned.score_weight)
    );
    println!(
        "at weight {}, by one owner per pixel: {}",
        tuned.after.0.score_weight,
        row(&tuned.exclusive)
    );
    let names: Vec<&str> = model.info.classes.iter().map(|c| c.name.as_str()).collect();
    println!(
        "model's:  {}",
        line(&tuned.before.0, &tuned.before.1, &names)
    );
    println!("chosen:   {}", line(&tuned.after.0, &tuned.after.1, &names));
    if !tuned.improves() {
        println!(
            "the model's settings score as well: {} unchanged",
            args.model.display()
        );
        return Ok(());
    }
    if args.dry_run {
        println!("--dry-run: {} unchanged", args.model.display());
        return Ok(());
    }
    tuned.after.0.apply(&mut model);
    checkpoint::save_info(&args.model, &model.info)?;
    println!("wrote {}", args.model.join("model.json").display());
    Ok(())
}

/// A tried value and its AP50/AP75.
fn cell(value: impl std::fmt::Display, m: &Summary) -> String {
    format!("{value}: {:.3}/{:.3}", m.average.ap50, m.average.ap75)
}

/// Each tried value and its AP50/AP75, on one line.
fn row<T: std::fmt::Display>(points: &[(T, Summary)]) -> String {
    let cells: Vec<String> = points.iter().map(|(value, m)| cell(value, m)).collect();
    cells.join("  ")
}

/// One line of settings and their scores.
fn line(s: &Settings, m: &Summary, names: &[&str]) -> String {
    let t: Vec<String> = names
        .iter()
        .zip(&s.thresh)
        .map(|(n, t)| format!("{n} {t}"))
        .collect();
    format!(
        "AP50 {:.3} AP75 {:.3} mIoU {:.3}  (flip {}, passes {}, NMS {}, margin {}, mask threshold {}, ε {}, sibling thresholds {}, power {}, score weight {}, one owner per pixel {})",
        m.average.ap50,
        m.average.ap75,
        m.average.miou,
        s.flip,
        s.refine,
        s.nms,
        s.margin,
        s.mask_thresh,
        s.eps,
        t.join(", "),
        s.power,
        s.score_weight,
        s.exclusive
    )
}
