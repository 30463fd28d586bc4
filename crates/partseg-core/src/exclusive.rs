//! One owner per pixel: visible masks do not overlap, yet the instances
//! that aggregation makes do, where one RoI's mask takes in the object
//! lying over it (a valve's ring crossing another's, a handle's grip on a
//! bar). [`exclusive`] gives each pixel that several instances claim to
//! the one whose parts' masks are the most sure of it.
//!
//! The mask probabilities say who lies on top better than the scores do:
//! session 21 gave contested pixels to the higher-scored instance, and the
//! wrench lost 0.014 AP50 (a score says little about which of two objects
//! is on top); on the valve's 40 validation scenes (session 42) that rule
//! fell from 0.712 / 0.361 to 0.701 / 0.360 AP50 / AP75, the
//! probabilities with duplicates left alone (below) rose to 0.720 /
//! 0.389.
//!
//! Duplicates and fragments must not compete: a lower-scored instance
//! that has more than [`DUPLICATE_SHARE`] of its pixels inside a
//! higher-scored one is taken for a second detection of that object. It
//! keeps its pixels and takes none of the other's; otherwise a duplicate
//! more sure of a few pixels cuts holes in the true detection (the valve,
//! without the rule: 0.700 / 0.381 against 0.720 / 0.389). On the 40
//! validation scenes, AP50 / AP75 at a share of 0.2 / 0.3 / 0.5: valve
//! 0.717 / 0.382, 0.720 / 0.389, 0.720 / 0.390; handle 0.856 / 0.670,
//! 0.857 / 0.681, 0.857 / 0.684; tri-sleeve 0.946 / 0.780 at all three;
//! `models/default` on mixed scenes 0.771 / 0.507, 0.771 / 0.504, 0.762 /
//! 0.500 (0.768 / 0.472 with every pixel kept).

use crate::aggregate::Instance;
use crate::mask::Mask;
use rayon::prelude::*;
use std::cmp::Ordering;
use std::collections::{HashMap, HashSet};

/// The share of a lower-scored instance's pixels inside a higher-scored
/// one above which it counts as that one's duplicate.
pub const DUPLICATE_SHARE: f64 = 0.3;

/// Gives every pixel that several of `instances` claim to one of them:
/// of the claimants that are no duplicate of another claimant, the one
/// whose parts give the pixel the highest probability (`prob(part, x,
/// y)`, with the part's index into the parts the instances were made of),
/// then the higher score, then the earlier instance. The others lose the
/// pixel, save the owner's duplicates (module docs).
pub fn exclusive(instances: &mut [Instance], prob: impl Fn(usize, u32, u32) -> f64 + Sync) {
    let Some(first) = instances.first() else {
        return;
    };
    let (w, h) = (first.mask.width(), first.mask.height());
    let claims = Contested::of(instances, w, h);
    if claims.pixel.is_empty() {
        return;
    }
    let dup = duplicates(instances, &claims);
    let owners: Vec<u32> = (0..claims.pixel.len())
        .into_par_iter()
        .map(|g| {
            let ks = claims.claimants(g);
            let p = claims.pixel[g];
            let (x, y) = ((p % w as usize) as u32, (p / w as usize) as u32);
            let sure = |k: usize| {
                instances[k]
                    .parts
                    .iter()
                    .map(|&i| prob(i, x, y))
                    .fold(0.0, f64::max)
            };
            let free = || {
                ks.iter()
                    .copied()
                    .filter(|&k| !ks.iter().any(|&o| dup.contains(&(k, o))))
            };
            // The top-ranked claimant is nobody's duplicate, so one is
            // free; a lone one needs no probabilities.
            let mut first = free();
            let one = first.next().expect("a claimant that is no duplicate");
            let best = if first.next().is_none() {
                one
            } else {
                free()
                    .map(|k| (sure(k), k))
                    .max_by(|a, b| a.0.total_cmp(&b.0).then_with(|| rank(instances, a.1, b.1)))
                    .expect("free claimants")
                    .1
            };
            best as u32
        })
        .collect();
    let mut owner = vec![u32::MAX; w as usize * h as usize];
    for (&p, &o) in claims.pixel.iter().zip(&owners) {
        owner[p] = o;
    }
    for (k, inst) in instances.iter_mut().enumerate() {
        let m = &inst.mask;
        inst.mask = Mask::from_fn(w, h, m.window(), |x, y| {
            let o = owner[y as usize * w as usize + x as usize];
            m.get(x as i64, y as i64)
                && (o == u32::MAX || o as usize == k || dup.contains(&(k, o as usize)))
        });
    }
}

/// How instance `a` ranks against `b`: by score, a tie to the earlier.
fn rank(instances: &[Instance], a: usize, b: usize) -> Ordering {
    instances[a]
        .score
        .total_cmp(&instances[b].score)
        .then(b.cmp(&a))
}

/// The pixels that more than one instance claims (row-major index, in
/// ascending order), each with its claimants in instance order.
struct Contested {
    pixel: Vec<usize>,
    /// Where each pixel's claimants start in `who`.
    start: Vec<usize>,
    who: Vec<usize>,
}

