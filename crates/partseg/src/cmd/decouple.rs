//! `partseg decouple`: adds the decoupled parts (paper III-C) to every
//! instance of a dataset, rewriting `annotations.json` atomically, and prints
//! how many parts each class's instances got.

use anyhow::{bail, Context, Result};
use partseg_core::coco::{Annotation, DatasetDir, Part};
use partseg_core::decouple::{decouple, Decomposition, Params};
use partseg_core::draw;
use partseg_core::fsio::{load_gray, write_png};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Dataset folder (images/ and annotations.json); its annotations.json is
    /// rewritten with every instance's parts.
    #[arg(long)]
    pub data: PathBuf,
    /// τ = tau_factor · d_short, the concavity a part may keep.
    #[arg(long, default_value_t = 0.2)]
    pub tau_factor: f64,
    /// Also halve every part longer than this many times its width (its
    /// minimum-area box), until none is: bars that τ never cuts. Off by
    /// default, as in the paper.
    #[arg(long)]
    pub max_elongation: Option<f64>,
    /// Also write one overlay PNG per image here: parts, cuts, centres and v arrows.
    #[arg(long)]
    pub overlay: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<()> {
    if !(args.tau_factor.is_finite() && args.tau_factor > 0.0) {
        bail!(
            "--tau-factor must be a positive number, not {}",
            args.tau_factor
        );
    }
    if let Some(r) = args
        .max_elongation
        .filter(|r| !(r.is_finite() && *r >= 1.0))
    {
        bail!("--max-elongation must be a number of at least 1, not {r}");
    }
    let params = Params {
        tau_factor: args.tau_factor,
        max_elongation: args.max_elongation,
        ..Params::default()
    };
    let mut ds = DatasetDir::load(&args.data)?;
    let sizes: BTreeMap<u64, (u32, u32)> = ds
        .coco
        .images
        .iter()
        .map(|i| (i.id, (i.width, i.height)))
        .collect();
    let start = std::time::Instant::now();
    let results: Vec<(Vec<Part>, Decomposition)> = ds
        .coco
        .annotations
        .par_iter()
        .map(|a| decouple_annotation(a, sizes[&a.image_id], &params))
        .collect::<Result<_>>()
        .with_context(|| ds.annotations_path().display().to_string())?;
    let secs = start.elapsed().as_secs_f64();
    let mut cuts = BTreeMap::new();
    for (a, (parts, dec)) in ds.coco.annotations.iter_mut().zip(results) {
        a.parts = Some(parts);
        cuts.insert(a.id, dec);
    }
    ds.save()?;
    println!(
        "decoupled {} instances in {:.2} s ({:.2} ms each); wrote {}",
        ds.coco.annotations.len(),
        secs,
        1e3 * secs / ds.coco.annotations.len().max(1) as f64,
        ds.annotations_path().display()
    );
    print_histogram(&ds);
    if let Some(dir) = &args.overlay {
        write_overlays(&ds, &cuts, dir)?;
        println!("overlays in {}", dir.display());
    }
    Ok(())
}

/// Decouples the amodal mask where there is one, else the visible mask.
fn decouple_annotation(
    a: &Annotation,
    (w, h): (u32, u32),
    params: &Params,
) -> Result<(Vec<Part>, Decomposition)> {
    let visible = a
        .segmentation
        .to_mask(h, w)
        .with_context(|| format!("annotation {}", a.id))?;
    let complete = match &a.amodal_segmentation {
        Some(s) => s
            .to_mask(h, w)
            .with_context(|| format!("annotation {} amodal", a.id))?,
        None => visible.clone(),
    };
    let (dec, parts) = decouple(&complete, &visible, params);
    Ok((parts, dec))
}

/// Per class: how many instances got each part count, and the modal share.
fn print_histogram(ds: &DatasetDir) {
    let names: BTreeMap<u64, &str> = ds
        .coco
        .categories
        .iter()
        .map(|c| (c.id, c.name.as_str()))
        .collect();
    let mut hist: BTreeMap<&str, BTreeMap<usize, usize>> = BTreeMap::new();
    for a in &ds.coco.annotations {
        let n = a.parts.as_ref().map_or(0, Vec::len);
        let name = names.get(&a.category_id).copied().unwrap_or("?");
        *hist.entry(name).or_default().entry(n).or_default() += 1;
    }
    println!("parts per instance, by class (count: instances), modal share:");
    for (name, h) in &hist {
        let total: usize = h.values().sum();
        let (mode, top) = h
            .iter()
            .max_by_key(|(_, &c)| c)
            .map_or((0, 0), |(&n, &c)| (n, c));
        let cells: Vec<String> = h.iter().map(|(n, c)| format!("{n}: {c}")).collect();
        println!(
            "  {name:<14} {}   mode {mode} in {:.1}%",
            cells.join(", "),
            100.0 * top as f64 / total.max(1) as f64
        );
    }
}

/// One PNG per image: each instance's parts tinted in shades of the
/// instance's colour, part outlines, cut lines (red), complete centres φ
/// (white), visible centres φ̂ (black) and v arrows (instance colour).
fn write_overlays(ds: &DatasetDir, cuts: &BTreeMap<u64, Decomposition>, dir: &Path) -> Result<()> {
    ds.coco.images.par_iter().try_for_each(|img| {
        let mut pic = draw::gray_to_rgb(&load_gray(&ds.image_path(img))?);
        let anns = ds.coco.annotations.iter().filter(|a| a.image_id == img.id);
        for (k, a) in anns.enumerate() {
            draw_instance(&mut pic, a, &cuts[&a.id], k);
        }
        let stem = Path::new(&img.file_name)
            .file_stem()
            .map_or_else(|| img.id.to_string(), |s| s.to_string_lossy().into_owned());
        write_png(&dir.join(format!("{stem}.png")), &pic)
    })
}

fn draw_instance(pic: &mut image::RgbImage, a: &Annotation, dec: &Decomposition, k: usize) {
    let base = draw::palette(k);
    let parts = a.parts.as_deref().unwrap_or_default();
    for (i, (p, whole)) in parts.iter().zip(&dec.parts).enumerate() {
        let shade = 1.0 - 0.35 * (i % 3) as f32;
        let c = image::Rgb(base.0.map(|v| (v as f32 * shade) as u8));
        if let Ok(vis) = partseg_core::rle::json_to_mask(&p.segmentation) {
            draw::tint(pic, &vis, c, 0.55);
        }
        // The complete part's outline, so that hidden parts still show.
        draw::outline(pic, whole, c);
    }
    for &(s, e) in &dec.cuts {
        draw::line(pic, s, e, image::Rgb([255, 0, 0]));
    }
    for p in parts {
        let phi = (p.centre[0], p.centre[1]);
        for v in &p.v {
            draw::arrow(pic, phi, (phi.0 + v[0], phi.1 + v[1]), base);
        }
        draw::dot(
            pic,
            (p.visible_centre[0], p.visible_centre[1]),
            1,
            image::Rgb([0, 0, 0]),
        );
        draw::dot(pic, phi, 2, image::Rgb([255, 255, 255]));
    }
}
