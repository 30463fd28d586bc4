//! Scene invariants of the copy-paste generator: exact, consistent masks,
//! low-solidity catalog objects, determinism whatever the thread count, and a
//! dataset that loads.

use partseg_core::coco::{DatasetDir, Segmentation};
use partseg_core::rle::json_to_mask;
use partseg_core::synth::{self, catalog, Generator, Scene, SynthConfig};

fn generator(mixed: bool, per_scene: (u32, u32), seed: u64) -> Generator {
    let cfg = SynthConfig {
        per_scene,
        seed,
        mixed,
        ..SynthConfig::default()
    };
    let classes = synth::catalog_classes(&["all".to_string()]).unwrap();
    Generator::new(cfg, classes, Vec::new()).unwrap()
}

/// How many visible masks hold each pixel, and whether any amodal mask does.
fn coverage(scene: &Scene) -> (Vec<u32>, Vec<bool>) {
    let (w, h) = scene.image.dimensions();
    let mut visible = vec![0u32; (w * h) as usize];
    let mut object = vec![false; (w * h) as usize];
    for inst in &scene.instances {
        for (x, y) in inst.visible.pixels() {
            visible[(y * w + x) as usize] += 1;
        }
        for (x, y) in inst.amodal.pixels() {
            object[(y * w + x) as usize] = true;
        }
    }
    (visible, object)
}

#[test]
fn visible_masks_partition_the_object_pixels() {
    let g = generator(true, (60, 90), 7);
    for index in 0..3 {
        let scene = g.scene(index);
        assert!(scene.instances.len() >= 60);
        for (k, inst) in scene.instances.iter().enumerate() {
            assert!(
                !inst.amodal.is_empty(),
                "instance {k} has an empty amodal mask"
            );
            assert_eq!(
                inst.visible.and_not(&inst.amodal).area(),
                0,
                "visible ⊄ amodal for instance {k}"
            );
        }
        let (visible, object) = coverage(&scene);
        for (i, (&n, &o)) in visible.iter().zip(&object).enumerate() {
            // Pairwise disjoint, and every object pixel is in exactly one.
            assert_eq!(n, o as u32, "pixel {i}: in {n} visible masks, object: {o}");
        }
        // The topmost object is whole; crowding hides some others a lot.
        let last = scene.instances.last().unwrap();
        assert_eq!(last.visible, last.amodal);
        assert!(scene.instances.iter().any(|i| i.visible_fraction() < 0.5));
    }
}

#[test]
fn the_six_paper_objects_are_low_solidity_and_the_compact_ones_are_not() {
    for e in catalog::CATALOG {
        let (nominal, lo, hi) = synth::catalog_solidity(e, 30);
        assert!(lo <= nominal && nominal <= hi);
        match e.name {
            // A square scores 1/2 (its 45° box), a disc π/4: compact is above 1/2.
            "nut" | "bushing" => assert!(lo > 0.5, "{}: {lo}", e.name),
            _ => assert!(hi < 0.5, "{}: up to {hi}", e.name),
        }
    }
}

#[test]
fn objects_are_realistically_sized() {
    // At 640×480 the thin parts are 60–200 px long.
    let g = generator(false, (12, 12), 11);
    for index in 0..24u64 {
        let scene = g.scene(index);
        let name = g.classes()[scene.instances[0].class].name.clone();
        for inst in &scene.instances {
            let b = partseg_core::rbox::RBox::min_area_of_mask(&inst.amodal).unwrap();
            let long = b.w.max(b.h);
            let range = if name == "nut" || name == "bushing" {
                35.0..80.0
            } else {
                60.0..200.0
            };
            assert!(range.contains(&long), "{name}: {long:.0} px long");
        }
    }
}

#[test]
fn same_seed_same_scene_whatever_the_thread_count() {
    let g = generator(true, (40, 40), 5);
    let run = |threads: usize| -> Vec<(Vec<u8>, Vec<u64>)> {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                use rayon::prelude::*;
                (0..4u64)
                    .into_par_iter()
                    .map(|i| {
                        let s = g.scene(i);
                        let areas = s.instances.iter().map(|m| m.visible.area()).collect();
                        (s.image.into_raw(), areas)
                    })
                    .collect()
            })
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_ne!(one[0].0, one[1].0, "scenes differ from each other");
    let other = generator(true, (40, 40), 6).scene(0);
    assert_ne!(other.image.into_raw(), one[0].0, "seeds differ");
}

#[test]
fn written_dataset_loads_and_decodes_to_the_scene_masks() {
    let dir = tempfile::tempdir().unwrap();
    let g = generator(true, (20, 40), 9);
    let ds = g.write_dataset(3, dir.path(), &|| {}).unwrap();
    let loaded = DatasetDir::load(dir.path()).unwrap();
    assert_eq!(loaded.coco.images.len(), 3);
    assert_eq!(loaded.coco.annotations.len(), ds.annotations.len());
    assert_eq!(loaded.coco.categories.len(), catalog::CATALOG.len());
    assert!(dir.path().join("contact_sheet.png").is_file());
    let scene = g.scene(1);
    let anns: Vec<_> = loaded
        .coco
        .annotations
        .iter()
        .filter(|a| a.image_id == 2)
        .collect();
    assert_eq!(anns.len(), scene.instances.len());
    for (a, inst) in anns.iter().zip(&scene.instances) {
        let Segmentation::Rle(vis) = &a.segmentation else {
            panic!("segmentation is not RLE")
        };
        let Some(Segmentation::Rle(amo)) = &a.amodal_segmentation else {
            panic!("no amodal RLE")
        };
        assert_eq!(json_to_mask(vis).unwrap(), inst.visible);
        assert_eq!(json_to_mask(amo).unwrap(), inst.amodal);
        assert_eq!(a.area, inst.visible.area() as f64);
        let f = a.visible_fraction.unwrap();
        assert_eq!(a.iscrowd, (f < 0.15) as u8);
        // All catalog classes in catalog order: class k is catalog number k + 1.
        assert_eq!(a.category_id, inst.class as u64 + 1);
        let rb = partseg_core::rbox::RBox::from_array(a.rbox.unwrap());
        assert_eq!(
            Some(rb),
            partseg_core::rbox::RBox::min_area_of_mask(&inst.amodal)
        );
    }
    let img = partseg_core::fsio::load_gray(&loaded.image_path(&loaded.coco.images[1])).unwrap();
    assert_eq!(img.as_raw(), scene.image.as_raw());
}

#[test]
fn catalog_objects_keep_their_catalog_number_as_category_id() {
    let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let cfg = SynthConfig {
        per_scene: (3, 3),
        ..SynthConfig::default()
    };
    let g = Generator::new(
        cfg.clone(),
        synth::catalog_classes(&names(&["valve"])).unwrap(),
        Vec::new(),
    )
    .unwrap();
    assert_eq!(g.category_id(0), 5);
    let dir = tempfile::tempdir().unwrap();
    let ds = g.write_dataset(1, dir.path(), &|| {}).unwrap();
    assert_eq!(
        (ds.categories[0].id, ds.categories[0].name.as_str()),
        (5, "valve")
    );
    assert!(ds.annotations.iter().all(|a| a.category_id == 5));
    let g = Generator::new(
        cfg,
        synth::catalog_classes(&names(&["handle", "t-screw"])).unwrap(),
        Vec::new(),
    )
    .unwrap();
    assert_eq!((g.category_id(0), g.category_id(1)), (6, 1));
}
