//! `partseg serve`: a model behind HTTP, for a robot cell's controller.
//! Each connection has a thread of its own that reads its request (within
//! `--timeout` seconds, else 408); the images are segmented one at a
//! time, in the order their uploads end, by one worker (the network
//! already uses every core). So a health check never waits for a
//! segmentation, and a slow or stalled client holds up nobody else.
//!
//! - `GET /health` → `{"status": "ok", "model": …, "objects": [names],
//!   "pending": n}` (n: `/segment` requests read or being read and not yet
//!   answered).
//! - `POST /segment[?objects=a,b]`, the body an image file (PNG, JPEG, BMP,
//!   TIFF; colour is converted) → `{"width", "height", "instances",
//!   "timings_ms"}`, the instances best first, each with its `object`,
//!   `category_id`, `score`, `bbox` `[x, y, w, h]`, `area`, `pick` `[x, y]`
//!   and `pick_depth` (the mask's deepest pixel and its distance to the
//!   edge, [`partseg_core::mask::Mask::deepest_point`]: where a suction cup
//!   finds the most material), `segmentation` (COCO RLE) and `parts` (their
//!   rotated boxes). `objects` replaces `--objects` for that request.
//! - Anything else: `{"error": "…"}` with 400 (an image that does not
//!   decode, a bad query or request), 404, 405, 408 (a request not sent
//!   within `--timeout`), 411 (a chunked body), 413 (an image over
//!   `--max-mib`) or 503 (already [`MAX_CONNECTIONS`] connections open).
//!
//! Its instances are `partseg segment`'s for the same image and settings.

use super::segment::{only, Settings};
use crate::http::{self, Failed, Head};
use anyhow::{Context, Result};
use partseg_core::aggregate::Params;
use partseg_core::coco::RleJson;
use partseg_core::fsio::decode_gray;
use partseg_core::rbox::RBox;
use partseg_core::rle::mask_to_json;
use partseg_net::checkpoint::{self, Model, ModelInfo};
use partseg_net::infer::segment;
use serde::Serialize;
use serde_json::{json, Value};
use std::io::Write;
use std::net::{TcpListener, TcpStream};
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Model folder written by `partseg train`.
    #[arg(long)]
    pub model: PathBuf,
    /// Address to listen on; port 0 takes a free port (the address is printed).
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub addr: String,
    /// The largest image file accepted, MiB.
    #[arg(long, default_value_t = 64)]
    pub max_mib: usize,
    /// Seconds a client has to send its whole request (else 408).
    #[arg(long, default_value_t = 30.0)]
    pub timeout: f64,
    #[command(flatten)]
    pub settings: Settings,
}

/// One instance of a `/segment` answer.
#[derive(Serialize)]
struct Found<'a> {
    object: &'a str,
    category_id: u64,
    score: f64,
    bbox: [u32; 4],
    area: u64,
    pick: [u32; 2],
    pick_depth: f64,
    segmentation: RleJson,
    parts: Vec<RBox>,
}

/// Connections open at once (each a thread); more are answered 503 and
/// closed at once. A robot cell's controller needs one or two.
const MAX_CONNECTIONS: usize = 32;

/// What the connection threads answer from: the model's description (the
/// worker owns the network).
struct Front {
    info: ModelInfo,
    name: String,
    only: Option<Vec<usize>>,
    max_bytes: usize,
    timeout: Duration,
    /// Connections open.
    open: AtomicUsize,
    /// `/segment` requests whose head has been read, not yet answered.
    pending: AtomicUsize,
}

/// A `/segment` image for the worker, and where its answer goes.
struct Job {
    body: Vec<u8>,
    only: Option<Vec<usize>>,
    reply: mpsc::Sender<Reply>,
}

/// The network: one image at a time.
struct Worker {
    model: Model,
    params: Params,
}

/// An HTTP status and its JSON body.
type Reply = (u16, Value);

fn error(status: u16, msg: impl std::fmt::Display) -> Reply {
    (status, json!({ "error": msg.to_string() }))
}

