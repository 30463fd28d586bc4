//! `partseg serve`: a model behind HTTP, for a robot cell's controller.
//! Requests are answered one at a time: the network already uses every core.
//!
//! - `GET /health` → `{"status": "ok", "model": …, "objects": [names]}`.
//! - `POST /segment[?objects=a,b]`, the body an image file (PNG, JPEG, BMP,
//!   TIFF; colour is converted) → `{"width", "height", "instances",
//!   "timings_ms"}`, the instances best first, each with its `object`,
//!   `category_id`, `score`, `bbox` `[x, y, w, h]`, `area`, `pick` `[x, y]`
//!   and `pick_depth` (the mask's deepest pixel and its distance to the
//!   edge, [`partseg_core::mask::Mask::deepest_point`]: where a suction cup
//!   finds the most material), `segmentation` (COCO RLE) and `parts` (their
//!   rotated boxes). `objects` replaces `--objects` for that request.
//! - Anything else: `{"error": "…"}` with 400 (an image that does not
//!   decode, a bad query), 404, 405 or 413 (an image over `--max-mib`).
//!
//! Its instances are `partseg segment`'s for the same image and settings.

use super::segment::{only, Settings};
use anyhow::{anyhow, Result};
use partseg_core::aggregate::Params;
use partseg_core::coco::RleJson;
use partseg_core::fsio::decode_gray;
use partseg_core::rbox::RBox;
use partseg_core::rle::mask_to_json;
use partseg_net::checkpoint::{self, Model};
use partseg_net::infer::segment;
use serde::Serialize;
use serde_json::{json, Value};
use std::io::{Read, Write};
use std::path::PathBuf;
use std::time::Instant;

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

/// What every request is answered from.
struct Service {
    model: Model,
    name: String,
    params: Params,
    only: Option<Vec<usize>>,
    max_bytes: usize,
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
    let server = tiny_http::Server::http(&args.addr)
        .map_err(|e| anyhow!("{}: cannot listen: {e}", args.addr))?;
    let addr = server
        .server_addr()
        .to_ip()
        .map_or(args.addr.clone(), |a| a.to_string());
    let service = Service {
        model,
        name: args.model.display().to_string(),
        params,
        only,
        max_bytes: args.max_mib.saturating_mul(1 << 20),
    };
    // The first line says where it listens (a caller that asked for port 0 reads it).
    println!(
        "serving {} on http://{addr} (POST /segment, GET /health)",
        service.name
    );
    std::io::stdout().flush()?;
    for mut req in server.incoming_requests() {
        let t0 = Instant::now();
        let (status, body) = service.answer(&mut req);
        eprintln!(
            "{} {} {status} {:.0} ms",
            req.method(),
            req.url(),
            t0.elapsed().as_secs_f64() * 1e3
        );
        let header = tiny_http::Header::from_bytes("Content-Type", "application/json")
            .map_err(|_| anyhow!("Content-Type header"))?;
        let response = tiny_http::Response::from_string(body.to_string())
            .with_status_code(status)
            .with_header(header);
        // A client that hung up has no answer to take.
        let _ = req.respond(response);
    }
    Ok(())
}

impl Service {
    fn answer(&self, req: &mut tiny_http::Request) -> Reply {
        let url = req.url().to_string();
        let (path, query) = url.split_once('?').unwrap_or((&url, ""));
        let get = *req.method() == tiny_http::Method::Get;
        let post = *req.method() == tiny_http::Method::Post;
        match path {
            "/health" if get => (200, self.health()),
            "/segment" if post => self
                .objects_of(query)
                .and_then(|only| self.segment(&self.read_body(req)?, only))
                .unwrap_or_else(|e| e),
            "/health" | "/segment" => {
                error(405, format!("{} {path}: method not allowed", req.method()))
            }
            _ => error(
                404,
                format!("{path}: no such endpoint (POST /segment, GET /health)"),
            ),
        }
    }

    fn health(&self) -> Value {
        let names: Vec<&str> = self
            .model
            .info
            .classes
            .iter()
            .map(|c| c.name.as_str())
            .collect();
        json!({ "status": "ok", "model": self.name, "objects": names })
    }

    /// The class indices of the query's `objects` (else the service's own).
    fn objects_of(&self, query: &str) -> Result<Option<Vec<usize>>, Reply> {
        let mut chosen = self.only.clone();
        for pair in query.split('&').filter(|p| !p.is_empty()) {
            let (key, value) = pair.split_once('=').unwrap_or((pair, ""));
            if key != "objects" {
                return Err(error(
                    400,
                    format!("unknown query parameter '{key}' (objects=NAME,...)"),
                ));
            }
            let names: Vec<String> = percent_decode(value)
                .split(',')
                .filter(|n| !n.is_empty())
                .map(String::from)
                .collect();
            chosen =
                only(&self.model.info, &names).map_err(|e| error(400, format!("objects: {e}")))?;
        }
        Ok(chosen)
    }

    fn read_body(&self, req: &mut tiny_http::Request) -> Result<Vec<u8>, Reply> {
        let too_big = || {
            error(
                413,
                format!("image over {} MiB (--max-mib)", self.max_bytes >> 20),
            )
        };
        if req.body_length().is_some_and(|n| n > self.max_bytes) {
            return Err(too_big());
        }
        let mut body = Vec::new();
        req.as_reader()
            .take(self.max_bytes as u64 + 1)
            .read_to_end(&mut body)
            .map_err(|e| error(400, format!("request body: {e}")))?;
        if body.len() > self.max_bytes {
            return Err(too_big());
        }
        Ok(body)
    }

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
