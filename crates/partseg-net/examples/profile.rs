//! Times the stages of a training step and of detection for a preset on a
//! decoupled dataset: `cargo run --release -p partseg-net --example profile
//! -- DATA [PRESET] [CROP] [KEY=VALUE...]` (settings as `train --set`'s).

use partseg_core::bench::median_secs;
use partseg_core::rbox::RBox;
use partseg_net::anchors::AnchorLattice;
use partseg_net::checkpoint::ModelInfo;
use partseg_net::config::NetConfig;
use partseg_net::data::{augment, load_train_set};
use partseg_net::detector::{detect, normalise, train_loss};
use partseg_net::matcher::match_anchors;
use partseg_net::train::{TrainOptions, Trainer};
use partseg_net::Device;
use rand::SeedableRng;

fn main() -> anyhow::Result<()> {
    partseg_net::keep_freed_memory();
    partseg_net::flush_subnormals_everywhere();
    let args: Vec<String> = std::env::args().collect();
    let set = load_train_set(std::path::Path::new(&args[1]))?;
    let preset = args.get(2).map(String::as_str).unwrap_or("default");
    let mut cfg = NetConfig::preset(preset, set.classes.len(), set.max_parts())?;
    if let Some(c) = args.get(3) {
        cfg.train_size = c.parse()?;
    }
    for kv in args.iter().skip(4) {
        let (key, value) = kv
            .split_once('=')
            .ok_or_else(|| anyhow::anyhow!("{kv}: not KEY=VALUE"))?;
        cfg.set(key, value)?;
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let batch: Vec<_> = (0..2)
        .map(|i| {
            augment(
                &set.scenes[i],
                cfg.train_size,
                &cfg.complete_boxes,
                &mut rng,
            )
        })
        .collect();
    let info = ModelInfo::new(cfg.clone(), set.classes.clone(), set.class_parts.clone());
    let mut tr = Trainer::new(info, TrainOptions::default(), &Device::flex());
    let t_aug = median_secs(3, || {
        augment(
            &set.scenes[0],
            cfg.train_size,
            &cfg.complete_boxes,
            &mut rng,
        );
    });
    let refs: Vec<_> = batch.iter().collect();
    let t_loss = median_secs(3, || {
        train_loss(&tr.net, &cfg, &refs, &mut rng);
    });
    let t_step = median_secs(3, || {
        tr.step(&batch, std::time::Duration::ZERO, &mut rng);
    });
    // Anchor matching of one crop.
    let strides = cfg.strides();
    let s = cfg.train_size;
    let maps: Vec<_> = strides
        .iter()
        .map(|&st| (st, s / st as usize, s / st as usize))
        .collect();
    let lattice = AnchorLattice::new(&cfg.anchors, &maps);
    let gts: Vec<RBox> = batch[0].parts.iter().map(|p| p.rbox).collect();
    let t_match = median_secs(3, || {
        match_anchors(&lattice, &gts, 0.6, 0.3);
    });
    println!(
        "{preset} crop {s}: augment {:.0} ms, loss fwd {:.0} ms, full step {:.0} ms (batch 2), anchor match {:.0} ms/crop ({} anchors, {} parts)",
        t_aug * 1e3,
        t_loss * 1e3,
        t_step * 1e3,
        t_match * 1e3,
        lattice.boxes().len(),
        gts.len()
    );
    let img = &set.scenes[0].image;
    let px: Vec<f32> = img.as_raw().iter().map(|&v| normalise(v)).collect();
    let net = burn::module::Module::valid(&tr.net);
    let t_det = median_secs(3, || {
        detect(
            &net,
            &cfg,
            &px,
            img.width() as usize,
            img.height() as usize,
            None,
        );
    });
    let t_bb = median_secs(3, || {
        let x = burn::tensor::Tensor::<4>::zeros([1, 1, 480, 640], &Device::flex());
        let f = net.backbone.forward(x);
        let r = net.rpn.forward(&f);
        let _ = r[0].0.clone().into_data();
    });
    println!(
        "detect {}x{}: {:.0} ms (backbone+RPN alone {:.0} ms)",
        img.width(),
        img.height(),
        t_det * 1e3,
        t_bb * 1e3
    );
    Ok(())
}
