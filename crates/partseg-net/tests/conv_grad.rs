//! The convolution weight gradient of the patched burn-flex
//! (`vendor/burn-flex/PATCHED.md`) against the definition, summed by plain
//! loops: strides, paddings (one asymmetric), dilations, groups, kernels
//! of several shapes, and batches whose GEMM tiles span images.

use burn::module::Module;
use burn::nn::conv::Conv2dConfig;
use burn::nn::PaddingConfig2d;
use burn::tensor::{Distribution, Tensor};
use partseg_net::Device;

struct Case {
    batch: usize,
    cin: usize,
    cout: usize,
    hw: [usize; 2],
    kernel: [usize; 2],
    stride: usize,
    /// top, left, bottom, right
    pad: [usize; 4],
    dilation: usize,
    groups: usize,
}

fn data(t: Tensor<4>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .expect("f32 data")
}

/// dW[co][ci][ky][kx] = Σ_b,oy,ox dY[b][co][oy][ox] · X[b][g·cin_g + ci][iy][ix]
/// with iy = oy·s + ky·d − top, ix = ox·s + kx·d − left (0 outside X).
fn reference(c: &Case, x: &[f32], dy: &[f32], out: [usize; 2]) -> Vec<f32> {
    let (cin_g, cout_g) = (c.cin / c.groups, c.cout / c.groups);
    let [h, w] = c.hw;
    let [kh, kw] = c.kernel;
    let mut dw = vec![0.0f64; c.cout * cin_g * kh * kw];
    for co in 0..c.cout {
        let g = co / cout_g;
        for ci in 0..cin_g {
            for ky in 0..kh {
                for kx in 0..kw {
                    let mut s = 0.0f64;
                    for b in 0..c.batch {
                        for oy in 0..out[0] {
                            for ox in 0..out[1] {
                                let iy =
                                    (oy * c.stride + ky * c.dilation) as isize - c.pad[0] as isize;
                                let ix =
                                    (ox * c.stride + kx * c.dilation) as isize - c.pad[1] as isize;
                                if iy < 0 || ix < 0 || iy as usize >= h || ix as usize >= w {
                                    continue;
                                }
                                let xv = x[((b * c.cin + g * cin_g + ci) * h + iy as usize) * w
                                    + ix as usize];
                                let gv = dy[((b * c.cout + co) * out[0] + oy) * out[1] + ox];
                                s += xv as f64 * gv as f64;
                            }
                        }
                    }
                    dw[((co * cin_g + ci) * kh + ky) * kw + kx] = s;
                }
            }
        }
    }
    dw.into_iter().map(|v| v as f32).collect()
}

#[test]
fn conv_weight_gradient_is_the_definition() {
    #[rustfmt::skip]
    let cases = [
        // The backbone's shapes at batch 1.
        Case { batch: 1, cin: 16, cout: 16, hw: [32, 32], kernel: [3, 3], stride: 1, pad: [1; 4], dilation: 1, groups: 1 },
        Case { batch: 1, cin: 1, cout: 16, hw: [33, 30], kernel: [3, 3], stride: 2, pad: [1; 4], dilation: 1, groups: 1 },
        Case { batch: 1, cin: 8, cout: 24, hw: [20, 17], kernel: [1, 1], stride: 1, pad: [0; 4], dilation: 1, groups: 1 },
        // A batch of small maps (RoI heads): 3 · 30² = 2700 positions, so
        // GEMM tiles of 2048 span two images.
        Case { batch: 3, cin: 6, cout: 5, hw: [30, 30], kernel: [3, 3], stride: 1, pad: [1; 4], dilation: 1, groups: 1 },
        // Unusual geometry.
        Case { batch: 2, cin: 4, cout: 6, hw: [19, 23], kernel: [5, 3], stride: 3, pad: [2, 0, 1, 2], dilation: 1, groups: 1 },
        Case { batch: 2, cin: 6, cout: 4, hw: [21, 18], kernel: [3, 3], stride: 1, pad: [2; 4], dilation: 2, groups: 2 },
        Case { batch: 1, cin: 3, cout: 3, hw: [5, 5], kernel: [5, 5], stride: 1, pad: [0; 4], dilation: 1, groups: 3 },
    ];
    let device = Device::flex().autodiff();
    for (n, c) in cases.iter().enumerate() {
        let conv = Conv2dConfig::new([c.cin, c.cout], c.kernel)
            .with_stride([c.stride; 2])
            .with_dilation([c.dilation; 2])
            .with_groups(c.groups)
            .with_padding(PaddingConfig2d::Explicit(
                c.pad[0], c.pad[1], c.pad[2], c.pad[3],
            ))
            .init(&device);
        let x = Tensor::<4>::random(
            [c.batch, c.cin, c.hw[0], c.hw[1]],
            Distribution::Normal(0.0, 1.0),
            &device,
        );
        let y = conv.forward(x.clone());
        let [_, _, ho, wo] = y.dims();
        let dy = Tensor::<4>::random(y.dims(), Distribution::Normal(0.0, 1.0), &device);
        let grads = (y * dy.clone()).sum().backward();
        let got = data(conv.weight.grad(&grads).expect("a weight gradient"));
        let want = reference(c, &data(x.inner()), &data(dy.inner()), [ho, wo]);
        let scale = want.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        let err = got
            .iter()
            .zip(&want)
            .fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
        assert_eq!(got.len(), want.len(), "case {n}");
        assert!(
            err <= 1e-5 * scale.max(1.0),
            "case {n}: max error {err} (scale {scale})"
        );
        let _ = conv.valid();
    }
}
