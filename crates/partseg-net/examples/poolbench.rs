//! Times `RoiAlignRotated::pool_cpu` on a dense scene's load: 1 500 boxes
//! pooled to 7×7 from a 64-channel stride-4 map of a 640×480 image.
//! `cargo run --release -p partseg-net --example poolbench`.

use burn::tensor::{Tensor, TensorData};
use partseg_core::bench::median_secs;
use partseg_net::roi_align::{CpuMap, RoiAlignRotated};
use partseg_net::Device;
use rand::{Rng, SeedableRng};

fn main() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let (c, h, w) = (64, 120, 160);
    let v: Vec<f32> = (0..c * h * w).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let map = CpuMap::new(&Tensor::<4>::from_data(
        TensorData::new(v, [1, c, h, w]),
        &Device::flex(),
    ));
    let boxes: Vec<[f64; 5]> = (0..1500)
        .map(|_| {
            [
                rng.gen_range(0.0..640.0),
                rng.gen_range(0.0..480.0),
                rng.gen_range(15.0..120.0),
                rng.gen_range(10.0..40.0),
                rng.gen_range(-90.0..90.0),
            ]
        })
        .collect();
    let op = RoiAlignRotated {
        size: 7,
        sampling: 2,
    };
    let sum: f64 = op
        .pool_cpu(&map, &boxes, 4.0)
        .iter()
        .map(|&x| x as f64)
        .sum();
    let t = median_secs(15, || {
        std::hint::black_box(op.pool_cpu(&map, &boxes, 4.0));
    });
    println!(
        "pool_cpu, 1500 boxes, 7x7, 64 channels: {:.1} ms (median of 15; checksum {sum:.4})",
        t * 1e3
    );
}
