//! Rotated RoIAlign as one autodiff operation on burn's flex backend, with
//! a hand-written forward and backward on the CPU.
//!
//! Why: the tensor-op pooling ([`RoiAlignRotated::pool_tensor`]) gathers
//! every bilinear corner of every sample as a row of C values, 16 rows a
//! bin, and its gradient allocates, fills and scatters a tensor of the
//! same size. At 256 RoIs a crop that pooling and its gradient were about
//! a quarter of a training step (`perf` on `partseg train`). Here the
//! forward is [`RoiAlignRotated::pool_cpu`] and the backward adds each
//! bin's gradient into a channels-last copy of the map, one per thread:
//! nothing of the size of all taps is ever built.

use super::{CpuMap, RoiAlignRotated};
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::NoCheckpointing;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{unary, Backward, Ops, OpsKind};
use burn::backend::autodiff::Autodiff;
use burn::backend::flex::FlexTensor;
use burn::backend::Flex;
use burn::tensor::{Tensor, TensorData};
use rayon::prelude::*;
use std::sync::Arc;

/// What the backward pass needs: the geometry and the map's size.
#[derive(Clone, Debug)]
struct PoolState {
    op: RoiAlignRotated,
    boxes: Arc<Vec<[f64; 5]>>,
    stride: f64,
    dims: [usize; 3],
}

#[derive(Debug)]
struct PoolBackward;

impl Backward<Flex, 1> for PoolBackward {
    type State = PoolState;

    fn backward(self, ops: Ops<PoolState, 1>, grads: &mut Gradients, _: &mut Checkpointer) {
        let s = ops.state;
        unary::<Flex, _>(ops.parents, ops.node, grads, |grad| {
            let [c, h, w] = s.dims;
            let g = grad
                .into_data()
                .convert::<f32>()
                .try_into_vec::<f32>()
                .expect("f32 gradient");
            let hwc = s.op.pool_backward_cpu(&s.boxes, s.stride, s.dims, &g);
            // Channels first again, by the backend's tiled copy (as
            // `CpuMap::new` lays them last).
            FlexTensor::from_data(TensorData::new(hwc, [1, h, w, c]))
                .permute(&[0, 3, 1, 2])
                .to_contiguous()
        });
    }
}

/// [`RoiAlignRotated::pool`] when `features` lives on autodiff flex;
/// `None` elsewhere (another backend, or no autodiff).
pub(super) fn pool(
    op: RoiAlignRotated,
    features: &Tensor<4>,
    boxes: &[[f64; 5]],
    stride: f64,
) -> Option<Tensor<4>> {
    let ad = features
        .clone()
        .try_into_primitive::<Autodiff<Flex>>()
        .ok()?;
    let [_, c, h, w] = features.dims();
    let map = CpuMap::new(&features.clone().detach());
    let out = op.pool_cpu(&map, boxes, stride);
    let out = FlexTensor::from_data(TensorData::new(out, [boxes.len(), c, op.size, op.size]));
    let out = match PoolBackward
        .prepare::<NoCheckpointing>([ad.node()])
        .compute_bound()
        .stateful()
    {
        OpsKind::Tracked(prep) => {
            let state = PoolState {
                op,
                boxes: Arc::new(boxes.to_vec()),
                stride,
                dims: [c, h, w],
            };
            prep.finish(state, out)
        }
        OpsKind::UnTracked(prep) => prep.finish(out),
    };
    Some(Tensor::from_primitive::<Autodiff<Flex>>(out))
}

impl RoiAlignRotated {
    /// The gradient of [`RoiAlignRotated::pool_cpu`] w.r.t. the map:
    /// `grad` is `[boxes, C, size, size]`, the result `[H, W, C]`
    /// (channels last, as [`CpuMap`]). Each thread adds its boxes' taps
    /// into a map of its own, and the maps are summed.
    fn pool_backward_cpu(
        &self,
        boxes: &[[f64; 5]],
        stride: f64,
        [c, h, w]: [usize; 3],
        grad: &[f32],
    ) -> Vec<f32> {
        let cells = self.size * self.size;
        let per_roi = c * cells;
        let chunk = boxes.len().div_ceil(rayon::current_num_threads()).max(1);
        boxes
            .par_chunks(chunk)
            .zip(grad.par_chunks(chunk * per_roi))
            .map(|(b, g)| self.backward_chunk(b, g, stride, [c, h, w]))
            .reduce_with(|mut a, b| {
                a.iter_mut().zip(&b).for_each(|(a, b)| *a += b);
                a
            })
            .unwrap_or_else(|| vec![0.0; h * w * c])
    }

