//! Part aggregation (paper III-D): predicted parts are grouped back into
//! object instances.
//!
//! # Bidirectional ε-matching ([`bidirectional`])
//! Each part i has a complete-part centre `φ_i = φ̂_i + u_i` (visible centre
//! corrected by its predicted u) and a set of valid offsets `{v}_i` to its
//! siblings. For every `v ∈ {v}_i` the candidates are the parts j with
//! `‖(φ_j − φ_i) − v‖ ≤ ε`; of those, `j* = argmin_j min_{v' ∈ {v}_j}
//! ‖(φ_i − φ_j) − v'‖`, and i–j* is linked only when that back-distance is
//! also `≤ ε`: the link is confirmed from both ends. Only parts of one class
//! are candidates: an object's parts share its class, and in a mixed bin the
//! offsets of a part often land on a touching part of another object. With
//! `models/default` (session 20) that raised AP50 / AP75 / mIoU on 12 mixed
//! scenes from 0.667 / 0.349 / 0.605 to 0.684 / 0.357 / 0.616 (validation
//! 0.592 → 0.629 AP50); on a bin of one object without `--objects` it
//! costs the parts that the six-class model takes for another object
//! (AP50 T-screw 0.515 → 0.503, handle 0.498 → 0.486, tri-sleeve 0.732 →
//! 0.717) and welds fewer fragments (L-connector 0.581 → 0.623), about
//! even on the mean. Linked parts form
//! instances, by union–find over the links taken most certain first (lowest
//! forward + back error, plus `score_weight · ε · (1 − s)` with s the lower
//! score of the link's two parts), where a link that would give an object
//! more parts than it can have is refused: with noisy offsets, one wrong
//! link would otherwise weld two objects together. The score term lets the
//! links of sure parts go first, before a duplicate or a weak fragment
//! fills an object's places. Session 65, AP50 / AP75 on 40 tuning scenes
//! at each model's tuned settings: the wrench 0.709 / 0.403 at 0, 0.721 /
//! 0.420 at 1, 0.722 / 0.411 at 2 (test 0.758 / 0.453 → 0.759 / 0.473 /
//! 0.773 / 0.476); the T-screw 0.933 / 0.853 → 0.934 / 0.854 at 1;
//! `models/default` 0.780 / 0.531 → 0.782 / 0.535 at 1. A handle of four
//! parts at settings with no box-head refinement went from 0.902 / 0.667
//! to 0.917 / 0.736 at 4, but with two refinement passes (which merge
//! duplicate boxes) 0 was best again, so `partseg tune` chooses it per
//! model. The cap counts members, duplicates
//! and pieces of one part too. Counting once the members whose φ's lie
//! within ε/2 (an occluder cuts a part into pieces whose u's point at one
//! centre) was tried in session 41 with the shipped models: tri-sleeve
//! AP75 rose 0.01–0.03 on three scene sets, but `models/default` on 40
//! mixed scenes fell from AP50 0.768 to 0.762, the wrench, the handle and
//! the tri-sleeve's 40 validation scenes lost 0.001–0.008 AP50, and the
//! rest were level: likely because a refused piece left alone is the only
//! detection of an occluded object whose other parts were linked
//! elsewhere. An object can have the part count of
//! its class when [`Params::class_parts`] knows it (a trained model records
//! it from its training set), else as many parts as its parts predict
//! (`|{v}| + 1`). The class count lets chains form: a wrench part sees only
//! its near siblings, yet the links along the wrench join all five. Candidates come from
//! a uniform grid of cell size ε over the φ's, so each query looks at 3×3
//! cells: the queries are O(n) for bounded density, and sorting the ≤ n·N
//! links adds an O(n log n) that stays negligible (see the benchmark).
//!
//! ε is in pixels, absolute (default 20): offsets are regressed in pixels and
//! their error grows with the network's inaccuracy more than with a part's
//! size. With Gaussian noise of σ px on every u and v coordinate, the
//! matching error per axis has σ·√3 (u_i, u_j and v), so ε ≈ 3σ keeps most
//! true links; on 40-object synth scenes ε = 20 px held AP50 ≥ 0.92 up to
//! σ = 4 px.
//!
//! # The instance
//! Every group is an instance, a part that links to nothing too. mask =
//! union of its parts' masks, closed (dilate then erode, radius
//! `close_radius`) to fill the seams between parts; class = its parts'
//! class; score = mean of its parts' scores (a lone weak part cannot be
//! lifted by a strong sibling) × its completeness, the share it has of the
//! part count of its class (the largest cap, as above, of its parts; for the
//! baseline, their predicted `|{v}| + 1`).
//!
//! Completeness ranks fragments below whole objects instead of dropping
//! them: a part whose links failed, or whose siblings are hidden, often
//! still covers half of its object, and a lone false positive ranks last,
//! where COCO AP barely charges for it. Measured with the shipped model on
//! the per-object test sets (40–80 objects a scene), against dropping
//! unpaired parts and the plain mean: AP50 t-screw 0.287 → 0.321,
//! l-connector 0.396 → 0.510, tri-sleeve 0.629 → 0.662, wrench 0.055 →
//! 0.075, handle 0.192 → 0.198, none lower, and mIoU up 0.05–0.14 on every
//! multi-part object; keeping lone parts at a fixed ×0.25 gave about the
//! same AP50 and a lower AP75 (tri-sleeve 0.364 vs 0.395). The paper's rule
//! drops a part that pairs with nothing unless its object has one part
//! (`drop_unpaired`).
//!
//! # Baseline ([`hungarian`], paper IV-C)
//! Without offsets: pair cost `W_ij = ‖φ̂_i − φ̂_j‖ − λ · IoU(M_i ⊕ r, M_j ⊕ r)`
//! (distance of the visible centres minus an overlap reward on masks dilated
//! by `touch_radius`, since sibling parts touch but do not overlap), solved as
//! one min-cost assignment of each part to a partner ([`crate::hungarian`],
//! O(n³)), with an extra "no partner" column per part at cost `max_dist`;
//! pairs farther than `max_dist` or of two classes are never linked (on
//! the ground-truth parts of 12 mixed scenes: AP50 0.482, against 0.194
//! when it paired across classes). Assigned pairs are links; instances are
//! made as above.

