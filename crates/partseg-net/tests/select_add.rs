//! The patched burn-flex `select_assign` (`vendor/burn-flex/PATCHED.md`: every
//! rank as whole rows) against its definition by plain loops, on every
//! dimension of 1-, 2-, 3- and 4-D tensors, with repeated indices, in place
//! and on a shared buffer. `select`'s gradient is this `select_add`, so the
//! RoI features' gradients in training ride on it.

use burn::tensor::{Distribution, IndexingUpdateOp, Int, Tensor, TensorData};
use partseg_net::Device;

/// Row-major flat index of `coord` in `shape`.
fn flat(shape: &[usize], coord: &[usize]) -> usize {
    coord.iter().zip(shape).fold(0, |a, (&c, &s)| a * s + c)
}

/// Every coordinate of `shape`, row-major.
fn coords(shape: &[usize]) -> Vec<Vec<usize>> {
    let n: usize = shape.iter().product();
    (0..n)
        .map(|mut i| {
            let mut c = vec![0; shape.len()];
            for d in (0..shape.len()).rev() {
                c[d] = i % shape[d];
                i /= shape[d];
            }
            c
        })
        .collect()
}

fn vec_of<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .expect("f32 data")
}

/// `select_assign(dim, idx, values, op)` against loops; `shared` keeps a
/// second handle on the target so the op cannot write in place.
fn check<const D: usize>(
    shape: [usize; D],
    dim: usize,
    idx: &[i64],
    op: IndexingUpdateOp,
    shared: bool,
) {
    let dev = Device::flex();
    let target = Tensor::<D>::random(shape, Distribution::Uniform(-1.0, 1.0), &dev);
    let mut vshape = shape;
    vshape[dim] = idx.len();
    let values = Tensor::<D>::random(vshape, Distribution::Uniform(-1.0, 1.0), &dev);
    let (t, v) = (vec_of(target.clone()), vec_of(values.clone()));
    let indices = Tensor::<1, Int>::from_data(TensorData::new(idx.to_vec(), [idx.len()]), &dev);
    let keep = shared.then(|| target.clone());
    let got = vec_of(target.select_assign(dim, indices, values, op));
    let mut want = t.clone();
    for c in coords(&vshape) {
        let mut dst = c.clone();
        dst[dim] = idx[c[dim]] as usize;
        let (w, x) = (&mut want[flat(&shape, &dst)], v[flat(&vshape, &c)]);
        match op {
            IndexingUpdateOp::Add => *w += x,
            _ => *w = x,
        }
    }
    assert_eq!(
        got, want,
        "shape {shape:?} dim {dim} op {op:?} shared {shared}"
    );
    if let Some(k) = keep {
        assert_eq!(vec_of(k), t, "the shared target was written");
    }
}

#[test]
fn select_add_and_assign_match_the_definition_on_every_rank_and_dim() {
    let idx = |n: usize| -> Vec<i64> { (0..7).map(|i| (i * 5 % n) as i64).collect() };
    for op in [IndexingUpdateOp::Add, IndexingUpdateOp::Assign] {
        for shared in [false, true] {
            check([6], 0, &idx(6), op, shared);
            for dim in 0..2 {
                check([4, 5], dim, &idx([4, 5][dim]), op, shared);
            }
            for dim in 0..3 {
                check([3, 4, 5], dim, &idx([3, 4, 5][dim]), op, shared);
            }
            for dim in 0..4 {
                check([3, 4, 2, 5], dim, &idx([3, 4, 2, 5][dim]), op, shared);
            }
        }
    }
}
