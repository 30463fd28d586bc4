//! partseg-net: the part-aware rotated Mask R-CNN of the paper (III-B),
//! written with burn. Model code has no backend type parameter: burn 0.22
//! carries the backend in its [`Device`] (`Device::flex()`, the pure-Rust
//! CPU backend, by default; a GPU backend is a cargo feature away).
//!
//! Bottom-up, one concept per module (after detectron2's layout):
//! - [`roi_align`]: rotated RoIAlign, detectron2 `ROIAlignRotated`
//!   semantics, differentiable w.r.t. the features (and a gradient-free
//!   CPU path for inference);
//! - [`anchors`], [`matcher`], [`proposals`]: rotated anchors, IoU
//!   labelling with balanced sampling, proposal decoding with rotated NMS
//!   (boxes, IoU, NMS and box deltas come from `partseg_core::rbox`);
//! - [`frame`]: the RoI's rotated frame — mask targets, sub-pixel pasting,
//!   offsets in the RoI frame;
//! - [`config`], [`model`]: presets and the modules (GroupNorm backbone +
//!   FPN, RPN head, box/class head, correlation head on part + context
//!   features, mask head);
//! - [`siblings`]: the correlation head's sibling map (targets, decoding);
//! - [`losses`], [`detector`]: the training loss and the detection pass;
//! - [`data`], [`train`], [`checkpoint`], [`infer`]: datasets and
//!   augmentation, the training loop, model folders, and the whole
//!   image → instances pipeline with `partseg_core::aggregate`;
//! - [`mirror`]: the test-time flips' views: boxes, grids and vectors;
//! - [`tune`]: a model's inference settings chosen on a validation set.

pub mod anchors;
pub mod checkpoint;
pub mod config;
pub mod data;
pub mod detector;
pub mod frame;
pub mod infer;
pub mod losses;
pub mod matcher;
pub mod mirror;
pub mod model;
pub mod proposals;
pub mod roi_align;
pub mod siblings;
pub mod train;
pub mod tune;

/// burn's device handle, re-exported so that callers need no burn
/// dependency: `Device::flex()` is the CPU; a GPU backend enabled by a
/// cargo feature (`cuda`, `wgpu`) adds its own constructor.
pub use burn::tensor::Device;

/// The device partseg runs on: the first enabled backend in burn's order
/// (GPUs before the flex CPU backend) unless the `BURN_DEVICE` environment
/// variable names one — so `--features partseg-net/cuda` is all a GPU user
/// needs.
pub fn device() -> Device {
    Device::default()
}

/// Makes glibc's allocator keep freed memory for reuse instead of handing
/// every large block back to the kernel; call it first thing in a program
/// that trains or segments.
///
/// Why: a training step allocates and frees tensors of tens of MB (RoI
/// pooling's taps, gradients); glibc serves each from a fresh `mmap`, so the
/// kernel maps and zeroes every page again, step after step. With the
/// thresholds raised, 30 default-preset training steps mostly took 0.5–0.7 s
/// of system time instead of 1.2–1.8 s, and `segment` of 12 scenes 0.13 s
/// instead of 0.41 s (same results). Elsewhere (other C libraries, other
/// systems) it does nothing.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt takes the allocator's locks and only changes its
    // parameters; no memory is handed out or taken back by it.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 1 << 30);
        libc::mallopt(libc::M_TRIM_THRESHOLD, i32::MAX);
    }
}
