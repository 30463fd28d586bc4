//! `partseg serve` over real HTTP: a shipped model answers `/segment` with
//! `partseg segment`'s instances for the same image, each with a pick point
//! inside its mask, and bad requests get JSON errors with their status.

use partseg_core::coco::RleJson;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Child, Command, Stdio};

/// The server process, killed when the test ends (or fails).
struct Server(Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// One HTTP/1.1 request; the status and the parsed JSON body.
fn request(addr: &str, head: &str, body: &[u8]) -> (u16, serde_json::Value) {
    announce(addr, head, body.len(), body)
}

/// A request that says it has `length` bytes of body and sends `body`
/// (fewer, for a body the server refuses before reading it).
fn announce(addr: &str, head: &str, length: usize, body: &[u8]) -> (u16, serde_json::Value) {
    let mut s = TcpStream::connect(addr).unwrap();
    // A server that never answers fails the test instead of hanging it.
    s.set_read_timeout(Some(std::time::Duration::from_secs(120)))
        .unwrap();
    let req = format!(
        "{head} HTTP/1.1\r\nHost: {addr}\r\nContent-Length: {length}\r\nConnection: close\r\n\r\n"
    );
    s.write_all(req.as_bytes()).unwrap();
    s.write_all(body).unwrap();
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).unwrap();
    let text = String::from_utf8(raw).unwrap();
    let (top, json) = text.split_once("\r\n\r\n").unwrap();
    let status = top.split_whitespace().nth(1).unwrap().parse().unwrap();
    (status, serde_json::from_str(json).unwrap())
}

/// `partseg serve --model model` on a free port (at most 1 MiB a body)
/// with `more` arguments: the process and its address.
fn start(model: &str, more: &[&str]) -> (Server, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_partseg"))
        .args([
            "serve",
            "--model",
            model,
            "--addr",
            "127.0.0.1:0",
            "--max-mib",
            "1",
        ])
        .args(more)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    let server = Server(child);
    let addr = first
        .split("http://")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .unwrap_or_else(|| panic!("no address in: {first}"))
        .to_string();
    (server, addr)
}

/// A connection that announces a 100 kB image, sends 10 bytes of it and
/// waits.
fn stall(addr: &str) -> TcpStream {
    let mut s = TcpStream::connect(addr).unwrap();
    let head = format!("POST /segment HTTP/1.1\r\nHost: {addr}\r\nContent-Length: 100000\r\n\r\n");
    s.write_all(head.as_bytes()).unwrap();
    s.write_all(&[0; 10]).unwrap();
    s
}