use crate::mask::Mask;
use rayon::prelude::*;
use std::collections::{BTreeMap, HashMap};

/// One predicted part, in image pixels.
#[derive(Clone, Debug)]
pub struct PartPred {
    pub mask: Mask,
    pub score: f64,
    pub class: u64,
    /// φ̂: centre of the predicted (visible) mask.
    pub visible_centre: (f64, f64),
    /// u: offset from the visible to the complete centre.
    pub u: (f64, f64),
    /// The valid v's: offsets from this part's complete centre to its siblings'.
    pub v: Vec<(f64, f64)>,
}

impl PartPred {
    /// φ = φ̂ + u.
    pub fn centre(&self) -> (f64, f64) {
        (
            self.visible_centre.0 + self.u.0,
            self.visible_centre.1 + self.u.1,
        )
    }
}

/// One aggregated object.
#[derive(Clone, Debug)]
pub struct Instance {
    /// Indices of its parts in the input, ascending.
    pub parts: Vec<usize>,
    pub mask: Mask,
    pub score: f64,
    pub class: u64,
}

/// Parameters of the bidirectional matching.
#[derive(Clone, Debug)]
pub struct Params {
    /// ε in pixels.
    pub eps: f64,
    /// Radius of the closing applied to each instance mask.
    pub close_radius: u32,
    /// Category id → the most parts an object of it has (module docs).
    pub class_parts: BTreeMap<u64, usize>,
    /// The paper's rule: a part linked to nothing is dropped unless its
    /// object can have one part (module docs).
    pub drop_unpaired: bool,
    /// How much a link's weaker part's score moves it down the order in
    /// which links are taken, in units of ε (module docs); 0 orders by
    /// the offsets' errors alone.
    pub score_weight: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            eps: 20.0,
            close_radius: 1,
            class_parts: BTreeMap::new(),
            drop_unpaired: false,
            score_weight: 0.0,
        }
    }
}

/// The most parts the object of part `q` can have (module docs).
fn part_cap(q: &PartPred, class_parts: &BTreeMap<u64, usize>) -> usize {
    class_parts
        .get(&q.class)
        .copied()
        .unwrap_or(q.v.len() + 1)
        .max(1)
}

