//! The convolution forward pass and weight gradient of the patched
//! burn-flex (`vendor/burn-flex/PATCHED.md`) against the definitions,
//! summed by plain loops: strides, paddings (one asymmetric), dilations,
//! groups, kernels of several shapes, and batches whose GEMM tiles span
//! images.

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

/// The input tap under output (oy, ox) and kernel tap (ky, kx), if inside.
fn tap(c: &Case, (oy, ox): (usize, usize), (ky, kx): (usize, usize)) -> Option<(usize, usize)> {
    let iy = (oy * c.stride + ky * c.dilation) as isize - c.pad[0] as isize;
    let ix = (ox * c.stride + kx * c.dilation) as isize - c.pad[1] as isize;
    let inside = iy >= 0 && ix >= 0 && (iy as usize) < c.hw[0] && (ix as usize) < c.hw[1];
    inside.then_some((iy as usize, ix as usize))
}

/// Y[b][co][oy][ox] = bias[co] + Σ_ci,ky,kx W[co][ci][ky][kx] · X[b][g·cin_g + ci][iy][ix].
fn forward_reference(c: &Case, x: &[f32], w: &[f32], bias: &[f32], out: [usize; 2]) -> Vec<f32> {
    let (cin_g, cout_g) = (c.cin / c.groups, c.cout / c.groups);
    let [h, wd] = c.hw;
    let [kh, kw] = c.kernel;
    let mut y = Vec::with_capacity(c.batch * c.cout * out[0] * out[1]);
    for b in 0..c.batch {
        for co in 0..c.cout {
            let g = co / cout_g;
            for oy in 0..out[0] {
                for ox in 0..out[1] {
                    let mut s = bias[co] as f64;
                    for ci in 0..cin_g {
                        for ky in 0..kh {
                            for kx in 0..kw {
                                let Some((iy, ix)) = tap(c, (oy, ox), (ky, kx)) else {
                                    continue;
                                };
                                let xv = x[((b * c.cin + g * cin_g + ci) * h + iy) * wd + ix];
                                let wv = w[((co * cin_g + ci) * kh + ky) * kw + kx];
                                s += xv as f64 * wv as f64;
                            }
                        }
                    }
                    y.push(s as f32);
                }
            }
        }
    }
    y
}