/// Polls `/health` until `pending` requests are admitted (a minute at
/// most); a 503 while connections that were closed are still counted open
/// is polled again.
fn wait_pending(addr: &str, pending: u64) {
    for _ in 0..600 {
        let (status, health) = request(addr, "GET /health", b"");
        assert!(status == 200 || status == 503, "{status} {health}");
        if status == 200 && health["pending"].as_u64() == Some(pending) {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    panic!("never {pending} pending");
}

fn run_ok(args: &[&str]) {
    let o = Command::new(env!("CARGO_BIN_EXE_partseg"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn serve_answers_with_segments_instances_and_clear_errors() {
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/l-connector");
    let model = model.to_str().unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let seg = tmp.path().join("seg");
    let d = data.to_str().unwrap();
    run_ok(&[
        "synth",
        "--objects",
        "l-connector",
        "--scenes",
        "1",
        "--per-scene",
        "25",
        "--seed",
        "5",
        "--out",
        d,
    ]);
    let img = data.join("images/000000.png");
    run_ok(&[
        "segment",
        "--model",
        model,
        img.to_str().unwrap(),
        "--out",
        seg.to_str().unwrap(),
    ]);

    let (_server, addr) = start(model, &[]);
    let (status, health) = request(&addr, "GET /health", b"");
    assert_eq!(status, 200);
    assert_eq!(health["objects"], serde_json::json!(["l-connector"]));

    let png = std::fs::read(&img).unwrap();
    let (status, got) = request(&addr, "POST /segment", &png);
    assert_eq!(status, 200, "{got}");
    assert_eq!(
        (got["width"].as_u64(), got["height"].as_u64()),
        (Some(640), Some(480))
    );
    let found = got["instances"].as_array().unwrap();
    assert!(found.len() >= 15, "{} instances", found.len());
    // The same instances as `segment` (its results are in no order).
    let key = |v: &serde_json::Value| {
        let score = (v["score"].as_f64().unwrap() * 1e9).round() as i64;
        (
            score,
            v["segmentation"]["counts"].as_str().unwrap().to_string(),
        )
    };
    let mut ours: Vec<_> = found.iter().map(key).collect();
    let seg_json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(seg.join("results.json")).unwrap()).unwrap();
    let mut theirs: Vec<_> = seg_json.as_array().unwrap().iter().map(key).collect();
    assert!(ours.windows(2).all(|w| w[0].0 >= w[1].0), "best first");
    ours.sort();
    theirs.sort();
    assert_eq!(ours, theirs);
    for f in found {
        let rle: RleJson = serde_json::from_value(f["segmentation"].clone()).unwrap();
        let mask = partseg_core::rle::json_to_mask(&rle).unwrap();
        let (x, y) = (
            f["pick"][0].as_i64().unwrap(),
            f["pick"][1].as_i64().unwrap(),
        );
        assert!(mask.get(x, y), "pick {x},{y} outside its mask");
        assert!(f["pick_depth"].as_f64().unwrap() >= 1.0);
        assert_eq!(f["area"].as_u64(), Some(mask.area()));
        assert_eq!(f["object"], "l-connector");
        assert!(!f["parts"].as_array().unwrap().is_empty());
    }

    let err = |head: &str, body: &[u8], status: u16, text: &str| {
        let (got, json) = request(&addr, head, body);
        let msg = json["error"].as_str().unwrap_or_default();
        assert!(got == status && msg.contains(text), "{head}: {got} {json}");
    };
    err("POST /segment", b"not an image", 400, "cannot decode image");
    err("POST /segment", b"", 400, "no image");
    err(
        "POST /segment?objects=nut",
        &png,
        400,
        "'nut' is not an object",
    );
    err(
        "POST /segment?colour=red",
        &png,
        400,
        "unknown query parameter 'colour'",
    );
    let (status, json) = announce(&addr, "POST /segment", 2 << 20, b"");
    assert_eq!(status, 413, "{json}");
    assert!(json["error"].as_str().unwrap().contains("over 1 MiB"));
    err("GET /segment", b"", 405, "not allowed");
    err("GET /pick", b"", 404, "no such endpoint");
    // Still serving after the errors; `objects` may be percent-encoded.
    let (status, _) = request(&addr, "POST /segment?objects=l%2Dconnector", &png);
    assert_eq!(status, 200);
}

#[test]
fn stalled_clients_hold_up_nobody_time_out_and_too_many_are_refused() {
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/valve");
    let model = model.to_str().unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("data");
    run_ok(&[
        "synth",
        "--objects",
        "valve",
        "--scenes",
        "1",
        "--per-scene",
        "20",
        "--seed",
        "3",
        "--out",
        d.to_str().unwrap(),
    ]);
    let png = std::fs::read(d.join("images/000000.png")).unwrap();
    // The stalled clients must outlive the test: with the default 30 s
    // they could time out (and free their places) on a slow machine
    // before the 32nd connection arrives.
    let (_server, addr) = start(model, &["--timeout", "600"]);

    // One client stops halfway through its upload: health checks and
    // other images are still answered.
    let first = stall(&addr);
    wait_pending(&addr, 1);
    let (status, got) = request(&addr, "POST /segment", &png);
    assert_eq!(status, 200, "{got}");
    assert!(!got["instances"].as_array().unwrap().is_empty());

    // 32 connections open at once: the next is refused, not queued.
    let mut stalled: Vec<TcpStream> = (1..31).map(|_| stall(&addr)).collect();
    stalled.push(first);
    // The 32nd connection is this health check.
    wait_pending(&addr, 31);
    // A 32nd stalled connection fills the server: health checks are
    // refused. A stall that arrives before the last health check's
    // connection is counted closed is refused itself (the health check
    // after it is answered); it is sent again.
    let pause = || std::thread::sleep(std::time::Duration::from_millis(100));
    let busy = (0..100).find_map(|_| {
        pause();
        stalled.push(stall(&addr));
        pause();
        let (status, json) = request(&addr, "GET /health", b"");
        if status == 200 {
            drop(stalled.pop());
        }
        (status != 200).then_some((status, json))
    });
    let (status, json) = busy.expect("never busy");
    assert_eq!(status, 503, "{json}");
    assert!(json["error"].as_str().unwrap().contains("busy"), "{json}");
    // A client that hangs up frees its place.
    drop(stalled.pop());
    drop(stalled.pop());
    wait_pending(&addr, 30);
    let (status, got) = request(&addr, "POST /segment", &png);
    assert_eq!(status, 200, "{got}");

    // With `--timeout 1`, a stalled upload is answered 408.
    let (_quick, addr) = start(model, &["--timeout", "1"]);
    let mut slow = stall(&addr);
    slow.set_read_timeout(Some(std::time::Duration::from_secs(60)))
        .unwrap();
    let mut answer = String::new();
    slow.read_to_string(&mut answer).unwrap();
    assert!(answer.starts_with("HTTP/1.1 408 "), "{answer}");
    assert!(answer.contains("--timeout"), "{answer}");
    wait_pending(&addr, 0);
}