pub fn run(args: Args) -> Result<()> {
    let mut model = checkpoint::load(&args.model, &partseg_net::device())?;
    let (params, only) = args.settings.apply(&mut model)?;
    if args.max_mib == 0 {
        anyhow::bail!("--max-mib must be at least 1");
    }
    if !(args.timeout.is_finite() && args.timeout > 0.0 && args.timeout <= 86_400.0) {
        anyhow::bail!(
            "--timeout must be a number of seconds in (0, 86400], not {}",
            args.timeout
        );
    }
    let listener =
        TcpListener::bind(&args.addr).with_context(|| format!("{}: cannot listen", args.addr))?;
    let addr = listener
        .local_addr()
        .map_or(args.addr.clone(), |a| a.to_string());
    let front = Arc::new(Front {
        info: model.info.clone(),
        name: args.model.display().to_string(),
        only,
        max_bytes: args.max_mib.saturating_mul(1 << 20),
        timeout: Duration::from_secs_f64(args.timeout),
        open: AtomicUsize::new(0),
        pending: AtomicUsize::new(0),
    });
    let jobs = spawn_worker(Worker { model, params });
    // The first line says where it listens (a caller that asked for port 0 reads it).
    println!(
        "serving {} on http://{addr} (POST /segment, GET /health)",
        front.name
    );
    std::io::stdout().flush()?;
    for stream in listener.incoming() {
        match stream {
            Ok(stream) => front.accept(stream, &jobs),
            Err(e) => {
                // Out of file descriptors, say: the next accept may work.
                eprintln!("accept: {e}");
                std::thread::sleep(Duration::from_millis(50));
            }
        }
    }
    Ok(())
}

/// Starts the thread that segments the jobs sent to the returned channel
/// in the order they come.
fn spawn_worker(worker: Worker) -> mpsc::Sender<Job> {
    let (tx, rx) = mpsc::channel::<Job>();
    std::thread::spawn(move || {
        for job in rx {
            let reply = worker.segment(&job.body, job.only).unwrap_or_else(|e| e);
            // The connection thread waits for it, unless it has gone.
            let _ = job.reply.send(reply);
        }
    });
    tx
}

/// The worker's answer to `body`, in turn.
fn queue(jobs: &mpsc::Sender<Job>, body: Vec<u8>, only: Option<Vec<usize>>) -> Reply {
    let (tx, rx) = mpsc::channel();
    let job = Job {
        body,
        only,
        reply: tx,
    };
    let stopped = || error(500, "the segmenting thread stopped");
    // The worker only stops if it panicked.
    match jobs.send(job) {
        Ok(()) => rx.recv().unwrap_or_else(|_| stopped()),
        Err(_) => stopped(),
    }
}

impl Front {
    /// Serves `stream` on a thread of its own, or answers 503 when
    /// [`MAX_CONNECTIONS`] are open.
    fn accept(self: &Arc<Self>, stream: TcpStream, jobs: &mpsc::Sender<Job>) {
        if self.open.fetch_add(1, Ordering::SeqCst) >= MAX_CONNECTIONS {
            self.open.fetch_sub(1, Ordering::SeqCst);
            let msg = format!("busy: {MAX_CONNECTIONS} connections open, try again");
            eprintln!("refused a connection: {msg}");
            let (status, body) = error(503, msg);
            // On a thread of its own too: the answer drains the request.
            std::thread::spawn(move || http::respond(stream, status, &body.to_string(), true));
            return;
        }
        let (front, jobs) = (self.clone(), jobs.clone());
        std::thread::spawn(move || {
            front.serve(stream, &jobs);
            front.open.fetch_sub(1, Ordering::SeqCst);
        });
    }

    /// Reads one request, answers it, logs it on stderr.
    fn serve(&self, mut stream: TcpStream, jobs: &mpsc::Sender<Job>) {
        let t0 = Instant::now();
        let deadline = t0 + self.timeout;
        let (what, outcome) = match http::read_head(&mut stream, deadline) {
            Ok(head) => (
                format!("{} {}", head.method, head.target),
                self.answer(&mut stream, head, deadline, jobs),
            ),
            Err(failed) => ("(unread request)".to_string(), Err(failed)),
        };
        let ((status, body), unread) = match outcome {
            Ok(reply) => (reply, false),
            Err(Failed::Answer(status, msg)) => (error(status, msg), true),
            Err(Failed::Gone) => return eprintln!("{what}: the client hung up"),
        };
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        eprintln!("{what} {status} {ms:.0} ms");
        http::respond(stream, status, &body.to_string(), unread);
    }

