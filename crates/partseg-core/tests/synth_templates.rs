//! User templates and backgrounds: PNG cut-outs and labelme polygons become
//! pasteable classes, and bad input is a one-line error naming the culprit.

use image::{GrayImage, Luma, LumaA, RgbaImage};
use partseg_core::synth::{self, Generator, SynthConfig};
use std::path::Path;

/// A 40×16 bar with a 1-px soft edge, on transparency.
fn bar_png(path: &Path) {
    let img = image::ImageBuffer::<LumaA<u8>, Vec<u8>>::from_fn(48, 24, |x, y| {
        let inside = (4..44).contains(&x) && (4..20).contains(&y);
        LumaA([180, if inside { 255 } else { 0 }])
    });
    img.save(path).unwrap();
}

fn err_of<T>(r: anyhow::Result<T>) -> String {
    match r {
        Ok(_) => panic!("expected an error"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn png_templates_paste_with_consistent_masks() {
    let dir = tempfile::tempdir().unwrap();
    let cls = dir.path().join("bar");
    std::fs::create_dir(&cls).unwrap();
    bar_png(&cls.join("a.png"));
    let classes = synth::template_classes(dir.path()).unwrap();
    assert_eq!(classes.len(), 1);
    assert_eq!(classes[0].name, "bar");
    let cfg = SynthConfig {
        per_scene: (30, 30),
        ..SynthConfig::default()
    };
    let g = Generator::new(cfg, classes, Vec::new()).unwrap();
    // Template classes are numbered after the eight catalog objects.
    assert_eq!(g.category_id(0), 9);
    let scene = g.scene(0);
    assert_eq!(scene.instances.len(), 30);
    let mut seen = std::collections::HashSet::new();
    for inst in &scene.instances {
        // A rotated 40×16 bar, resampled: area within a few percent.
        let a = inst.amodal.area() as f64;
        assert!((a / 640.0 - 1.0).abs() < 0.2, "area {a}");
        assert_eq!(inst.visible.and_not(&inst.amodal).area(), 0);
        for p in inst.visible.pixels() {
            assert!(seen.insert(p), "pixel {p:?} in two visible masks");
        }
    }
}

#[test]
fn labelme_polygons_become_templates() {
    let dir = tempfile::tempdir().unwrap();
    let photo = GrayImage::from_fn(100, 80, |x, _| Luma([(x * 2) as u8]));
    photo.save(dir.path().join("photo.png")).unwrap();
    let json = r#"{"shapes": [
        {"label": "bracket", "points": [[10,10],[60,10],[60,30],[30,30],[30,60],[10,60]], "shape_type": "polygon"},
        {"label": "plate", "points": [[70,10],[95,40]], "shape_type": "rectangle"}],
        "imagePath": "photo.png", "imageData": null, "imageHeight": 80, "imageWidth": 100}"#;
    std::fs::write(dir.path().join("photo.json"), json).unwrap();
    let classes = synth::template_classes(dir.path()).unwrap();
    let names: Vec<_> = classes.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["bracket", "plate"]);
    let synth::ClassSource::Templates(ts) = &classes[0].source else {
        panic!("not a template class")
    };
    let opaque = ts[0].alpha.iter().filter(|&&a| a > 0.5).count();
    // The L polygon's area: 50×20 + 20×30 = 1600 (pycocotools' rasterisation
    // of the closed outline lands within its perimeter of that).
    assert!((1500..=1800).contains(&opaque), "{opaque}");
}

#[test]
fn labelme_files_with_the_photo_embedded_need_no_image_file() {
    use base64::Engine;
    let dir = tempfile::tempdir().unwrap();
    let mut png = std::io::Cursor::new(Vec::new());
    GrayImage::from_pixel(30, 30, Luma([200]))
        .write_to(&mut png, image::ImageFormat::Png)
        .unwrap();
    let data = base64::engine::general_purpose::STANDARD.encode(png.get_ref());
    let json = format!(
        r#"{{"shapes": [{{"label": "tab", "points": [[5,5],[25,5],[25,15],[5,15]]}}],
            "imagePath": "missing.png", "imageData": "{data}"}}"#
    );
    std::fs::write(dir.path().join("a.json"), json).unwrap();
    let classes = synth::template_classes(dir.path()).unwrap();
    let synth::ClassSource::Templates(ts) = &classes[0].source else {
        panic!("not a template class")
    };
    assert_eq!(classes[0].name, "tab");
    let t = &ts[0];
    let opaque: Vec<f32> = (0..t.alpha.len())
        .filter(|&i| t.alpha[i] > 0.5)
        .map(|i| t.gray[i])
        .collect();
    assert_eq!(opaque.len(), 200);
    assert!(opaque.iter().all(|&g| (g - 200.0 / 255.0).abs() < 1e-6));
}