/// Groups parts by bidirectional ε-matching of their offsets (module docs).
pub fn bidirectional(parts: &[PartPred], p: &Params) -> Vec<Instance> {
    let caps: Vec<usize> = parts.iter().map(|q| part_cap(q, &p.class_parts)).collect();
    instances(
        parts,
        &capped_groups(parts, p, &caps),
        &caps,
        p.close_radius,
        p.drop_unpaired,
    )
}

/// The part groups of [`bidirectional`] (every part in exactly one group, each
/// ascending), before the instance masks and scores.
pub fn bidirectional_groups(parts: &[PartPred], p: &Params) -> Vec<Vec<usize>> {
    let caps: Vec<usize> = parts.iter().map(|q| part_cap(q, &p.class_parts)).collect();
    capped_groups(parts, p, &caps)
}

/// [`bidirectional_groups`] with each part's cap ([`part_cap`]) given.
fn capped_groups(parts: &[PartPred], p: &Params, caps: &[usize]) -> Vec<Vec<usize>> {
    let phi: Vec<(f64, f64)> = parts.iter().map(PartPred::centre).collect();
    // Every part's v's in one flat array: the back checks read them for
    // random neighbours, so locality matters at 100k parts.
    let mut start = Vec::with_capacity(parts.len() + 1);
    start.push(0);
    let mut vs = Vec::new();
    for q in parts {
        vs.extend_from_slice(&q.v);
        start.push(vs.len());
    }
    // min over v' of j of ‖(φ_i − φ_j) − v'‖ (infinite when j has no v).
    let back = |i: usize, j: usize| {
        let (dx, dy) = (phi[i].0 - phi[j].0, phi[i].1 - phi[j].1);
        vs[start[j]..start[j + 1]]
            .iter()
            .map(|v| ((dx - v.0).powi(2) + (dy - v.1).powi(2)).sqrt())
            .fold(f64::INFINITY, f64::min)
    };
    let grid = Grid::new(&phi, p.eps.max(1e-6));
    let mut links = Vec::new();
    for i in 0..parts.len() {
        for v in &vs[start[i]..start[i + 1]] {
            let target = (phi[i].0 + v.0, phi[i].1 + v.1);
            let best = grid
                .near(target, p.eps)
                .filter(|&j| j != i && parts[j].class == parts[i].class)
                .map(|j| (back(i, j), j))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((back, j)) = best.filter(|b| b.0 <= p.eps) {
                let (dx, dy) = (phi[j].0 - target.0, phi[j].1 - target.1);
                let weak = parts[i].score.min(parts[j].score);
                let order = p.score_weight * p.eps * (1.0 - weak);
                links.push(((dx * dx + dy * dy).sqrt() + back + order, i, j));
            }
        }
    }
    // Most certain links first (with the score term, the surest parts'
    // first); a link that would make an object of more parts than it can
    // have joins two objects: refuse it.
    links.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    let mut groups = UnionFind::new(parts.len());
    groups.cap = caps.to_vec();
    for (_, i, j) in links {
        groups.union_capped(i, j);
    }
    groups.groups()
}

/// Parameters of the Hungarian baseline.
#[derive(Clone, Debug)]
pub struct HungarianParams {
    /// Weight (pixels) of the overlap reward.
    pub lambda: f64,
    /// Pairs of visible centres farther apart than this are never linked.
    pub max_dist: f64,
    /// Dilation radius before measuring overlap.
    pub touch_radius: u32,
    pub close_radius: u32,
    /// As [`Params::drop_unpaired`].
    pub drop_unpaired: bool,
}

impl Default for HungarianParams {
    fn default() -> Self {
        HungarianParams {
            lambda: 50.0,
            max_dist: 80.0,
            touch_radius: 2,
            close_radius: 1,
            drop_unpaired: false,
        }
    }
}

