//! `flush_subnormals_everywhere` makes subnormal floats count as zero on the
//! thread that calls it, on rayon's pool (where the network computes) and on
//! threads spawned after it (the data loader).
#![cfg(target_arch = "x86_64")]

use std::hint::black_box;

/// Half of f32's smallest normal number is subnormal: zero once flushed.
fn halving_gives_zero() -> bool {
    black_box(f32::MIN_POSITIVE) / black_box(2.0f32) == 0.0
}

#[test]
fn subnormals_are_zero_on_every_thread_once_flushing_is_on() {
    assert!(!halving_gives_zero(), "a fresh thread keeps subnormals");
    partseg_net::flush_subnormals_everywhere();
    assert!(halving_gives_zero());
    assert!(rayon::broadcast(|_| halving_gives_zero())
        .into_iter()
        .all(|zero| zero));
    assert!(std::thread::spawn(halving_gives_zero).join().unwrap());
    // Subnormal inputs read as zero too (DAZ), not only results.
    let sub = black_box(f32::from_bits(1));
    assert_eq!(sub * black_box(1.0f32), 0.0);
}