    /// [`RoiAlignRotated::pool_backward_cpu`] of some boxes, channels last.
    fn backward_chunk(
        &self,
        boxes: &[[f64; 5]],
        grad: &[f32],
        stride: f64,
        [c, h, w]: [usize; 3],
    ) -> Vec<f32> {
        let cells = self.size * self.size;
        let per_bin = 4 * self.sampling * self.sampling;
        let mut acc = vec![0.0f32; h * w * c];
        let (mut idx, mut wts) = (Vec::new(), Vec::new());
        let mut bin_grad = vec![0.0f32; c];
        for (b, g) in boxes.iter().zip(grad.chunks_exact(c * cells)) {
            idx.clear();
            wts.clear();
            self.box_corners(b, stride, h, w, &mut idx, &mut wts);
            for cell in 0..cells {
                for (ch, v) in bin_grad.iter_mut().enumerate() {
                    *v = g[ch * cells + cell];
                }
                let taps = cell * per_bin..(cell + 1) * per_bin;
                for (&i, &wt) in idx[taps.clone()].iter().zip(&wts[taps]) {
                    if wt != 0.0 {
                        let dst = &mut acc[i as usize * c..][..c];
                        dst.iter_mut()
                            .zip(&bin_grad)
                            .for_each(|(d, &v)| *d += wt * v);
                    }
                }
            }
        }
        acc
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Device;

    fn vals(t: Tensor<4>) -> Vec<f32> {
        t.into_data().convert::<f32>().try_to_vec::<f32>().unwrap()
    }

    /// The flex operation against the tensor-op pooling on random boxes,
    /// some beyond the map: the same values, and the same gradient of a
    /// weighted sum of the output w.r.t. the map.
    #[test]
    fn flex_pooling_and_its_gradient_equal_the_tensor_ops() {
        let (c, h, w) = (19, 11, 14);
        let (v, boxes) = crate::roi_align::tests::random_map_and_boxes(9, [c, h, w], 9);
        let op = RoiAlignRotated {
            size: 3,
            sampling: 2,
        };
        let d = Device::flex().autodiff();
        let n = boxes.len() * c * 9;
        let weights: Vec<f32> = (0..n)
            .map(|k| ((k * 7919) % 201) as f32 / 100.0 - 1.0)
            .collect();
        let run = |fused: bool| {
            let f =
                Tensor::<4>::from_data(TensorData::new(v.clone(), [1, c, h, w]), &d).require_grad();
            let out = if fused {
                pool(op, &f, &boxes, 4.0).expect("autodiff flex")
            } else {
                op.pool_tensor(f.clone(), &boxes, 4.0)
            };
            let values = vals(out.clone());
            let wt = Tensor::<1>::from_data(TensorData::new(weights.clone(), [n]), &d);
            let grads = (out.reshape([n]) * wt).sum().backward();
            let g = f
                .grad(&grads)
                .unwrap()
                .into_data()
                .try_to_vec::<f32>()
                .unwrap();
            (values, g)
        };
        let ((v1, g1), (v2, g2)) = (run(true), run(false));
        assert_eq!((v1.len(), g1.len()), (v2.len(), g2.len()));
        for (a, b) in v1.iter().zip(&v2).chain(g1.iter().zip(&g2)) {
            assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        }
        assert!(g1.iter().filter(|g| g.abs() > 1e-6).count() > 100);
    }

    #[test]
    fn plain_flex_tensors_take_the_tensor_ops() {
        let f = Tensor::<4>::zeros([1, 2, 4, 4], &Device::flex());
        let op = RoiAlignRotated {
            size: 2,
            sampling: 1,
        };
        assert!(pool(op, &f, &[[2.0, 2.0, 2.0, 2.0, 0.0]], 1.0).is_none());
    }
}