#[test]
fn bad_inputs_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    // Unknown catalog object.
    let e = err_of(synth::catalog_classes(&["spanner".to_string()]));
    assert!(
        e.contains("unknown object 'spanner'") && e.contains("wrench"),
        "{e}"
    );
    // Empty templates folder.
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let e = err_of(synth::template_classes(&empty));
    assert!(e.contains("empty") && e.contains("no templates"), "{e}");
    // A template with no opaque pixel.
    let clear = dir.path().join("clear");
    std::fs::create_dir(&clear).unwrap();
    RgbaImage::new(10, 10)
        .save(clear.join("ghost.png"))
        .unwrap();
    let e = err_of(synth::template_classes(&clear));
    assert!(
        e.contains("ghost.png") && e.contains("no opaque pixel"),
        "{e}"
    );
    // A template without alpha.
    let flat = dir.path().join("flat");
    std::fs::create_dir(&flat).unwrap();
    GrayImage::new(10, 10).save(flat.join("solid.png")).unwrap();
    let e = err_of(synth::template_classes(&flat));
    assert!(e.contains("solid.png") && e.contains("no alpha"), "{e}");
    // A background smaller than the scene.
    let bgs = dir.path().join("bgs");
    std::fs::create_dir(&bgs).unwrap();
    GrayImage::new(800, 600).save(bgs.join("big.png")).unwrap();
    GrayImage::new(320, 240)
        .save(bgs.join("small.png"))
        .unwrap();
    let e = err_of(synth::load_backgrounds(&bgs, 640, 480));
    assert!(
        e.contains("small.png") && e.contains("smaller than the 640x480"),
        "{e}"
    );
    // No backgrounds at all.
    let e = err_of(synth::load_backgrounds(&empty, 640, 480));
    assert!(e.contains("no images"), "{e}");
    // A labelme shape that cannot be a template.
    let lm = dir.path().join("lm");
    std::fs::create_dir(&lm).unwrap();
    GrayImage::new(20, 20).save(lm.join("p.png")).unwrap();
    std::fs::write(
        lm.join("p.json"),
        r#"{"shapes": [{"label": "x", "points": [[5,5]], "shape_type": "point"}], "imagePath": "p.png"}"#,
    )
    .unwrap();
    let e = err_of(synth::template_classes(&lm));
    assert!(e.contains("p.json") && e.contains("'point'"), "{e}");
    assert!(!e.contains('\n'), "{e}");
}

#[test]
fn user_backgrounds_are_cropped_under_the_objects() {
    let dir = tempfile::tempdir().unwrap();
    GrayImage::from_pixel(700, 500, Luma([77]))
        .save(dir.path().join("bin.png"))
        .unwrap();
    let bgs = synth::load_backgrounds(dir.path(), 640, 480).unwrap();
    let cfg = SynthConfig {
        per_scene: (1, 1),
        ..SynthConfig::default()
    };
    let classes = synth::catalog_classes(&["nut".to_string()]).unwrap();
    let g = Generator::new(cfg, classes, bgs).unwrap();
    let scene = g.scene(0);
    // Far from the nut and its shadow, the picture is the photo under the
    // scene's photometric variation: one flat grey level plus sensor noise.
    let far = scene.instances[0].amodal.dilate(20);
    let px: Vec<f64> = (0..480)
        .flat_map(|y| (0..640).map(move |x| (x, y)))
        .filter(|&(x, y)| !far.get(x as i64, y as i64))
        .map(|(x, y)| scene.image.get_pixel(x, y).0[0] as f64)
        .collect();
    let mean = px.iter().sum::<f64>() / px.len() as f64;
    let spread = px.iter().map(|v| (v - mean).abs()).fold(0.0, f64::max);
    assert!(spread < 60.0, "mean {mean}, spread {spread}");
}
