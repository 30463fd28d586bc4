//! `partseg decouple` and `partseg aggregate` as a user runs them: a dataset
//! gets its parts and overlays, the oracle aggregation scores perfectly, and
//! bad input is one stderr line naming the problem with nothing rewritten.

use partseg_core::coco::{Annotation, Category, Dataset, ImageInfo, Segmentation};
use partseg_core::mask::{Mask, Rect};
use partseg_core::rle::mask_to_json;
use std::path::Path;
use std::process::{Command, Output};

const W: u32 = 120;
const H: u32 = 90;

fn partseg(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_partseg"))
        .args(args)
        .output()
        .expect("run partseg")
}

fn ann(id: u64, m: &Mask, visible: &Mask) -> Annotation {
    let bb = visible.bbox().unwrap();
    Annotation {
        id,
        image_id: 1,
        category_id: 1,
        segmentation: Segmentation::Rle(mask_to_json(visible)),
        area: visible.area() as f64,
        bbox: [bb.x0 as f64, bb.y0 as f64, bb.w as f64, bb.h as f64],
        iscrowd: 0,
        amodal_segmentation: Some(Segmentation::Rle(mask_to_json(m))),
        rbox: None,
        visible_fraction: None,
        parts: None,
    }
}

/// Two Ls, the second lying over the first's corner, and a bar.
fn dataset(dir: &Path) {
    let l = |x0: u32, y0: u32| {
        Mask::from_fn(W, H, Rect::new(x0, y0, 40, 40), move |x, y| {
            x < x0 + 10 || y >= y0 + 30
        })
    };
    let (a, b) = (l(5, 5), l(30, 20));
    let bar = Mask::from_fn(W, H, Rect::new(80, 10, 12, 60), |_, _| true);
    std::fs::create_dir_all(dir.join("images")).unwrap();
    image::GrayImage::from_pixel(W, H, image::Luma([90]))
        .save(dir.join("images/scene.png"))
        .unwrap();
    let d = Dataset {
        images: vec![ImageInfo {
            id: 1,
            file_name: "scene.png".into(),
            width: W,
            height: H,
        }],
        annotations: vec![
            ann(1, &a, &a.and_not(&b)),
            ann(2, &b, &b),
            ann(3, &bar, &bar),
        ],
        categories: vec![Category {
            id: 1,
            name: "elbow".into(),
            supercategory: None,
        }],
    };
    d.save(&dir.join("annotations.json")).unwrap();
}

fn one_line_error(o: &Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "must fail: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    err
}

#[test]
fn decouple_then_oracle_aggregation_scores_perfectly() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    dataset(&data);
    let ov = dir.path().join("overlay");
    let o = partseg(&[
        "decouple",
        "--data",
        data.to_str().unwrap(),
        "--overlay",
        ov.to_str().unwrap(),
    ]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.contains("elbow") && out.contains("1: 1, 2: 2"), "{out}");
    assert!(ov.join("scene.png").is_file());
    let d = Dataset::load(&data.join("annotations.json")).unwrap();
    let counts: Vec<usize> = d
        .annotations
        .iter()
        .map(|a| a.parts.as_ref().unwrap().len())
        .collect();
    assert_eq!(counts, [2, 2, 1]);
    // The occluded L's corner part lost pixels to the other L: u points into the hidden area.
    assert!(d.annotations[0]
        .parts
        .as_ref()
        .unwrap()
        .iter()
        .any(|p| p.u != [0.0, 0.0]));

    let res = dir.path().join("res.json");
    let o = partseg(&[
        "aggregate",
        "--data",
        data.to_str().unwrap(),
        "--out",
        res.to_str().unwrap(),
    ]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let avg = out.lines().find(|l| l.starts_with("Average")).expect(&out);
    assert!(
        avg.split_whitespace().nth(1) == Some("1.000"),
        "AP50: {out}"
    );
    let results = partseg_core::coco::load_results(&res).unwrap();
    assert_eq!(results.len(), 3);

    // With parts left out at random an L may keep one part: kept as a
    // half-scored instance, or dropped with --drop-unpaired.
    let run = |extra: &[&str]| {
        let mut args = vec!["aggregate", "--data", data.to_str().unwrap()];
        args.extend([
            "--drop",
            "0.3",
            "--seed",
            "3",
            "--out",
            res.to_str().unwrap(),
        ]);
        args.extend(extra);
        let o = partseg(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        partseg_core::coco::load_results(&res).unwrap()
    };
    let kept = run(&[]);
    let halves = kept.iter().filter(|r| (r.score - 0.5).abs() < 1e-9).count();
    assert!(halves > 0, "no L kept just one part: {kept:?}");
    assert_eq!(run(&["--drop-unpaired"]).len(), kept.len() - halves);
}

#[test]
fn bad_input_is_one_line_and_leaves_the_dataset_alone() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    dataset(&data);
    let ann = data.join("annotations.json");
    let before = std::fs::read(&ann).unwrap();
    let p = data.to_str().unwrap();

    let err = one_line_error(&partseg(&["decouple", "--data", p, "--tau-factor=-1"]));
    assert!(err.contains("--tau-factor"), "{err}");
    let err = one_line_error(&partseg(&["decouple", "--data", p, "--max-elongation=0.5"]));
    assert!(err.contains("--max-elongation"), "{err}");
    let res = dir.path().join("res.json");
    let r = res.to_str().unwrap();
    let err = one_line_error(&partseg(&["aggregate", "--data", p, "--out", r]));
    assert!(err.contains("partseg decouple"), "{err}");
    assert!(!res.exists());
    let err = one_line_error(&partseg(&[
        "aggregate",
        "--data",
        p,
        "--drop",
        "2",
        "--out",
        r,
    ]));
    assert!(err.contains("--drop"), "{err}");
    let missing = dir.path().join("nowhere");
    let err = one_line_error(&partseg(&["decouple", "--data", missing.to_str().unwrap()]));
    assert!(err.contains("nowhere"), "{err}");
    assert_eq!(std::fs::read(&ann).unwrap(), before);

    std::fs::write(&ann, b"{\"images\": [").unwrap();
    let err = one_line_error(&partseg(&["decouple", "--data", p]));
    assert!(err.contains("annotations.json"), "{err}");
    assert_eq!(std::fs::read(&ann).unwrap(), b"{\"images\": [");
}
