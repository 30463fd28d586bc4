//! Times rotated NMS (IoU 0.7) on an RPN level's load: 4 000 boxes in
//! clusters of ~25 around 160 parts of a 640×480 scene, 20–140 px long.
//! `cargo run --release -p partseg-core --example nmsbench`.

use partseg_core::bench::median_secs;
use partseg_core::rbox::{nms, RBox};
use rand::{Rng, SeedableRng};

fn main() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let parts: Vec<RBox> = (0..160)
        .map(|_| {
            RBox::new(
                rng.gen_range(0.0..640.0),
                rng.gen_range(0.0..480.0),
                rng.gen_range(20.0..140.0),
                rng.gen_range(10.0..30.0),
                rng.gen_range(-90.0..90.0),
            )
        })
        .collect();
    let boxes: Vec<RBox> = (0..4000)
        .map(|_| {
            let p = parts[rng.gen_range(0..parts.len())];
            let j = |s: f64, rng: &mut rand_chacha::ChaCha8Rng| rng.gen_range(-s..s);
            RBox::new(
                p.cx + j(0.1 * p.w, &mut rng),
                p.cy + j(0.1 * p.w, &mut rng),
                p.w * (1.0 + j(0.2, &mut rng)),
                p.h * (1.0 + j(0.2, &mut rng)),
                p.angle + j(8.0, &mut rng),
            )
        })
        .collect();
    let scores: Vec<f64> = (0..boxes.len()).map(|_| rng.gen()).collect();
    let kept = nms(&boxes, &scores, 0.7, usize::MAX);
    let t = median_secs(15, || {
        std::hint::black_box(nms(&boxes, &scores, 0.7, usize::MAX));
    });
    println!(
        "nms 0.7, {} boxes: {:.1} ms, {} kept (median of 15)",
        boxes.len(),
        t * 1e3,
        kept.len()
    );
}