impl Contested {
    /// Two passes over the masks and one over the image: no sort, no map.
    fn of(instances: &[Instance], w: u32, h: u32) -> Contested {
        let at = |x: u32, y: u32| y as usize * w as usize + x as usize;
        let mut count = vec![0u32; w as usize * h as usize];
        for inst in instances {
            for (x, y) in inst.mask.pixels() {
                count[at(x, y)] += 1;
            }
        }
        // `next[p]`: where pixel p's next claimant goes in `who`.
        let mut next = vec![u32::MAX; count.len()];
        let mut c = Contested {
            pixel: Vec::new(),
            start: Vec::new(),
            who: Vec::new(),
        };
        for (p, &n) in count.iter().enumerate() {
            if n > 1 {
                next[p] = c.who.len() as u32;
                c.pixel.push(p);
                c.start.push(c.who.len());
                c.who.resize(c.who.len() + n as usize, 0);
            }
        }
        for (k, inst) in instances.iter().enumerate() {
            for (x, y) in inst.mask.pixels() {
                let slot = &mut next[at(x, y)];
                if *slot != u32::MAX {
                    c.who[*slot as usize] = k;
                    *slot += 1;
                }
            }
        }
        c
    }

    /// The claimants of the `g`-th contested pixel.
    fn claimants(&self, g: usize) -> &[usize] {
        let end = self.start.get(g + 1).copied().unwrap_or(self.who.len());
        &self.who[self.start[g]..end]
    }
}

/// The pairs (lower, higher) where the lower-ranked instance has more
/// than [`DUPLICATE_SHARE`] of its pixels inside the higher-ranked one.
fn duplicates(instances: &[Instance], claims: &Contested) -> HashSet<(usize, usize)> {
    let mut shared: HashMap<(usize, usize), u64> = HashMap::new();
    for g in 0..claims.pixel.len() {
        let ks = claims.claimants(g);
        for (n, &i) in ks.iter().enumerate() {
            for &j in &ks[n + 1..] {
                *shared.entry((i, j)).or_default() += 1;
            }
        }
    }
    shared
        .into_iter()
        .filter_map(|((i, j), n)| {
            let (hi, lo) = match rank(instances, i, j) {
                Ordering::Less => (j, i),
                _ => (i, j),
            };
            let share = n as f64 / instances[lo].mask.area() as f64;
            (share > DUPLICATE_SHARE).then_some((lo, hi))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mask::Rect;

    fn inst(parts: Vec<usize>, score: f64, r: Rect) -> Instance {
        Instance {
            parts,
            mask: Mask::from_fn(30, 10, r, |_, _| true),
            score,
            class: 1,
        }
    }

    #[test]
    fn the_surer_instance_takes_the_overlap_whatever_the_scores() {
        // Instance 0 (x 0..10) and 1 (x 8..18) share x 8..10, a fifth of
        // each. Part 1 (of instance 1) is surer there, though instance 0
        // scores higher.
        let mut v = vec![
            inst(vec![0], 0.9, Rect::new(0, 0, 10, 10)),
            inst(vec![1], 0.5, Rect::new(8, 0, 10, 10)),
        ];
        exclusive(&mut v, |p, x, _| if p == 1 && x >= 8 { 0.9 } else { 0.6 });
        assert_eq!(v[0].mask.bbox(), Some(Rect::new(0, 0, 8, 10)));
        assert_eq!(v[1].mask.bbox(), Some(Rect::new(8, 0, 10, 10)));
        assert_eq!(v[0].mask.intersection_area(&v[1].mask), 0);
    }

    #[test]
    fn equal_certainty_goes_to_the_higher_score_then_the_first() {
        let mut v = vec![
            inst(vec![0], 0.5, Rect::new(0, 0, 10, 10)),
            inst(vec![1], 0.8, Rect::new(8, 0, 10, 10)),
            inst(vec![2], 0.8, Rect::new(16, 0, 10, 10)),
        ];
        exclusive(&mut v, |_, _, _| 0.7);
        assert_eq!(v[0].mask.bbox(), Some(Rect::new(0, 0, 8, 10)));
        assert_eq!(v[1].mask.bbox(), Some(Rect::new(8, 0, 10, 10)));
        assert_eq!(v[2].mask.bbox(), Some(Rect::new(18, 0, 8, 10)));
    }

    #[test]
    fn a_duplicate_keeps_its_pixels_and_takes_none() {
        // Instance 1 lies 80% inside the higher-scored instance 0 and is
        // surer everywhere: it still takes nothing from 0.
        let mut v = vec![
            inst(vec![0], 0.9, Rect::new(0, 0, 10, 10)),
            inst(vec![1], 0.4, Rect::new(2, 0, 10, 10)),
        ];
        let before: Vec<Mask> = v.iter().map(|i| i.mask.clone()).collect();
        exclusive(&mut v, |p, _, _| if p == 1 { 0.95 } else { 0.5 });
        assert_eq!(v[0].mask, before[0]);
        assert_eq!(v[1].mask, before[1]);
    }

    #[test]
    fn the_pixel_goes_by_the_surest_part_and_disjoint_masks_stay() {
        // Instance 0 has two parts; its surer part decides.
        let mut v = vec![
            inst(vec![0, 2], 0.5, Rect::new(0, 0, 10, 10)),
            inst(vec![1], 0.5, Rect::new(8, 0, 10, 10)),
        ];
        exclusive(&mut v, |p, _, _| [0.1, 0.6, 0.8][p]);
        assert_eq!(v[0].mask.bbox(), Some(Rect::new(0, 0, 10, 10)));
        assert_eq!(v[1].mask.bbox(), Some(Rect::new(10, 0, 8, 10)));
        let mut apart = vec![
            inst(vec![0], 0.5, Rect::new(0, 0, 5, 10)),
            inst(vec![1], 0.5, Rect::new(5, 0, 5, 10)),
        ];
        let before: Vec<Mask> = apart.iter().map(|i| i.mask.clone()).collect();
        exclusive(&mut apart, |_, _, _| 0.5);
        assert_eq!(apart[0].mask, before[0]);
        assert_eq!(apart[1].mask, before[1]);
    }
}
