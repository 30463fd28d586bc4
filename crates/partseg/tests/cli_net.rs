//! The network commands end to end: synth → decouple → train (tiny preset,
//! a few steps) → segment, resume, and the errors a user meets first.

use std::path::Path;
use std::process::{Command, Output};

fn partseg(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_partseg"))
        .args(args)
        .output()
        .expect("runs")
}

fn ok(args: &[&str]) -> String {
    let o = partseg(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "partseg {args:?} failed: {err}");
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The one-line error of a failing command.
fn fails(args: &[&str]) -> String {
    let o = partseg(args);
    assert!(!o.status.success(), "partseg {args:?} should fail");
    let err = String::from_utf8_lossy(&o.stderr).trim().to_string();
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(!err.contains("panicked"), "{err}");
    err
}

/// Word `n` (a number) after `prefix` on the first line of `out` that
/// starts with it.
fn number(out: &str, prefix: &str, n: usize) -> f64 {
    out.lines()
        .find_map(|l| l.strip_prefix(prefix))
        .and_then(|r| r.split_whitespace().nth(n))
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no number {n} after '{prefix}' in: {out}"))
}

fn read(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn train_segment_resume_and_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let model = tmp.path().join("model");
    let out = tmp.path().join("seg");
    ok(&[
        "synth",
        "--objects",
        "l-connector",
        "--scenes",
        "2",
        "--size",
        "160x128",
        "--per-scene",
        "6",
        "--out",
        s(&data),
    ]);
    // Training before decoupling says what to do.
    let e = fails(&[
        "train",
        "--data",
        s(&data),
        "--preset",
        "tiny",
        "--steps",
        "2",
        "--out",
        s(&model),
    ]);
    assert!(e.contains("decouple"), "{e}");
    ok(&["decouple", "--data", s(&data)]);
    // Nonsense flags are refused before any work.
    for (flag, value) in [
        ("--steps", "0"),
        ("--batch", "0"),
        ("--minutes", "0"),
        ("--lr", "0"),
        ("--lr", "NaN"),
        ("--restart-every", "NaN"),
        ("--save-every", "-1"),
        ("--minutes", "-2"),
        ("--crop", "100"),
        ("--set", "roi.mask_pol=3"),
        ("--set", "roi.mask_pool"),
        ("--set", "roi.mask_pool=0"),
        ("--set", "roi.mask_pool=big"),
    ] {
        let e = fails(&["train", "--data", s(&data), flag, value, "--out", s(&model)]);
        assert!(e.contains(flag), "{e}");
        assert!(!model.exists());
    }
    let e = fails(&[
        "train",
        "--data",
        s(&data),
        "--resume",
        s(&model),
        "--set",
        "roi.nms=0.5",
        "--out",
        s(&model),
    ]);
    assert!(e.contains("--set") && e.contains("resumed"), "{e}");
    let train = [
        "train",
        "--data",
        s(&data),
        "--val",
        s(&data),
        "--preset",
        "tiny",
        "--crop",
        "128",
    ];
    ok(&[
        &train[..],
        &[
            "--steps",
            "3",
            "--val-every",
            "0",
            "--set",
            "roi.mask_margin=0.05",
            "--out",
            s(&model),
        ],
    ]
    .concat());
    let info = read(&model.join("model.json"));
    assert_eq!(info["step"], 3);
    assert_eq!(info["config"]["roi"]["mask_margin"], 0.05, "--set is kept");
    assert_eq!(read(&model.join("best/model.json")), info);
    let first = info.clone();
    assert_eq!(info["format"], "partseg-model");
    assert_eq!(
        info["class_parts"],
        serde_json::json!([2]),
        "an L-connector has two parts"
    );
    let resume = |flags: &[&str]| {
        ok(&[
            &train[..],
            flags,
            &["--resume", s(&model), "--out", s(&model)],
        ]
        .concat())
    };
    // Resume continues the step count.
    resume(&["--steps", "5", "--val-every", "0"]);
    let info = read(&model.join("model.json"));
    assert_eq!(info["step"], 5);
    // best/ holds the better of the two validated models (a tie keeps the first).
    let best = read(&model.join("best/model.json"));
    let ap50 = |v: &serde_json::Value| v["val"]["AP50"].as_f64().unwrap();
    let (want_step, want) = if ap50(&info) > ap50(&first) {
        (5, ap50(&info))
    } else {
        (3, ap50(&first))
    };
    assert_eq!(
        (best["step"].as_u64(), ap50(&best)),
        (Some(want_step), want)
    );
    assert!(!model.join("best/optimizer.bin").exists());
    // Resume continues the training time too: a time limit the model has
    // already spent takes no step.
    let secs = |v: &serde_json::Value| v["train_seconds"].as_f64().unwrap();
    assert!(secs(&info) > secs(&first) && secs(&first) > 0.0);
    resume(&["--steps", "50", "--minutes", "0.0001"]);
    let info = read(&model.join("model.json"));
    assert_eq!(info["step"], 5);
    // --restart-every saves and goes on in a fresh process; here after
    // every step (a pause waits for one), so 5 → 8 takes three processes.
    let log = resume(&[
        "--steps",
        "8",
        "--val-every",
        "0",
        "--restart-every",
        "0.000001",
    ]);
    assert_eq!(
        log.matches("going on in a fresh process").count(),
        2,
        "{log}"
    );
    for from in [5, 6, 7] {
        assert!(log.contains(&format!("from step {from} ")), "{log}");
    }
    let info = read(&model.join("model.json"));
    assert_eq!(info["step"], 8);
    assert!(info["val"]["AP50"].is_number(), "validated at the end");

    let img = data.join("images/000000.png");
    let stdout = ok(&["segment", "--model", s(&model), s(&img), "--out", s(&out)]);
    assert!(stdout.contains("network"), "{stdout}");
    for f in ["results.json", "000000.ids.png", "000000.overlay.png"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let res = read(&out.join("results.json"));
    assert!(res
        .as_array()
        .unwrap()
        .iter()
        .all(|r| r["file_name"] == "000000.png"));
    // A folder stands for its images; two images of one name are refused.
    let folder = tmp.path().join("seg-folder");
    let images = data.join("images");
    ok(&[
        "segment",
        "--model",
        s(&model),
        s(&images),
        "--out",
        s(&folder),
    ]);
    let names: std::collections::BTreeSet<String> = read(&folder.join("results.json"))
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["file_name"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(names, ["000000.png", "000001.png"].map(String::from).into());
    assert!(folder.join("000001.overlay.png").is_file());
    // A model with the test-time flip segments otherwise, as the model
    // without it under `--no-flip` (`--flips 1`), and otherwise again with
    // all four flips; `--flips 2` gives the plain model the flip.
    let flipped = tmp.path().join("flipped");
    std::fs::create_dir_all(&flipped).unwrap();
    std::fs::copy(
        model.join("weights.safetensors"),
        flipped.join("weights.safetensors"),
    )
    .unwrap();
    let mut flip_info = info.clone();
    assert_eq!(flip_info["config"]["roi"]["flip_test"], false);
    flip_info["config"]["roi"]["flip_test"] = true.into();
    std::fs::write(flipped.join("model.json"), flip_info.to_string()).unwrap();
    let results_of = |m: &Path, flag: &[&str], out: &str| {
        let out = tmp.path().join(out);
        let args = ["segment", "--model", s(m), s(&img), "--score", "0"];
        ok(&[&args[..], flag, &["--out", s(&out)]].concat());
        std::fs::read_to_string(out.join("results.json")).unwrap()
    };
    let plain = results_of(&model, &[], "seg-plain");
    let flip = results_of(&flipped, &[], "seg-flip");
    assert_ne!(flip, plain);
    assert_eq!(results_of(&flipped, &["--no-flip"], "seg-noflip"), plain);
    assert_eq!(results_of(&flipped, &["--flips", "1"], "seg-flips1"), plain);
    assert_eq!(results_of(&model, &["--flips", "2"], "seg-flips2"), flip);
    let four = results_of(&model, &["--flips", "4"], "seg-flips4");
    assert!(four != plain && four != flip);
    let e = fails(&["segment", "--model", s(&model), s(&img), "--flips", "3"]);
    assert!(e.contains("--flips"), "{e}");
    let twice = tmp.path().join("seg-twice");
    let e = fails(&[
        "segment",
        "--model",
        s(&model),
        s(&images),
        s(&img),
        "--out",
        s(&twice),
    ]);
    assert!(e.contains("two images named 000000"), "{e}");
    let empty = tmp.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let e = fails(&[
        "segment",
        "--model",
        s(&model),
        s(&empty),
        "--out",
        s(&twice),
    ]);
    assert!(e.contains("empty: folder holds no images"), "{e}");
    assert!(!twice.exists());
    // `--objects` reaches segment (what it does: partseg-net's tests/only.rs).
    let segments_restricted = |model: &Path, out: &str| {
        let out = tmp.path().join(out);
        ok(&[
            "segment",
            "--model",
            s(model),
            s(&img),
            "--out",
            s(&out),
            "--objects",
            "l-connector",
            "--score",
            "0",
        ]);
        assert!(!read(&out.join("results.json"))
            .as_array()
            .unwrap()
            .is_empty());
    };
    segments_restricted(&model, "seg3");

    // A 16-bit copy: half the weights file, the same model.json, and it
    // segments; the model's own folder is refused.
    let e = fails(&["compact", "--model", s(&model), "--out", s(&model)]);
    assert!(e.contains("folder of its own"), "{e}");
    let small = tmp.path().join("small");
    ok(&["compact", "--model", s(&model), "--out", s(&small)]);
    let size = |d: &Path| {
        std::fs::metadata(d.join("weights.safetensors"))
            .unwrap()
            .len()
    };
    assert!(size(&small) * 100 < size(&model) * 55);
    assert_eq!(read(&small.join("model.json")), info);
    segments_restricted(&small, "seg4");

    let out2 = tmp.path().join("seg2");
    let e = fails(&[
        "segment",
        "--model",
        s(&model),
        s(&img),
        "--eps",
        "0",
        "--out",
        s(&out2),
    ]);
    assert!(e.contains("--eps"), "{e}");
    let e = fails(&[
        "segment",
        "--model",
        s(&model),
        s(&img),
        "--objects",
        "l-connector,nut",
        "--out",
        s(&out2),
    ]);
    assert!(
        e.contains("--objects: 'nut'") && e.contains("(l-connector)"),
        "{e}"
    );
    // A corrupt image: an error naming it, nothing written.
    let bad = tmp.path().join("bad.png");
    std::fs::write(&bad, b"not a png at all").unwrap();
    let e = fails(&["segment", "--model", s(&model), s(&bad), "--out", s(&out2)]);
    assert!(e.contains("bad.png"), "{e}");
    assert!(!out2.exists());
    // Not a model folder; a model.json of another format; weights that do not fit.
    let e = fails(&["segment", "--model", s(&data), s(&img), "--out", s(&out2)]);
    assert!(e.contains("not a partseg model"), "{e}");
    let fake = tmp.path().join("fake");
    std::fs::create_dir_all(&fake).unwrap();
    std::fs::write(
        fake.join("model.json"),
        r#"{"format": "something-else", "version": 1}"#,
    )
    .unwrap();
    let e = fails(&["segment", "--model", s(&fake), s(&img), "--out", s(&out2)]);
    assert!(
        e.contains("model.json") && e.contains("something-else"),
        "{e}"
    );
    let mut info = info.clone();
    let version = info["version"].clone();
    info["version"] = 99.into();
    std::fs::write(fake.join("model.json"), info.to_string()).unwrap();
    let e = fails(&["segment", "--model", s(&fake), s(&img), "--out", s(&out2)]);
    assert!(e.contains("version 99"), "{e}");
    info["version"] = version;
    info["class_parts"] = serde_json::json!([2, 3]);
    std::fs::write(fake.join("model.json"), info.to_string()).unwrap();
    let e = fails(&["segment", "--model", s(&fake), s(&img), "--out", s(&out2)]);
    assert!(e.contains("class_parts has 2 entries for 1 classes"), "{e}");
    info["class_parts"] = serde_json::json!([2]);
    // An edited inference setting out of range.
    let thresh = info["config"]["roi"]["mask_thresh"].clone();
    info["config"]["roi"]["mask_thresh"] = 4.into();
    std::fs::write(fake.join("model.json"), info.to_string()).unwrap();
    let e = fails(&["segment", "--model", s(&fake), s(&img), "--out", s(&out2)]);
    assert!(
        e.contains("bad config") && e.contains("roi.mask_thresh"),
        "{e}"
    );
    info["config"]["roi"]["mask_thresh"] = thresh;
    info["config"]["roi"]["class_sibling_thresh"] = serde_json::json!([0.1, 0.2]);
    std::fs::write(fake.join("model.json"), info.to_string()).unwrap();
    let e = fails(&["segment", "--model", s(&fake), s(&img), "--out", s(&out2)]);
    assert!(e.contains("one threshold per class (1), not 2"), "{e}");
    info["config"]["roi"]["class_sibling_thresh"] = serde_json::json!([4.0]);
    std::fs::write(fake.join("model.json"), info.to_string()).unwrap();
    let e = fails(&["segment", "--model", s(&fake), s(&img), "--out", s(&out2)]);
    assert!(
        e.contains("roi.class_sibling_thresh must lie in [0, 1]"),
        "{e}"
    );
    info["config"]["roi"]
        .as_object_mut()
        .unwrap()
        .remove("class_sibling_thresh");
    std::fs::write(fake.join("model.json"), info.to_string()).unwrap();
    std::fs::write(fake.join("weights.safetensors"), b"garbage").unwrap();
    let e = fails(&["segment", "--model", s(&fake), s(&img), "--out", s(&out2)]);
    assert!(e.contains("weights.safetensors"), "{e}");
    assert!(!out2.exists());
}

/// The README's main job with the models the repository ships (the six
/// objects' `default` and the one-object ones): each must load (its format
/// is this build's) and segment a fresh scene of its objects well above
/// chance. In session 65 the seed-42 scenes scored AP50 0.74 (wrench) to
/// 1.00 (L-connector), 0.87 for `default`; the floor catches a broken model
/// file or an inference change that ruins one.
#[test]
fn the_shipped_models_run_the_demo_and_find_the_objects() {
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
    let mut names: Vec<String> = std::fs::read_dir(&models)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert!(names.contains(&"default".to_string()), "{names:?}");
    for name in names {
        let tmp = tempfile::tempdir().unwrap();
        let out = ok(&[
            "demo",
            "--model",
            s(&models.join(&name)),
            "--seed",
            "42",
            "--out",
            s(tmp.path()),
        ]);
        let ap50 = number(&out, "AP50 ", 0);
        assert!(ap50 >= 0.3, "{name}: AP50 {ap50} on the seed-42 scene");
        assert!(tmp.path().join("scene.overlay.png").is_file());
    }
}

/// `tune` on a copy of the shipped model: what it reports as chosen is what
/// `segment` + `eval` then give with the model it wrote; `--dry-run` and
/// a validation set of another object leave the model as it was.
#[test]
fn tune_writes_settings_that_segment_reproduces() {
    let tmp = tempfile::tempdir().unwrap();
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/default");
    let model = tmp.path().join("model");
    std::fs::create_dir_all(&model).unwrap();
    for f in ["model.json", "weights.safetensors"] {
        std::fs::copy(shipped.join(f), model.join(f)).unwrap();
    }
    let val = tmp.path().join("val");
    let synth = |objects: &str, out: &Path| {
        ok(&[
            "synth",
            "--objects",
            objects,
            "--scenes",
            "2",
            "--per-scene",
            "30",
            "--seed",
            "5",
            "--out",
            s(out),
        ]);
    };
    synth("wrench", &val);
    let json = model.join("model.json");
    let original = std::fs::read(&json).unwrap();
    let tune = ["tune", "--model", s(&model), "--data", s(&val)];
    let dry = ok(&[&tune[..], &["--dry-run", "--objects", "wrench"]].concat());
    assert!(
        dry.contains("by test-time flip: false: ")
            && dry.contains("by box-head passes: 0: ")
            && dry.contains("passes, by RoI NMS IoU:")
            && dry.contains("by mask-frame margin: 0: ")
            && dry.contains("by mask threshold: 0.3: ")
            && dry.contains("ε   20")
            && dry.contains("by the link order's score weight: 0: ")
            && dry.contains("by one owner per pixel: false: ")
            && dry.contains("chosen:"),
        "{dry}"
    );
    assert_eq!(std::fs::read(&json).unwrap(), original);
    let nuts = tmp.path().join("nuts");
    synth("nut", &nuts);
    let e = fails(&["tune", "--model", s(&model), "--data", s(&nuts)]);
    assert!(e.contains("'nut'") && e.contains("not a class"), "{e}");
    let e = fails(&[&tune[..], &["--objects", "nut"]].concat());
    assert!(e.contains("--objects") && e.contains("'nut'"), "{e}");

    let out = ok(&tune);
    // "model's:  AP50 0.515 AP75 ...": the number after "AP50".
    let (before, chosen) = (number(&out, "model's:", 1), number(&out, "chosen:", 1));
    let sum = |label| number(&out, label, 1) + number(&out, label, 3);
    let roi = &read(&json)["config"]["roi"];
    let wrote = out.contains("wrote");
    if wrote {
        // Better unrounded; the printed 3 decimals may tie.
        assert!(sum("chosen:") >= sum("model's:"), "{out}");
        assert_eq!(roi["class_sibling_thresh"].as_array().unwrap().len(), 6);
        // "chosen: ... (flip true, passes 2, NMS 0.4, margin 0, mask threshold 0.4,
        // ε 20, ..., power 4, score weight 2, one owner per pixel true)":
        // what model.json has.
        let line = out.lines().find(|l| l.starts_with("chosen:")).unwrap();
        let text = |key: &str| {
            let rest = line.split(key).nth(1).unwrap();
            rest.split([',', ')']).next().unwrap().trim().to_string()
        };
        let value = |key: &str| -> f64 { text(key).parse().unwrap() };
        assert_eq!(roi["flip_test"].as_bool(), text("(flip ").parse().ok());
        assert_eq!(roi["refine_passes"].as_f64(), Some(value(" passes ")));
        assert_eq!(roi["nms"].as_f64(), Some(value(" NMS ")), "{out}");
        assert_eq!(roi["mask_margin"].as_f64(), Some(value(" margin ")));
        assert_eq!(roi["mask_thresh"].as_f64(), Some(value("mask threshold ")));
        assert_eq!(roi["mask_score_power"].as_f64(), Some(value("power ")));
        let weight = Some(value("score weight "));
        assert_eq!(roi["aggregate_score_weight"].as_f64(), weight);
        let owners = text("one owner per pixel ").parse().ok();
        assert_eq!(roi["exclusive"].as_bool(), owners);
    } else {
        assert_eq!(std::fs::read(&json).unwrap(), original);
    }
    let seg = tmp.path().join("seg");
    let images: Vec<String> = (0..2)
        .map(|i| s(&val.join(format!("images/{i:06}.png"))).to_string())
        .collect();
    let images: Vec<&str> = images.iter().map(|p| p.as_str()).collect();
    ok(&[
        &["segment", "--model", s(&model), "--out", s(&seg)][..],
        &images,
    ]
    .concat());
    let table = ok(&[
        "eval",
        "--gt",
        s(&val),
        "--pred",
        s(&seg.join("results.json")),
    ]);
    let got = number(&table, "Average", 0);
    let expected = if wrote { chosen } else { before };
    assert!((got - expected).abs() < 1e-3, "{got} vs {out}");
}
