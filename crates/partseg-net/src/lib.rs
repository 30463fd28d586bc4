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

/// Sets the flush-to-zero and denormals-are-zero bits of MXCSR (x86-64's
/// SSE/AVX control register) on the calling thread and on every thread of
/// rayon's global pool, where burn-flex and gemm compute; threads spawned
/// later from these inherit the register. Elsewhere it does nothing.
/// `partseg train` calls it; `segment` has no need (its weights are
/// flushed when loaded, and on 12 mixed scenes it gave the same results,
/// byte for byte, in the same time within the machine's noise).
///
/// Why: as a run trains, more of its values fall under f32's smallest
/// normal (1.2e-38): 6% of a valve model's weights at step 5918, between the
/// training loop's flushes of the weights every 10 steps, and likely the
/// gradients and Adam moments that go with them. On Intel CPUs every
/// operation on such a number takes a slow microcode path. 100 valve steps
/// resumed from that checkpoint took 46–47 s without this, 31 s with it
/// (in turn on a Xeon; a fresh valve run's first 100 steps take 20 s): most
/// of the slowdown late in the runs of sessions 36–39. Results change only
/// in values under 1.2e-38, which GroupNorm, Adam's epsilon (1e-8) and the
/// sums they join make moot.
pub fn flush_subnormals_everywhere() {
    flush_subnormals_on_this_thread();
    rayon::broadcast(|_| flush_subnormals_on_this_thread());
}

fn flush_subnormals_on_this_thread() {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: stmxcsr and ldmxcsr read and write the thread's own SSE control
    // register through a local u32; setting FTZ (bit 15) and DAZ (bit 6)
    // changes only how subnormal floats round, never memory or control flow.
    unsafe {
        let mut csr = 0u32;
        std::arch::asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack, preserves_flags));
        csr |= 0x8040;
        std::arch::asm!("ldmxcsr [{}]", in(reg) &csr, options(nostack, preserves_flags));
    }
}
