//! `partseg demo`: makes a fresh synthetic scene of the model's objects
//! (`partseg_core::synth`, a seed of its own), segments it with the model,
//! writes the scene and the overlay, and prints AP50 / AP75 / mIoU
//! against the scene's exact ground truth.

use anyhow::{Context, Result};
use partseg_core::coco::{Dataset, ImageInfo};
use partseg_core::eval::evaluate;
use partseg_core::fsio::write_png;
use partseg_core::synth::{catalog_classes, Generator, SynthConfig};
use partseg_net::checkpoint;
use partseg_net::infer::{results, segment};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Model folder.
    #[arg(long, default_value = "models/default")]
    pub model: PathBuf,
    /// Scene seed (default: from the clock, so every run is a new scene).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Objects in the scene.
    #[arg(long, default_value_t = 40)]
    pub objects: u32,
    /// Output folder for scene.png, scene.overlay.png, scene.ids.png.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    let model = checkpoint::load(&args.model, &partseg_net::device())?;
    let names: Vec<String> = model.info.classes.iter().map(|c| c.name.clone()).collect();
    let classes = catalog_classes(&names).with_context(|| {
        format!(
            "{}: the demo synthesises catalog objects only",
            args.model.display()
        )
    })?;
    let seed = args.seed.unwrap_or_else(|| {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0)
    });
    let cfg = SynthConfig {
        per_scene: (args.objects, args.objects),
        seed,
        mixed: classes.len() > 1,
        ..SynthConfig::default()
    };
    let classes_len = classes.len();
    let gen = Generator::new(cfg, classes, Vec::new())?;
    let scene = gen.scene(0);
    let mut anns = gen.annotations(&scene, 1);
    // Generator class k is model class k (built from its names).
    let model_id: std::collections::HashMap<u64, u64> = (0..classes_len)
        .map(|k| (gen.category_id(k), model.info.classes[k].id))
        .collect();
    for (k, a) in anns.iter_mut().enumerate() {
        a.id = k as u64 + 1;
        a.category_id = model_id[&a.category_id];
    }
    let (w, h) = scene.image.dimensions();
    let gt = Dataset {
        images: vec![ImageInfo {
            id: 1,
            file_name: "scene.png".into(),
            width: w,
            height: h,
        }],
        annotations: anns,
        categories: model.info.classes.clone(),
    };
    let seg = segment(&model, &scene.image, &model.info.aggregate_params(), None);
    let res = results(&seg.instances, 1, "scene.png");
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("{}: cannot create", args.out.display()))?;
    let scene_path = args.out.join("scene.png");
    write_png(&scene_path, &scene.image)?;
    super::segment::write_pictures(&args.out, &scene_path, &scene.image, &seg)?;
    let s = evaluate(&gt, &res, 200)?;
    println!(
        "scene seed {seed}: {} objects of {}; found {} parts → {} instances",
        args.objects,
        names.join(", "),
        seg.parts.len(),
        seg.instances.len()
    );
    print!("{}", s.table());
    println!(
        "AP50 {:.3}  AP75 {:.3}  mIoU {:.3}",
        s.average.ap50, s.average.ap75, s.average.miou
    );
    super::segment::print_timings(&[seg.timings]);
    println!("overlay: {}", args.out.join("scene.overlay.png").display());
    Ok(())
}
