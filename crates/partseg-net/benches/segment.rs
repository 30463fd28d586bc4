//! `segment` latency per 640×480 image with 40 objects (the six catalog
//! objects mixed), split into network / paste / aggregate, medians over
//! scenes after a warm-up, with the backbone + RPN forward alone as the
//! same-process baseline, the network without the box head's extra
//! passes (`roi.refine_passes` 0) for their cost, and with the test-time
//! flip (`roi.flip_test`) the other way from the model's, and with all
//! four flips (`roi.flip_test_vertical` too), and aggregation with one
//! owner per pixel (`roi.exclusive`) the other way from the model's. Run: `cargo bench -p
//! partseg-net --bench segment [-- MODEL]` (default: the shipped
//! `models/default`).

use partseg_core::bench::{median_secs, print_table};
use partseg_core::synth::catalog::PAPER_OBJECTS;
use partseg_core::synth::{catalog_classes, Generator, SynthConfig};
use partseg_net::checkpoint;
use partseg_net::detector::normalise;
use std::path::PathBuf;

const SCENES: u64 = 8;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> anyhow::Result<()> {
    partseg_net::keep_freed_memory();
    let model_dir = std::env::args()
        .skip(1)
        .find(|a| !a.starts_with("--"))
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/default"));
    let device = partseg_net::device();
    let model = checkpoint::load(&model_dir, &device)?;
    let names: Vec<String> = PAPER_OBJECTS.iter().map(|s| s.to_string()).collect();
    let generator = Generator::new(
        SynthConfig {
            per_scene: (40, 40),
            mixed: true,
            seed: 4242,
            ..SynthConfig::default()
        },
        catalog_classes(&names)?,
        Vec::new(),
    )?;
    let params = model.info.aggregate_params();
    let mut unrefined = model.clone();
    unrefined.info.config.roi.refine_passes = 0;
    let mut flipped = model.clone();
    let flip = !model.info.config.roi.flip_test;
    flipped.info.config.roi.flip_test = flip;
    let mut four = model.clone();
    four.info.config.roi.flip_test = true;
    four.info.config.roi.flip_test_vertical = true;
    let (mut net, mut paste, mut agg, mut total, mut base) =
        (vec![], vec![], vec![], vec![], vec![]);
    let (mut net0, mut net_flip, mut net_four) = (vec![], vec![], vec![]);
    let exclusive = !model.info.config.roi.exclusive;
    let mut agg_other = vec![];
    let (mut parts, mut instances) = (0, 0);
    for i in 0..SCENES {
        let img = generator.scene(i).image;
        // Warm-up: the first pass allocates the network's buffers.
        partseg_net::infer::segment(&model, &img, &params, None);
        let s = partseg_net::infer::segment(&model, &img, &params, None);
        let t = s.timings;
        let s0 = partseg_net::infer::segment(&unrefined, &img, &params, None);
        net0.push(s0.timings.network);
        let sf = partseg_net::infer::segment(&flipped, &img, &params, None);
        net_flip.push(sf.timings.network);
        let s4 = partseg_net::infer::segment(&four, &img, &params, None);
        net_four.push(s4.timings.network);
        net.push(t.network);
        paste.push(t.paste);
        agg.push(t.aggregate);
        agg_other.push(median_secs(3, || {
            let found = partseg_net::infer::instances(&s.parts, &s.detections, &params, exclusive);
            std::hint::black_box(found);
        }));
        total.push(t.network + t.paste + t.aggregate);
        parts += s.parts.len();
        instances += s.instances.len();
        let px: Vec<f32> = img.as_raw().iter().map(|&v| normalise(v)).collect();
        base.push(median_secs(3, || {
            let x = burn::tensor::Tensor::<4>::from_data(
                burn::tensor::TensorData::new(px.clone(), [1, 1, 480, 640]),
                &device,
            );
            let r = model.net.rpn.forward(&model.net.backbone.forward(x));
            std::hint::black_box(r[0].0.clone().into_data());
        }));
    }
    let b = median(base);
    let row = |name: &str, v: Vec<f64>| {
        let m = median(v);
        vec![
            name.to_string(),
            format!("{:.1}", 1e3 * m),
            format!("{:.2}", m / b),
        ]
    };
    println!(
        "segment, 640x480, 40 objects, {SCENES} scenes ({:.0} parts, {:.0} instances a scene), model {}",
        parts as f64 / SCENES as f64,
        instances as f64 / SCENES as f64,
        model_dir.display()
    );
    print_table(
        &["stage", "median ms", "x backbone+RPN"],
        &[
            row("backbone+RPN (baseline)", vec![b]),
            row("network", net),
            row("network, refine_passes 0", net0),
            row(&format!("network, flip_test {flip}"), net_flip),
            row("network, 4 flips", net_four),
            row("paste", paste),
            row("aggregate", agg),
            row(&format!("aggregate, exclusive {exclusive}"), agg_other),
            row("total", total),
        ],
    );
    Ok(())
}
