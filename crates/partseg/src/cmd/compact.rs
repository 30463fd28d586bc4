//! `partseg compact`: a copy of a model with 16-bit weights, half the
//! file, for a model to ship or to copy to a robot cell; `segment`,
//! `tune` and `demo` read it as they read any model.

use anyhow::{bail, Result};
use partseg_net::checkpoint::{self, Precision};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Model folder written by `partseg train`.
    #[arg(long)]
    pub model: PathBuf,
    /// Folder for the copy; not the model's own, whose 32-bit weights
    /// `train --resume` continues from.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    let model = checkpoint::load(&args.model, &partseg_net::device())?;
    let canon = |p: &Path| std::fs::canonicalize(p).ok();
    if canon(&args.out).is_some() && canon(&args.out) == canon(&args.model) {
        bail!(
            "{}: the copy needs a folder of its own (this is the model's)",
            args.out.display()
        );
    }
    checkpoint::save_weights(&args.out, &model.net, Precision::Half)?;
    checkpoint::save_info(&args.out, &model.info)?;
    let size = |d: &Path| std::fs::metadata(d.join("weights.safetensors")).map(|m| m.len());
    println!(
        "wrote {} (16-bit weights: {} bytes, from {})",
        args.out.display(),
        size(&args.out)?,
        size(&args.model)?
    );
    Ok(())
}