/// The distance + overlap baseline with one global assignment (module docs).
pub fn hungarian(parts: &[PartPred], p: &HungarianParams) -> Vec<Instance> {
    let multi: Vec<usize> = (0..parts.len())
        .filter(|&i| !parts[i].v.is_empty())
        .collect();
    let grown: Vec<Mask> = multi
        .iter()
        .map(|&i| parts[i].mask.dilate(p.touch_radius))
        .collect();
    let m = multi.len();
    let never = 1e9;
    let cost: Vec<Vec<f64>> = (0..m)
        .map(|a| {
            (0..2 * m)
                .map(|b| match b {
                    b if b >= m => p.max_dist,
                    b if b == a || parts[multi[a]].class != parts[multi[b]].class => never,
                    b => {
                        let (ci, cj) = (
                            parts[multi[a]].visible_centre,
                            parts[multi[b]].visible_centre,
                        );
                        let d = ((ci.0 - cj.0).powi(2) + (ci.1 - cj.1).powi(2)).sqrt();
                        if d > p.max_dist {
                            never
                        } else {
                            d - p.lambda * grown[a].iou(&grown[b])
                        }
                    }
                })
                .collect()
        })
        .collect();
    let mut links = UnionFind::new(parts.len());
    for (a, col) in crate::hungarian::assign(&cost).into_iter().enumerate() {
        if let Some(b) = col.filter(|&b| b < m && cost[a][b] < never) {
            links.union(multi[a], multi[b]);
        }
    }
    let caps: Vec<usize> = parts.iter().map(|q| q.v.len() + 1).collect();
    instances(
        parts,
        &links.groups(),
        &caps,
        p.close_radius,
        p.drop_unpaired,
    )
}

/// Instances from groups of part indices (each of one class), `caps[i]`
/// being the most parts of i's object (module docs). Groups are
/// independent and each instance's union and closing is most of
/// aggregation's time, so they are built across the cores (in group order).
fn instances(
    parts: &[PartPred],
    groups: &[Vec<usize>],
    caps: &[usize],
    close_radius: u32,
    drop_unpaired: bool,
) -> Vec<Instance> {
    groups
        .par_iter()
        .filter(|g| !drop_unpaired || g.len() > 1 || caps[g[0]] == 1)
        .map(|g| {
            let mut inst = make_instance(parts, g.clone(), close_radius);
            let cap = g.iter().map(|&i| caps[i]).max().unwrap_or(1);
            inst.score *= (g.len() as f64 / cap as f64).min(1.0);
            inst
        })
        .collect()
}

fn make_instance(parts: &[PartPred], idx: Vec<usize>, close_radius: u32) -> Instance {
    let first = &parts[idx[0]].mask;
    let union = idx
        .iter()
        .fold(Mask::empty(first.width(), first.height()), |u, &i| {
            u.or(&parts[i].mask)
        });
    let score = idx.iter().map(|&i| parts[i].score).sum::<f64>() / idx.len() as f64;
    let class = parts[idx[0]].class;
    Instance {
        parts: idx,
        mask: union.close(close_radius),
        score,
        class,
    }
}

/// A uniform grid over points: cell `(⌊x/s⌋, ⌊y/s⌋)` holds the points in it,
/// as a range of one index array (a counting sort: no allocation per cell).
struct Grid<'a> {
    pts: &'a [(f64, f64)],
    size: f64,
    cells: HashMap<(i64, i64), (usize, usize)>,
    order: Vec<usize>,
}

impl<'a> Grid<'a> {
    fn new(pts: &'a [(f64, f64)], size: f64) -> Grid<'a> {
        // Count per cell, turn counts into ranges, then fill the ranges.
        let mut cells: HashMap<(i64, i64), (usize, usize)> = HashMap::with_capacity(pts.len());
        for &p in pts {
            cells.entry(Self::cell(p, size)).or_default().1 += 1;
        }
        let mut next = 0;
        for r in cells.values_mut() {
            let n = r.1;
            *r = (next, next);
            next += n;
        }
        let mut order = vec![0; pts.len()];
        for (i, &p) in pts.iter().enumerate() {
            let r = cells.get_mut(&Self::cell(p, size)).expect("counted above");
            order[r.1] = i;
            r.1 += 1;
        }
        Grid {
            pts,
            size,
            cells,
            order,
        }
    }

    fn cell(p: (f64, f64), size: f64) -> (i64, i64) {
        ((p.0 / size).floor() as i64, (p.1 / size).floor() as i64)
    }

    /// The points within `r` (≤ the cell size) of `q`.
    fn near(&self, q: (f64, f64), r: f64) -> impl Iterator<Item = usize> + '_ {
        let (cx, cy) = Self::cell(q, self.size);
        (cy - 1..=cy + 1)
            .flat_map(move |y| (cx - 1..=cx + 1).map(move |x| (x, y)))
            .filter_map(|c| self.cells.get(&c))
            .flat_map(|&(a, b)| &self.order[a..b])
            .copied()
            .filter(move |&j| {
                let p = self.pts[j];
                (p.0 - q.0).powi(2) + (p.1 - q.1).powi(2) <= r * r
            })
    }
}

