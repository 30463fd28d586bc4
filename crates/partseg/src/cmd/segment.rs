//! `partseg segment`: runs a trained model on images and writes, into the
//! output folder, `results.json` (COCO results; every entry carries its
//! image's `file_name`), and per image `<stem>.ids.png` (16-bit instance
//! IDs, 0 = background, 1 = best score) and `<stem>.overlay.png`
//! (instances tinted and outlined, part boxes drawn, each instance's pick
//! point a white dot: [`partseg_core::mask::Mask::deepest_point`]). Prints the time of
//! each stage: network, mask pasting, aggregation.

use anyhow::{bail, Context, Result};
use image::{ImageBuffer, Luma, Rgb};
use partseg_core::aggregate::Params;
use partseg_core::bench::print_table;
use partseg_core::coco::save_results;
use partseg_core::draw;
use partseg_core::fsio::{image_files, load_gray, write_png};
use partseg_net::checkpoint::{self, Model, ModelInfo};
use partseg_net::infer::{results, segment, Segmented, Timings};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Model folder written by `partseg train`.
    #[arg(long)]
    pub model: PathBuf,
    /// Images to segment (grayscale or colour; colour is converted), or
    /// folders of them (their PNG, JPEG, BMP and TIFF files).
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub settings: Settings,
}

/// The inference flags of `segment` and `serve`.
#[derive(clap::Args, Debug)]
pub struct Settings {
    /// Keep parts scoring at least this (default: the model's `roi.score_thresh`).
    #[arg(long)]
    pub score: Option<f64>,
    /// ε of the part aggregation, pixels (default: the model's `roi.aggregate_eps`).
    #[arg(long)]
    pub eps: Option<f64>,
    /// Drop parts paired with nothing (the paper's rule) instead of keeping
    /// them as low-scoring instances.
    #[arg(long)]
    pub drop_unpaired: bool,
    /// The objects the images may hold, by name (comma-separated; default:
    /// all of the model's). For a bin of one kind of part: each part takes
    /// the best of these classes instead of being lost to a look-alike.
    #[arg(long, value_delimiter = ',')]
    pub objects: Vec<String>,
    /// Skip the test-time flip of a model that has it (`roi.flip_test`):
    /// the network takes about 0.6 of the time, a little less accurate.
    /// The same as `--flips 1`.
    #[arg(long, conflicts_with = "flips")]
    pub no_flip: bool,
    /// The views of the test-time flip, whatever the model's
    /// (`roi.flip_test` and `roi.flip_test_vertical`); the network takes
    /// about twice as long with 4 as with 2.
    #[arg(long)]
    pub flips: Option<Flips>,
}

/// How many views of an image the network averages at test time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Flips {
    /// The image alone.
    #[value(name = "1")]
    One,
    /// The image and its mirror (across the vertical axis).
    #[value(name = "2")]
    Two,
    /// The image, its two mirrors and its half turn.
    #[value(name = "4")]
    Four,
}

impl Settings {
    /// Checks the flags, sets `--score` and the flips in the model, and gives the
    /// aggregation parameters and the class indices of `--objects`.
    pub fn apply(&self, model: &mut Model) -> Result<(Params, Option<Vec<usize>>)> {
        let mut p = model.info.aggregate_params();
        p.drop_unpaired = self.drop_unpaired;
        if let Some(eps) = self.eps {
            if !(eps.is_finite() && eps > 0.0) {
                bail!("--eps must be a positive number of pixels, not {eps}");
            }
            p.eps = eps;
        }
        if let Some(t) = self.score {
            if !(0.0..=1.0).contains(&t) {
                bail!("--score must lie in [0, 1], not {t}");
            }
            model.info.config.roi.score_thresh = t;
        }
        let flips = if self.no_flip {
            Some(Flips::One)
        } else {
            self.flips
        };
        if let Some(n) = flips {
            let roi = &mut model.info.config.roi;
            roi.flip_test = n != Flips::One;
            roi.flip_test_vertical = n == Flips::Four;
        }
        Ok((p, only(&model.info, &self.objects).context("--objects")?))
    }
}

/// The class indices of the objects named by `--objects`; `None` for all.
pub fn only(info: &ModelInfo, names: &[String]) -> Result<Option<Vec<usize>>> {
    if names.is_empty() {
        return Ok(None);
    }
    let known = || {
        let v: Vec<&str> = info.classes.iter().map(|c| c.name.as_str()).collect();
        v.join(", ")
    };
    names
        .iter()
        .map(|n| match info.classes.iter().position(|c| &c.name == n) {
            Some(i) => Ok(i),
            None => bail!("'{n}' is not an object of this model ({})", known()),
        })
        .collect::<Result<Vec<_>>>()
        .map(Some)
}

