//! `partseg synth` end to end: the catalog listing, a written dataset that is
//! byte-identical whatever the thread count, and one-line errors.

use std::path::Path;
use std::process::{Command, Output};

fn partseg(args: &[&str], threads: &str) -> Output {
    Command::new(env!("CARGO_BIN_EXE_partseg"))
        .args(args)
        .env("RAYON_NUM_THREADS", threads)
        .output()
        .expect("partseg runs")
}

/// Every file under `dir`, relative path → bytes, sorted.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for sub in ["", "images"] {
        for e in std::fs::read_dir(dir.join(sub)).unwrap() {
            let p = e.unwrap().path();
            if p.is_file() {
                let rel = p.strip_prefix(dir).unwrap().display().to_string();
                out.push((rel, std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn list_prints_every_object_with_its_solidity() {
    let out = partseg(&["synth", "--list"], "2");
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    for name in [
        "t-screw",
        "wrench",
        "tri-sleeve",
        "l-connector",
        "valve",
        "handle",
        "nut",
        "bushing",
    ] {
        let line = text
            .lines()
            .find(|l| l.starts_with(name))
            .unwrap_or_else(|| panic!("{name} missing:\n{text}"));
        let solidity: f64 = line.split_whitespace().nth(1).unwrap().parse().unwrap();
        assert!(solidity > 0.0 && solidity < 1.0, "{line}");
    }
}

#[test]
fn same_seed_gives_the_same_bytes_on_one_or_two_threads() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, threads: &str| {
        let out_dir = dir.path().join(name);
        let o = out_dir.to_str().unwrap();
        let out = partseg(
            &[
                "synth",
                "--objects",
                "wrench,nut",
                "--mixed",
                "--scenes",
                "5",
                "--per-scene",
                "10-30",
                "--seed",
                "4",
                "--out",
                o,
            ],
            threads,
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        files(&out_dir)
    };
    let one = run("one", "1");
    let names: Vec<&str> = one.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "annotations.json",
            "contact_sheet.png",
            "images/000000.png",
            "images/000001.png",
            "images/000002.png",
            "images/000003.png",
            "images/000004.png"
        ]
    );
    assert!(
        one == run("two", "2"),
        "outputs differ between 1 and 2 threads"
    );
}

#[test]
fn bad_input_is_a_one_line_error() {
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("out");
    let o = o.to_str().unwrap();
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let cases: [(&[&str], &str); 6] = [
        // clap's usage errors too, on one line.
        (&["--frobnicate"], "unexpected argument '--frobnicate'"),
        (&["--seed", "x"], "invalid value 'x' for '--seed"),
        (&["--objects", "spanner"], "unknown object 'spanner'"),
        (&["--templates", empty.to_str().unwrap()], "no templates"),
        (
            &["--objects", "nut", "--size", "640by480"],
            "--size '640by480'",
        ),
        (
            &["--objects", "nut", "--per-scene", "9-3"],
            "objects per scene 9-3",
        ),
    ];
    for (args, expect) in cases {
        let mut all = vec!["synth", "--scenes", "1", "--out", o];
        all.extend_from_slice(args);
        let out = partseg(&all, "2");
        assert!(!out.status.success(), "{args:?} succeeded");
        let err = String::from_utf8(out.stderr).unwrap();
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains(expect), "{args:?}: {err}");
    }
    assert!(!Path::new(o).join("annotations.json").exists());
}
