//! Decoupling time per instance on 640×480 synth scenes of the six paper
//! objects (40 objects a scene, amodal mask split, targets against the
//! visible mask). Run: `cargo bench -p partseg-core --bench decouple`.

use partseg_core::bench::{median_secs, print_table};
use partseg_core::decouple::{decouple, Params};
use partseg_core::synth::catalog::PAPER_OBJECTS;
use partseg_core::synth::{catalog_classes, Generator, SynthConfig};

fn main() -> anyhow::Result<()> {
    let params = Params::default();
    let cfg = SynthConfig {
        per_scene: (40, 40),
        seed: 7,
        ..SynthConfig::default()
    };
    let mut rows = Vec::new();
    let mut all = Vec::new();
    for name in PAPER_OBJECTS {
        let generator = Generator::new(
            cfg.clone(),
            catalog_classes(&[name.to_string()])?,
            Vec::new(),
        )?;
        let scene = generator.scene(0);
        let mut per: Vec<f64> = scene
            .instances
            .iter()
            .map(|i| {
                median_secs(5, || {
                    std::hint::black_box(decouple(&i.amodal, &i.visible, &params));
                })
            })
            .collect();
        per.sort_by(|a, b| a.total_cmp(b));
        let area: u64 = scene.instances.iter().map(|i| i.amodal.area()).sum::<u64>()
            / scene.instances.len() as u64;
        rows.push(vec![
            name.to_string(),
            scene.instances.len().to_string(),
            area.to_string(),
            format!("{:.3}", 1e3 * per[per.len() / 2]),
            format!("{:.3}", 1e3 * per[per.len() * 9 / 10]),
        ]);
        all.extend(per);
    }
    all.sort_by(|a, b| a.total_cmp(b));
    println!("decouple (split + part targets) per instance, one thread, 640x480 synth scenes");
    print_table(
        &["object", "instances", "mean area px", "median ms", "p90 ms"],
        &rows,
    );
    println!(
        "median over all {} instances: {:.3} ms",
        all.len(),
        1e3 * all[all.len() / 2]
    );
    Ok(())
}
