//! Detection restricted to the objects a bin holds (`segment --objects`),
//! with the shipped six-object model on a fresh scene of L-connectors:
//! naming every class changes nothing, naming one gives parts of that
//! class only, and more of them than the unrestricted run calls that class
//! (the net takes some L-connector parts for look-alikes).

use partseg_core::synth::{catalog_classes, Generator, SynthConfig};
use partseg_net::checkpoint;
use partseg_net::detector::{detect, normalise, PartDetection};
use std::path::Path;

fn key(d: &PartDetection) -> (usize, [f64; 5], f64) {
    (d.class, d.rbox.to_array(), d.score)
}

#[test]
fn restricting_the_classes_keeps_parts_of_those_classes() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/default");
    let model = checkpoint::load(&dir, &partseg_net::device()).unwrap();
    let cfg = SynthConfig {
        per_scene: (30, 30),
        seed: 5,
        ..SynthConfig::default()
    };
    let classes = catalog_classes(&["l-connector".to_string()]).unwrap();
    let scene = Generator::new(cfg, classes, Vec::new()).unwrap().scene(0);
    let (w, h) = (scene.image.width() as usize, scene.image.height() as usize);
    let px: Vec<f32> = scene.image.as_raw().iter().map(|&v| normalise(v)).collect();
    let k = model
        .info
        .classes
        .iter()
        .position(|c| c.name == "l-connector")
        .unwrap();
    let run = |only: Option<&[usize]>| detect(&model.net, &model.info.config, &px, w, h, only);

    let free = run(None);
    let all: Vec<usize> = (0..model.info.classes.len()).collect();
    let every = run(Some(&all));
    assert_eq!(
        free.iter().map(key).collect::<Vec<_>>(),
        every.iter().map(key).collect::<Vec<_>>()
    );

    let only = run(Some(&[k]));
    assert!(only.iter().all(|d| d.class == k));
    let free_k = free.iter().filter(|d| d.class == k).count();
    eprintln!(
        "{} detections, {free_k} of them L-connector parts; restricted: {}",
        free.len(),
        only.len()
    );
    assert!(free_k < free.len(), "the scene should show the confusion");
    assert!(only.len() > free_k, "{} vs {free_k}", only.len());
}