/// dW[co][ci][ky][kx] = Σ_b,oy,ox dY[b][co][oy][ox] · X[b][g·cin_g + ci][iy][ix]
/// with iy = oy·s + ky·d − top, ix = ox·s + kx·d − left (0 outside X).
fn weight_grad_reference(c: &Case, x: &[f32], dy: &[f32], out: [usize; 2]) -> Vec<f32> {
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
                                let Some((iy, ix)) = tap(c, (oy, ox), (ky, kx)) else {
                                    continue;
                                };
                                let xv = x[((b * c.cin + g * cin_g + ci) * h + iy) * w + ix];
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

/// dX[b][g·cin_g + ci][iy][ix] = Σ dY[b][co][oy][ox] · W[co][ci][ky][kx] over
/// the co of group g and the (oy, ox, ky, kx) whose tap is (iy, ix).
fn x_grad_reference(c: &Case, w: &[f32], dy: &[f32], out: [usize; 2]) -> Vec<f32> {
    let (cin_g, cout_g) = (c.cin / c.groups, c.cout / c.groups);
    let [h, wd] = c.hw;
    let [kh, kw] = c.kernel;
    let mut dx = vec![0.0f64; c.batch * c.cin * h * wd];
    for b in 0..c.batch {
        for co in 0..c.cout {
            let g = co / cout_g;
            for oy in 0..out[0] {
                for ox in 0..out[1] {
                    let gv = dy[((b * c.cout + co) * out[0] + oy) * out[1] + ox] as f64;
                    for ci in 0..cin_g {
                        for ky in 0..kh {
                            for kx in 0..kw {
                                if let Some((iy, ix)) = tap(c, (oy, ox), (ky, kx)) {
                                    let wv = w[((co * cin_g + ci) * kh + ky) * kw + kx] as f64;
                                    dx[((b * c.cin + g * cin_g + ci) * h + iy) * wd + ix] +=
                                        wv * gv;
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    dx.into_iter().map(|v| v as f32).collect()
}

/// Asserts `got` equals `want` to within float rounding of its scale.
fn assert_close(got: &[f32], want: &[f32], what: &str) {
    let scale = want.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    let err = got
        .iter()
        .zip(want)
        .fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
    assert_eq!(got.len(), want.len(), "{what}");
    assert!(
        err <= 1e-5 * scale.max(1.0),
        "{what}: max error {err} (scale {scale})"
    );
}

#[test]
fn conv_forward_and_gradients_are_the_definitions() {
    // flex keeps its own paths for 1×1 kernels, depthwise convolutions and
    // ≤ 4 input channels; the rest run the patch's GEMMs. The input
    // gradient is the patch's flipped-kernel convolution at stride 1 (with
    // padding ≤ the kernel's reach) and flex's transposed convolution
    // otherwise.
    #[rustfmt::skip]
    let cases = [
        // The backbone's shapes at batch 1.
        Case { batch: 1, cin: 16, cout: 16, hw: [32, 32], kernel: [3, 3], stride: 1, pad: [1; 4], dilation: 1, groups: 1 },
        Case { batch: 1, cin: 1, cout: 16, hw: [33, 30], kernel: [3, 3], stride: 2, pad: [1; 4], dilation: 1, groups: 1 },
        Case { batch: 1, cin: 16, cout: 24, hw: [33, 30], kernel: [3, 3], stride: 2, pad: [1; 4], dilation: 1, groups: 1 },
        Case { batch: 1, cin: 8, cout: 24, hw: [20, 17], kernel: [1, 1], stride: 1, pad: [0; 4], dilation: 1, groups: 1 },
        // A batch of small maps (RoI heads): 3 · 30² = 2700 positions, so
        // GEMM tiles (2048 positions for the gradient, 512 for the
        // forward pass) span images.
        Case { batch: 3, cin: 6, cout: 5, hw: [30, 30], kernel: [3, 3], stride: 1, pad: [1; 4], dilation: 1, groups: 1 },
        Case { batch: 7, cin: 12, cout: 8, hw: [14, 14], kernel: [3, 3], stride: 1, pad: [1; 4], dilation: 1, groups: 1 },
        // Unusual geometry.
        Case { batch: 2, cin: 8, cout: 6, hw: [19, 23], kernel: [5, 3], stride: 3, pad: [2, 0, 1, 2], dilation: 1, groups: 1 },
        Case { batch: 2, cin: 6, cout: 4, hw: [21, 18], kernel: [3, 3], stride: 1, pad: [2; 4], dilation: 2, groups: 2 },
        Case { batch: 2, cin: 10, cout: 6, hw: [9, 11], kernel: [3, 2], stride: 2, pad: [0, 1, 0, 1], dilation: 1, groups: 2 },
        Case { batch: 1, cin: 3, cout: 3, hw: [5, 5], kernel: [5, 5], stride: 1, pad: [0; 4], dilation: 1, groups: 3 },
        Case { batch: 2, cin: 6, cout: 8, hw: [12, 10], kernel: [3, 5], stride: 1, pad: [1, 2, 0, 3], dilation: 1, groups: 1 },
        // Padding beyond the kernel's reach: the transposed convolution.
        Case { batch: 1, cin: 6, cout: 5, hw: [7, 8], kernel: [3, 3], stride: 1, pad: [3; 4], dilation: 1, groups: 1 },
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
        )
        .require_grad();
        let y = conv.forward(x.clone());
        let [_, _, ho, wo] = y.dims();
        let (w, bias) = (
            data(conv.weight.val().inner()),
            data(
                conv.bias
                    .as_ref()
                    .expect("a bias")
                    .val()
                    .inner()
                    .unsqueeze(),
            ),
        );
        let want = forward_reference(c, &data(x.clone().inner()), &w, &bias, [ho, wo]);
        assert_close(
            &data(y.clone().inner()),
            &want,
            &format!("case {n}, forward"),
        );
        let dy = Tensor::<4>::random(y.dims(), Distribution::Normal(0.0, 1.0), &device);
        let grads = (y * dy.clone()).sum().backward();
        let got = data(conv.weight.grad(&grads).expect("a weight gradient"));
        let dy = data(dy.inner());
        let want = weight_grad_reference(c, &data(x.clone().inner()), &dy, [ho, wo]);
        assert_close(&got, &want, &format!("case {n}, weight gradient"));
        let got = data(x.grad(&grads).expect("an input gradient"));
        let want = x_grad_reference(c, &w, &dy, [ho, wo]);
        assert_close(&got, &want, &format!("case {n}, input gradient"));
    }
}