    /// The answer to the request `head` begins; `Err` for the requests
    /// whose body is left unread (and for a client that hung up).
    fn answer(
        &self,
        stream: &mut TcpStream,
        head: Head,
        deadline: Instant,
        jobs: &mpsc::Sender<Job>,
    ) -> Result<Reply, Failed> {
        let (path, query) = head.target.split_once('?').unwrap_or((&head.target, ""));
        match (path, head.method.as_str()) {
            ("/health", "GET") => Ok((200, self.health())),
            ("/segment", "POST") => {
                let only = self.objects_of(query).map_err(|m| Failed::Answer(400, m))?;
                if head.length > self.max_bytes {
                    let mib = self.max_bytes >> 20;
                    let msg = format!("image over {mib} MiB (--max-mib)");
                    return Err(Failed::Answer(413, msg));
                }
                self.pending.fetch_add(1, Ordering::SeqCst);
                let reply =
                    http::read_body(stream, head, deadline).map(|body| queue(jobs, body, only));
                self.pending.fetch_sub(1, Ordering::SeqCst);
                reply
            }
            ("/health" | "/segment", method) => Err(Failed::Answer(
                405,
                format!("{method} {path}: method not allowed"),
            )),
            _ => Err(Failed::Answer(
                404,
                format!("{path}: no such endpoint (POST /segment, GET /health)"),
            )),
        }
    }

    fn health(&self) -> Value {
        let names: Vec<&str> = self.info.classes.iter().map(|c| c.name.as_str()).collect();
        let pending = self.pending.load(Ordering::SeqCst);
        json!({ "status": "ok", "model": self.name, "objects": names, "pending": pending })
    }

    /// The class indices of the query's `objects` (else the service's own).
    /// (An error: the 400 answer's message.)
    fn objects_of(&self, query: &str) -> Result<Option<Vec<usize>>, String> {
        let mut chosen = self.only.clone();
        for pair in query.split('&').filter(|p| !p.is_empty()) {
            let (key, value) = pair.split_once('=').unwrap_or((pair, ""));
            if key != "objects" {
                return Err(format!(
                    "unknown query parameter '{key}' (objects=NAME,...)"
                ));
            }
            let names: Vec<String> = percent_decode(value)
                .split(',')
                .filter(|n| !n.is_empty())
                .map(String::from)
                .collect();
            chosen = only(&self.info, &names).map_err(|e| format!("objects: {e}"))?;
        }
        Ok(chosen)
    }
}

impl Worker {
    fn segment(&self, body: &[u8], only: Option<Vec<usize>>) -> Result<Reply, Reply> {
        if body.is_empty() {
            return Err(error(
                400,
                "request body: no image (POST the image file itself)",
            ));
        }
        let img = decode_gray(body).map_err(|e| error(400, format!("request body: {e}")))?;
        let seg = segment(&self.model, &img, &self.params, only.as_deref());
        let order = seg.best_first();
        let found: Vec<Found> = order
            .iter()
            .filter_map(|&i| {
                let inst = &seg.instances[i];
                let bb = inst.mask.bbox()?;
                let (pick, depth) = inst.mask.deepest_point()?;
                let class = self
                    .model
                    .info
                    .classes
                    .iter()
                    .find(|c| c.id == inst.class)?;
                Some(Found {
                    object: &class.name,
                    category_id: inst.class,
                    score: inst.score,
                    bbox: [bb.x0, bb.y0, bb.w, bb.h],
                    area: inst.mask.area(),
                    pick: [pick.0, pick.1],
                    pick_depth: depth,
                    segmentation: mask_to_json(&inst.mask),
                    parts: inst.parts.iter().map(|&p| seg.detections[p].rbox).collect(),
                })
            })
            .collect();
        let t = seg.timings;
        Ok((
            200,
            json!({
                "width": img.width(),
                "height": img.height(),
                "instances": found,
                "timings_ms": {
                    "network": t.network * 1e3,
                    "paste": t.paste * 1e3,
                    "aggregate": t.aggregate * 1e3,
                },
            }),
        ))
    }
}

/// `%XX` escapes and `+` decoded (a query value); a malformed escape stays as it is.
fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let hex = b
            .get(i + 1..i + 3)
            .and_then(|h| std::str::from_utf8(h).ok())
            .and_then(|h| u8::from_str_radix(h, 16).ok());
        match (b[i], hex) {
            (b'%', Some(v)) => {
                out.push(v);
                i += 3;
            }
            (b'+', _) => {
                out.push(b' ');
                i += 1;
            }
            (c, _) => {
                out.push(c);
                i += 1;
            }
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

#[cfg(test)]
mod tests {
    use super::percent_decode;

    #[test]
    fn query_values_are_percent_decoded() {
        assert_eq!(percent_decode("valve%2Cwrench"), "valve,wrench");
        assert_eq!(percent_decode("t-screw,l-connector"), "t-screw,l-connector");
        assert_eq!(percent_decode("a+b%zz%4"), "a b%zz%4");
    }
}
