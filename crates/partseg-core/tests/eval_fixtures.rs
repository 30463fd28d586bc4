//! `eval::evaluate` against pycocotools' COCOeval (AP) and an exhaustive
//! matching (mIoU), on the fixtures made by `tools/fixtures_eval.py`.

use partseg_core::coco::{Dataset, ResultEntry};
use partseg_core::eval::{evaluate, ClassMetrics};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::PathBuf;

#[derive(Deserialize)]
struct Expected {
    max_dets: usize,
    #[serde(flatten)]
    overall: ClassMetrics,
    per_class: BTreeMap<String, ClassMetrics>,
}

fn dir(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/eval")
        .join(name)
}

fn load(name: &str) -> (Dataset, Vec<ResultEntry>, Expected) {
    let read = |f: &str| std::fs::read_to_string(dir(name).join(f)).unwrap();
    (
        serde_json::from_str(&read("gt.json")).unwrap(),
        serde_json::from_str(&read("dt.json")).unwrap(),
        serde_json::from_str(&read("expected.json")).unwrap(),
    )
}

fn assert_close(what: &str, got: &ClassMetrics, want: &ClassMetrics) {
    let pairs = [
        ("AP50", got.ap50, want.ap50),
        ("AP75", got.ap75, want.ap75),
        ("AP", got.ap, want.ap),
        ("mIoU", got.miou, want.miou),
    ];
    for (k, g, w) in pairs {
        assert!((g - w).abs() < 1e-4, "{what} {k}: {g} vs reference {w}");
    }
}

fn check(name: &str) {
    let (gt, dt, want) = load(name);
    gt.validate().unwrap();
    let s = evaluate(&gt, &dt, want.max_dets).unwrap();
    assert_close(&format!("{name} overall"), &s.average, &want.overall);
    assert_eq!(s.per_class.len(), want.per_class.len());
    for (class, w) in &want.per_class {
        assert_close(&format!("{name} {class}"), &s.per_class[class], w);
    }
}

#[test]
fn mixed_set_agrees_with_pycocotools() {
    check("mixed");
}

#[test]
fn capped_set_agrees_with_pycocotools() {
    check("capped");
}

#[test]
fn file_names_stand_in_for_image_ids() {
    let (gt, mut dt, want) = load("mixed");
    let name_of: BTreeMap<u64, String> = gt
        .images
        .iter()
        .map(|i| (i.id, i.file_name.clone()))
        .collect();
    for r in &mut dt {
        r.file_name = Some(name_of[&r.image_id].clone());
        r.image_id = 999_999;
    }
    let s = evaluate(&gt, &dt, want.max_dets).unwrap();
    assert!((s.average.ap - want.overall.ap).abs() < 1e-4);
}

#[test]
fn perfect_and_empty_predictions() {
    let (gt, _, _) = load("mixed");
    let perfect: Vec<ResultEntry> = gt
        .annotations
        .iter()
        .filter(|a| a.iscrowd == 0)
        .enumerate()
        .map(|(i, a)| {
            let img = gt.image(a.image_id).unwrap();
            let m = a.segmentation.to_mask(img.height, img.width).unwrap();
            ResultEntry {
                image_id: a.image_id,
                category_id: a.category_id,
                segmentation: partseg_core::rle::mask_to_json(&m),
                score: 1.0 - i as f64 * 1e-3,
                file_name: None,
            }
        })
        .collect();
    let s = evaluate(&gt, &perfect, 100).unwrap();
    for v in [s.average.ap50, s.average.ap75, s.average.ap, s.average.miou] {
        assert!((v - 1.0).abs() < 1e-12, "{s:?}");
    }
    assert_eq!(s.per_class["unseen"].ap, -1.0);
    let none = evaluate(&gt, &[], 100).unwrap();
    assert_eq!((none.average.ap, none.average.miou), (0.0, 0.0));
    assert!(s.table().contains("Average"));
}

#[test]
fn bad_results_are_errors_naming_the_result_and_other_categories_are_ignored() {
    let (gt, dt, _) = load("mixed");
    // A result of a category the ground truth lacks is left out, as
    // COCOeval does: the summary is that of the other results.
    let mut other = dt.clone();
    other[3].category_id = 42;
    let without: Vec<ResultEntry> = dt
        .iter()
        .enumerate()
        .filter(|&(i, _)| i != 3)
        .map(|(_, r)| r.clone())
        .collect();
    let (a, b) = (
        evaluate(&gt, &other, 100).unwrap(),
        evaluate(&gt, &without, 100).unwrap(),
    );
    assert_eq!(
        (a.average.ap, a.average.miou),
        (b.average.ap, b.average.miou)
    );
    let mut bad = dt.clone();
    bad[0].image_id = 77;
    let e = evaluate(&gt, &bad, 100).unwrap_err().to_string();
    assert!(
        e.contains("result 0") && e.contains("unknown image id 77"),
        "{e}"
    );
    let mut bad = dt;
    bad[1].segmentation.size = [5, 5];
    assert!(evaluate(&gt, &bad, 100).is_err());
    assert!(evaluate(&gt, &[], 0).is_err());
}
