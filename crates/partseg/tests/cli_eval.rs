//! `partseg eval` as a user runs it: a table and a JSON summary on good input;
//! on bad input one stderr line naming the file, a non-zero exit and no
//! summary file.

use std::path::{Path, PathBuf};
use std::process::Command;

fn fixture(f: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../partseg-core/tests/fixtures/eval/mixed")
        .join(f)
}

fn partseg(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_partseg"))
        .args(args)
        .output()
        .expect("run partseg")
}

fn eval(gt: &Path, pred: &Path, json: &Path) -> std::process::Output {
    partseg(&[
        "eval",
        "--gt",
        gt.to_str().unwrap(),
        "--pred",
        pred.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ])
}

/// Runs an eval that must fail; checks the error's form and returns it.
fn fails(gt: &Path, pred: &Path, names: &Path) -> String {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("summary.json");
    let o = eval(gt, pred, &json);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "must fail: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    let name = names.file_name().unwrap().to_str().unwrap();
    assert!(err.contains(name), "names {name}: {err}");
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "nothing written"
    );
    err
}

#[test]
fn prints_table_and_writes_summary() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("out/summary.json");
    let o = eval(&fixture("gt.json"), &fixture("dt.json"), &json);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = String::from_utf8_lossy(&o.stdout);
    for word in [
        "AP50", "AP75", "mIoU", "valve", "wrench", "handle", "Average",
    ] {
        assert!(table.contains(word), "{table}");
    }
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let want: serde_json::Value =
        serde_json::from_slice(&std::fs::read(fixture("expected.json")).unwrap()).unwrap();
    for k in ["AP50", "AP75", "AP", "mIoU"] {
        let (g, w) = (s[k].as_f64().unwrap(), want[k].as_f64().unwrap());
        assert!((g - w).abs() < 1e-4, "{k}: {g} vs {w}");
        assert!(s["per_class"]["valve"][k].is_f64());
    }
}

#[test]
fn truncated_json_is_one_line_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(fixture("dt.json")).unwrap();
    let cut = dir.path().join("cut_results.json");
    std::fs::write(&cut, &text[..text.len() / 2]).unwrap();
    fails(&fixture("gt.json"), &cut, &cut);
    let gt = std::fs::read_to_string(fixture("gt.json")).unwrap();
    let cut_gt = dir.path().join("cut_gt.json");
    std::fs::write(&cut_gt, &gt[..gt.len() / 3]).unwrap();
    fails(&cut_gt, &fixture("dt.json"), &cut_gt);
}

fn edited_results(dir: &Path, edit: impl Fn(&mut serde_json::Value)) -> PathBuf {
    let mut v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(fixture("dt.json")).unwrap()).unwrap();
    edit(&mut v[2]);
    let p = dir.join("bad_results.json");
    std::fs::write(&p, v.to_string()).unwrap();
    p
}

#[test]
fn unknown_image_in_results_fails_other_categories_are_ignored() {
    let dir = tempfile::tempdir().unwrap();
    let p = edited_results(dir.path(), |r| r["category_id"] = 99.into());
    let out = Command::new(env!("CARGO_BIN_EXE_partseg"))
        .args(["eval", "--gt"])
        .arg(fixture("gt.json"))
        .arg("--pred")
        .arg(&p)
        .output()
        .unwrap();
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("note: 1 results of categories not in"),
        "{err}"
    );
    let p = edited_results(dir.path(), |r| r["image_id"] = 12345.into());
    let err = fails(&fixture("gt.json"), &p, &p);
    assert!(err.contains("unknown image id 12345"), "{err}");
    let p = edited_results(dir.path(), |r| r["file_name"] = "nowhere.png".into());
    let err = fails(&fixture("gt.json"), &p, &p);
    assert!(err.contains("nowhere.png"), "{err}");
}

#[test]
fn results_may_name_images_by_file_name_only() {
    let dir = tempfile::tempdir().unwrap();
    let gt: serde_json::Value =
        serde_json::from_slice(&std::fs::read(fixture("gt.json")).unwrap()).unwrap();
    let mut results: serde_json::Value =
        serde_json::from_slice(&std::fs::read(fixture("dt.json")).unwrap()).unwrap();
    for r in results.as_array_mut().unwrap() {
        let id = r["image_id"].clone();
        let img = gt["images"]
            .as_array()
            .unwrap()
            .iter()
            .find(|i| i["id"] == id)
            .unwrap();
        r["file_name"] = img["file_name"].clone();
        r.as_object_mut().unwrap().remove("image_id");
    }
    let pred = dir.path().join("by_name.json");
    std::fs::write(&pred, results.to_string()).unwrap();
    let json = dir.path().join("summary.json");
    let o = eval(&fixture("gt.json"), &pred, &json);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let want: serde_json::Value =
        serde_json::from_slice(&std::fs::read(fixture("expected.json")).unwrap()).unwrap();
    assert!((s["AP"].as_f64().unwrap() - want["AP"].as_f64().unwrap()).abs() < 1e-4);
}

#[test]
fn zero_max_dets_is_refused() {
    let o = partseg(&[
        "eval",
        "--gt",
        fixture("gt.json").to_str().unwrap(),
        "--pred",
        fixture("dt.json").to_str().unwrap(),
        "--max-dets",
        "0",
    ]);
    assert!(!o.status.success());
}