/// The images named on the command line, a folder standing for the images
/// in it. Two images of one stem would write the same pictures (and results
/// match ground truth by file name): refused.
fn image_paths(args: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut paths = Vec::new();
    for a in args {
        if a.is_dir() {
            let inside = image_files(a)?;
            if inside.is_empty() {
                bail!("{}: folder holds no images", a.display());
            }
            paths.extend(inside);
        } else {
            paths.push(a.clone());
        }
    }
    let mut seen: HashMap<_, &PathBuf> = HashMap::new();
    for p in &paths {
        let stem = p.file_stem().unwrap_or_default();
        if let Some(first) = seen.insert(stem, p) {
            bail!(
                "{} and {}: two images named {}; their pictures would overwrite each other",
                first.display(),
                p.display(),
                stem.to_string_lossy()
            );
        }
    }
    Ok(paths)
}

pub fn run(args: Args) -> Result<()> {
    let mut model = checkpoint::load(&args.model, &partseg_net::device())?;
    let (params, only) = args.settings.apply(&mut model)?;
    let paths = image_paths(&args.images)?;
    // Read every image first: a bad one fails before anything is written.
    let images = paths
        .iter()
        .map(|p| load_gray(p))
        .collect::<Result<Vec<_>>>()?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("{}: cannot create", args.out.display()))?;
    let mut all = Vec::new();
    let mut times = Vec::new();
    for (k, (path, img)) in paths.iter().zip(&images).enumerate() {
        let seg = segment(&model, img, &params, only.as_deref());
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        all.extend(results(&seg.instances, k as u64 + 1, &name));
        write_pictures(&args.out, path, img, &seg)?;
        println!(
            "{}: {} parts, {} instances",
            path.display(),
            seg.parts.len(),
            seg.instances.len()
        );
        times.push(seg.timings);
    }
    let json = args.out.join("results.json");
    save_results(&json, &all)?;
    println!("wrote {} and the PNGs beside it", json.display());
    print_timings(&times);
    Ok(())
}

/// Median milliseconds per stage over the images.
pub fn print_timings(times: &[Timings]) {
    let med = |f: fn(&Timings) -> f64| {
        let mut v: Vec<f64> = times.iter().map(f).collect();
        v.sort_by(|a, b| a.total_cmp(b));
        v.get(v.len() / 2).copied().unwrap_or(0.0) * 1e3
    };
    let (n, p, a) = (med(|t| t.network), med(|t| t.paste), med(|t| t.aggregate));
    print_table(
        &["ms (median)", "network", "paste", "aggregate", "total"],
        &[vec![
            format!("{} image(s)", times.len()),
            format!("{n:.1}"),
            format!("{p:.1}"),
            format!("{a:.1}"),
            format!("{:.1}", n + p + a),
        ]],
    );
}

/// Writes `<stem>.ids.png` and `<stem>.overlay.png` for one image.
pub fn write_pictures(
    out: &Path,
    path: &Path,
    img: &image::GrayImage,
    seg: &Segmented,
) -> Result<()> {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "image".into());
    let (w, h) = img.dimensions();
    let order = seg.best_first();
    let mut ids: ImageBuffer<Luma<u16>, Vec<u16>> = ImageBuffer::new(w, h);
    for (rank, &i) in order.iter().enumerate() {
        for (x, y) in seg.instances[i].mask.pixels() {
            let p = ids.get_pixel_mut(x, y);
            if p.0[0] == 0 {
                p.0[0] = (rank + 1).min(u16::MAX as usize) as u16;
            }
        }
    }
    write_png(&out.join(format!("{stem}.ids.png")), &ids)?;
    let mut rgb = draw::gray_to_rgb(img);
    for (rank, &i) in order.iter().enumerate() {
        let inst = &seg.instances[i];
        draw::tint(&mut rgb, &inst.mask, draw::palette(rank), 0.45);
        draw::outline(&mut rgb, &inst.mask, draw::palette(rank));
    }
    for d in &seg.detections {
        draw::polygon(&mut rgb, &d.rbox.corners(), Rgb([255, 255, 255]));
    }
    for inst in &seg.instances {
        if let Some(((x, y), _)) = inst.mask.deepest_point() {
            let c = (x as f64 + 0.5, y as f64 + 0.5);
            draw::dot(&mut rgb, c, 3, Rgb([0, 0, 0]));
            draw::dot(&mut rgb, c, 2, Rgb([255, 255, 255]));
        }
    }
    write_png(&out.join(format!("{stem}.overlay.png")), &rgb)
}
