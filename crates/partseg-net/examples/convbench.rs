//! Times a 3×3 convolution's forward pass and its weight gradient on the
//! backbone's training shapes (batch 1, as each training thread runs) and
//! the mask head's (a batch of 14×14 RoIs): the backend's gradient (an
//! autodiff backward pass less the forward pass) against burn-backend's
//! default formula (a convolution by the output gradient) in the same
//! process. The forward column compares across builds (the patched
//! burn-flex against upstream's).
//! `cargo run --release -p partseg-net --example convbench`.

use burn::module::Module;
use burn::nn::conv::Conv2dConfig;
use burn::nn::PaddingConfig2d;
use burn::tensor::module::conv2d;
use burn::tensor::ops::ConvOptions;
use burn::tensor::{Distribution, Tensor};
use partseg_core::bench::{median_secs, print_table};
use partseg_net::Device;

const REPS: usize = 9;

fn main() {
    let dev = Device::flex();
    let ad = dev.clone().autodiff();
    let mut rows = Vec::new();
    for &(n, cin, cout, hw, stride) in &[
        (1, 16, 16, 128, 1),
        (1, 16, 32, 128, 2),
        (1, 32, 32, 64, 1),
        (1, 64, 64, 64, 1),
        (1, 64, 64, 32, 1),
        (1, 64, 96, 32, 2),
        (1, 96, 96, 16, 1),
        (160, 64, 32, 14, 1),
        (160, 32, 32, 14, 1),
    ] {
        let conv = Conv2dConfig::new([cin, cout], [3, 3])
            .with_stride([stride, stride])
            .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
            .init(&ad);
        let x = Tensor::<4>::random([n, cin, hw, hw], Distribution::Normal(0.0, 1.0), &dev);
        let ho = (hw - 1) / stride + 1;
        let gy = Tensor::<4>::random([n, cout, ho, ho], Distribution::Normal(0.0, 1.0), &dev);
        let (xa, gya) = (
            Tensor::from_inner(x.clone()),
            Tensor::from_inner(gy.clone()),
        );
        let grad = || {
            let g = (conv.forward(xa.clone()) * gya.clone()).sum().backward();
            conv.weight.grad(&g).expect("weight gradient")
        };
        // burn-backend's default: conv2d(xᵀ, dyᵀ) with stride and dilation swapped.
        let reference = || {
            conv2d(
                x.clone().swap_dims(0, 1),
                gy.clone().swap_dims(0, 1),
                None,
                ConvOptions::new([1, 1], [1, 1], [stride, stride], 1),
            )
            .swap_dims(0, 1)
            .slice([0..cout, 0..cin, 0..3, 0..3])
        };
        let diff = (grad() - reference()).abs().max().into_scalar::<f32>()
            / reference().abs().max().into_scalar::<f32>();
        let inner = conv.valid();
        let t_fwd = median_secs(REPS, || {
            std::hint::black_box(inner.forward(x.clone()).into_data());
        });
        let t_grad = median_secs(REPS, || {
            std::hint::black_box(grad().into_data());
        });
        let t_ref = median_secs(REPS, || {
            std::hint::black_box(reference().into_data());
        });
        rows.push(vec![
            format!("{n}×{cin}->{cout} {hw}² s{stride}"),
            format!("{:.2}", t_fwd * 1e3),
            format!("{:.2}", (t_grad - t_fwd) * 1e3),
            format!("{:.2}", t_ref * 1e3),
            format!("{:.2}", t_ref / (t_grad - t_fwd)),
            format!("{diff:.1e}"),
        ]);
    }
    print_table(
        &[
            "conv",
            "forward ms",
            "weight grad ms",
            "default formula ms",
            "default / ours",
            "rel. diff",
        ],
        &rows,
    );
}