/// Disjoint sets with path halving and union by size; each set may carry a
/// cap on its size (the smallest of its members' caps).
struct UnionFind {
    parent: Vec<usize>,
    size: Vec<usize>,
    cap: Vec<usize>,
}

impl UnionFind {
    fn new(n: usize) -> UnionFind {
        UnionFind {
            parent: (0..n).collect(),
            size: vec![1; n],
            cap: vec![usize::MAX; n],
        }
    }
    fn find(&mut self, mut i: usize) -> usize {
        while self.parent[i] != i {
            self.parent[i] = self.parent[self.parent[i]];
            i = self.parent[i];
        }
        i
    }
    fn union(&mut self, a: usize, b: usize) {
        let (a, b) = (self.find(a), self.find(b));
        if a != b {
            self.join(a, b);
        }
    }
    /// Joins the sets of `a` and `b` unless the result would exceed either cap.
    fn union_capped(&mut self, a: usize, b: usize) {
        let (a, b) = (self.find(a), self.find(b));
        let cap = self.cap[a].min(self.cap[b]);
        if a != b && self.size[a] + self.size[b] <= cap {
            self.join(a, b);
        }
    }
    fn join(&mut self, mut a: usize, mut b: usize) {
        if self.size[a] < self.size[b] {
            std::mem::swap(&mut a, &mut b);
        }
        self.parent[b] = a;
        self.size[a] += self.size[b];
        self.cap[a] = self.cap[a].min(self.cap[b]);
    }
    /// The sets, each ascending, ordered by their smallest member.
    fn groups(&mut self) -> Vec<Vec<usize>> {
        let mut by_root: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
        for i in 0..self.parent.len() {
            let r = self.find(i);
            by_root.entry(r).or_default().push(i);
        }
        let mut g: Vec<Vec<usize>> = by_root.into_values().collect();
        g.sort_by_key(|v| v[0]);
        g
    }
}

/// The ground-truth parts of some annotations as predictions (the oracle
/// test of grouping): score 1, the annotation's class, the part's visible
/// mask and φ̂, and its u and v with Gaussian noise of standard deviation
/// `noise` pixels per coordinate; each part is left out with probability
/// `drop`, drawn from a ChaCha8 generator seeded with `seed`. Parts without
/// visible pixels are kept (their φ̂ = φ), as a perfect network would still
/// place them; annotations without parts give none.
pub fn oracle_parts(
    anns: &[&crate::coco::Annotation],
    noise: f64,
    drop: f64,
    seed: u64,
) -> anyhow::Result<Vec<PartPred>> {
    use rand::{Rng, SeedableRng};
    let rng = &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let normal = rand_distr::Normal::new(0.0, noise.max(0.0))?;
    let jitter = |(x, y): (f64, f64), rng: &mut rand_chacha::ChaCha8Rng| {
        use rand_distr::Distribution;
        (x + normal.sample(rng), y + normal.sample(rng))
    };
    let mut out = Vec::new();
    for a in anns {
        for (k, p) in a.parts.iter().flatten().enumerate() {
            if rng.gen::<f64>() < drop {
                continue;
            }
            let mask = crate::rle::json_to_mask(&p.segmentation)
                .map_err(|e| anyhow::anyhow!("annotation {} part {k}: {e}", a.id))?;
            let u = jitter((p.u[0], p.u[1]), rng);
            let v = p.v.iter().map(|v| jitter((v[0], v[1]), rng)).collect();
            out.push(PartPred {
                mask,
                score: 1.0,
                class: a.category_id,
                visible_centre: (p.visible_centre[0], p.visible_centre[1]),
                u,
                v,
            });
        }
    }
    Ok(out)
}
