//! Automatic label decoupling (paper III-C): an instance mask is cut
//! recursively into near-convex parts, and each part gets the targets of the
//! network's part correlation head — visible mask, complete centre φ, visible
//! centre φ̂, `u = φ − φ̂` and `v_ij = φ_j − φ_i`.
//!
//! # The cut
//! While a part has `concave ≥ τ` ([`crate::concavity`]), it is cut from a
//! start point `p_s` to an end point `p_e` on its contour. Start points are
//! the bottoms of the pockets at least τ deep (the paper takes only the
//! deepest one, `argmax concave(c)`; see below); end points are contour points
//! whose straight segment to `p_s` stays inside the mask and that leave both
//! sides at least `min_side` pixels. The pair with the lowest score
//!
//! ```text
//! score(p_s, p_e) = (|p_s − p_e| − α · (concave(p_s) + concave(p_e))) / d_short   (α = 2)
//! ```
//!
//! wins: a short cut is preferred, and each pixel of depth at either end is
//! worth two pixels of cut length, so that a cut runs from one pocket to the
//! opposite pocket when there is one (the neck of a T, an hourglass), and
//! otherwise straight across the narrowest arm. α = 2 rather than 1 makes
//! the wrench's jaws (U pockets whose depth sits near τ) cut the same way more
//! often: on four 10-scene synth sets (`partseg synth --seed 1..4` then
//! `partseg decouple`) the wrench's modal share went from 92–95% to 94–97%,
//! the other objects staying at 98.5–100%. The linear form (rather than
//! a ratio) keeps the score finite for convex end points; its unit is pixels,
//! normalised by `d_short` only to be comparable between objects. For a fixed
//! `p_s` this ranks end points exactly as the paper's rule does. Letting every
//! pocket deeper than τ compete, instead of always starting at the deepest,
//! makes the result depend less on which of two nearly equal pockets is a
//! pixel deeper: on synth wrenches (two U-shaped jaws) it raised the share of
//! the modal part count from 92% to 94%.
//!
//! The mask is cut along the 4-connected digital segment `p_s`–`p_e` (so no
//! 8-connected path crosses it); then every cut pixel, and any crumb the cut
//! split off, goes to the side most of its 8-neighbours belong to, so that
//! the parts partition the mask exactly.
//!
//! Greedy recursion depends on the order of cuts (a U-shaped jaw cut across
//! its base first ends in three parts, cut at a prong first in two), so a
//! final pass merges touching parts while their union stays below τ, the
//! least concave union first.
//!
//! # Thresholds
//! `τ = max(tau_factor · d_short, min_tau_px)` where `d_short` is the shorter
//! side of the *instance's* minimum-area rotated box; the floor keeps pixel
//! staircases of tiny masks from counting as concavity. A side must keep
//! `min_side = max(min_side_px, min_side_frac · d_short²)` pixels.
//!
//! # Robustness
//! - Holes are ignored for concavity (outer contour only), and a cut never
//!   crosses a hole because the segment must stay inside the mask: a ring
//!   stays one part.
//! - Several components (a visible mask cut in pieces by an occluder, when no
//!   amodal mask exists) are decoupled one by one with the instance's `τ`;
//!   components smaller than `min_side` join the part whose centre is nearest.
//! - When no admissible cut exists (a one-pixel neck whose sides are too
//!   small, a tiny mask), the part stays as it is, even if still concave.
//! - At most `max_parts` parts per instance.
//!
//! # Elongated parts (optional, not in the paper)
//! With `max_elongation` set, a part whose minimum-area box is longer than
//! that many times its width is then halved, across its long axis through the
//! box centre, until no part is (or `max_parts` is reached). A straight bar
//! has no concavity, so τ never cuts it, yet its rotated box tolerates little
//! angle error (a 1:8 box turned 10° keeps IoU 0.49 with itself): halves are
//! an experiment for such bars (docs/experiments.md, session 63). Each side
//! keeps `min_side` pixels. It runs after the merge pass, which would join the
//! halves of a straight bar again; with the default (`None`) the
//! decomposition is the paper's.
//!
//! # Part order
//! Parts are listed by angle around the instance centroid, counter-clockwise
//! on screen, starting from the instance's principal axis oriented towards
//! its heavier tail (the sign of the third moment along the axis). Any fixed
//! order serves the network, which learns its set of v's with a matching
//! loss; this one is stable under rotation of an asymmetric object.

use crate::coco::Part;
use crate::concavity::{centre, outer_contours, pixel_corners, Concavity};
use crate::hull::convex_hull;
use crate::mask::{Mask, Rect};
use crate::rbox::RBox;

/// Parameters of the decomposition and of the part targets.
#[derive(Clone, Debug)]
pub struct Params {
    /// τ = tau_factor · d_short (paper: 0.2).
    pub tau_factor: f64,
    /// Lower bound of τ in pixels.
    pub min_tau_px: f64,
    /// Weight of the end point's concavity against cut length.
    pub alpha: f64,
    /// A side of a cut keeps at least max(min_side_px, min_side_frac · d_short²).
    pub min_side_px: u64,
    pub min_side_frac: f64,
    /// Upper bound on parts per instance.
    pub max_parts: usize,
    /// A part is a mask target when its visible area is at least
    /// max(mask_min_px, mask_min_frac · complete area).
    pub mask_min_px: u64,
    pub mask_min_frac: f64,
    /// Halve parts longer than this many times their width (module docs);
    /// `None`: never.
    pub max_elongation: Option<f64>,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            tau_factor: 0.2,
            min_tau_px: 1.5,
            alpha: 2.0,
            min_side_px: 20,
            min_side_frac: 0.1,
            max_parts: 12,
            mask_min_px: 20,
            mask_min_frac: 0.1,
            max_elongation: None,
        }
    }
}

/// A straight cut between two pixel centres.
pub type Cut = ((f64, f64), (f64, f64));

/// The complete parts of one mask.
#[derive(Clone, Debug)]
pub struct Decomposition {
    /// Disjoint parts whose union is the mask, in canonical order.
    pub parts: Vec<Mask>,
    /// The minimum-area rotated box of each part (`None` for an empty mask).
    pub rboxes: Vec<Option<RBox>>,
    /// The cuts that separate parts in the end (cuts undone by the merge pass
    /// are left out), in the order made.
    pub cuts: Vec<Cut>,
    /// The concavity tolerance used, in pixels.
    pub tau: f64,
    /// The shorter side of the mask's minimum-area rotated box.
    pub d_short: f64,
}

/// Splits `mask` into near-convex parts (see the module docs).
pub fn split(mask: &Mask, p: &Params) -> Decomposition {
    let outers = outer_contours(mask);
    let d_short = box_of_contours(&outers).map_or(0.0, |b| b.w.min(b.h));
    let tau = (p.tau_factor * d_short).max(p.min_tau_px);
    let min_side = (p.min_side_px as f64).max(p.min_side_frac * d_short * d_short);
    // One outer border means one component: skip the labelling then.
    let mut todo: Vec<(Mask, Concavity)> = match <[_; 1]>::try_from(outers) {
        Ok([only]) => vec![(mask.clone(), Concavity::of_contour(only))],
        Err(_) => Vec::new(),
    };
    let mut crumbs = Vec::new();
    if todo.is_empty() {
        for (k, comp) in mask.components().into_iter().enumerate() {
            if k > 0 && (comp.area() as f64) < min_side {
                crumbs.push(comp);
            } else {
                let conc = Concavity::of(&comp);
                todo.push((comp, conc));
            }
        }
    }
    let mut parts: Vec<(Mask, Option<RBox>)> = Vec::new();
    let mut cuts = Vec::new();
    while let Some((m, conc)) = todo.pop() {
        let room = parts.len() + todo.len() + 2 <= p.max_parts;
        let cut = (room && conc.max() >= tau)
            .then(|| best_cut(&m, &conc, p.alpha, d_short.max(1.0), min_side, tau))
            .flatten();
        match cut {
            Some((a, b, c)) => {
                for side in [a, b] {
                    let conc = Concavity::of(&side);
                    todo.push((side, conc));
                }
                cuts.push(c);
            }
            None => {
                let rbox = conc.min_area_box();
                parts.push((m, rbox));
            }
        }
    }
    merge_needless_cuts(&mut parts, tau);
    cuts.retain(|c| separates(c, &parts));
    if let Some(r) = p.max_elongation {
        halve_elongated(&mut parts, &mut cuts, r, p.max_parts, min_side);
    }
    for c in crumbs {
        attach_to_nearest(&mut parts, c);
    }
    sort_canonically(&mut parts, mask);
    let (parts, rboxes) = parts.into_iter().unzip();
    Decomposition {
        parts,
        rboxes,
        cuts,
        tau,
        d_short,
    }
}

/// The lowest-scoring admissible cut from the bottom of any pocket at least
/// τ deep, as the two sides and the segment.
fn best_cut(
    m: &Mask,
    conc: &Concavity,
    alpha: f64,
    d_short: f64,
    min_side: f64,
    tau: f64,
) -> Option<(Mask, Mask, Cut)> {
    let n = conc.contour.len();
    let area = SideAreas::new(conc);
    let mut cands: Vec<(f64, usize, usize)> = Vec::new();
    for s in conc.pocket_bottoms(tau) {
        let ps = conc.point(s);
        cands.extend(
            (0..n)
                .filter(|&e| conc.contour[e] != conc.contour[s])
                .filter(|&e| {
                    let (a, b) = area.sides(s, e);
                    // The traced polygon runs through pixel centres, so it misses half
                    // a pixel along the boundary: a lenient pre-filter only.
                    a >= 0.5 * min_side && b >= 0.5 * min_side
                })
                .map(|e| {
                    let pe = conc.point(e);
                    let len = ((ps.0 - pe.0).powi(2) + (ps.1 - pe.1).powi(2)).sqrt();
                    (
                        (len - alpha * (conc.depth[s] + conc.depth[e])) / d_short,
                        s,
                        e,
                    )
                }),
        );
    }
    cands.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    cands
        .into_iter()
        .filter(|&(_, s, e)| segment_inside(m, conc.contour[s], conc.contour[e]))
        .take(8)
        .find_map(|(_, s, e)| {
            let (a, b) = cut_along(m, conc.contour[s], conc.contour[e])?;
            let ok = a.area() as f64 >= min_side && b.area() as f64 >= min_side;
            ok.then(|| (a, b, (conc.point(s), conc.point(e))))
        })
}

/// Signed areas of the two polygons a chord between contour points makes,
/// from prefix sums of the shoelace terms (O(1) per chord).
struct SideAreas {
    pts: Vec<(f64, f64)>,
    prefix: Vec<f64>,
}

impl SideAreas {
    fn new(conc: &Concavity) -> SideAreas {
        let pts: Vec<(f64, f64)> = (0..conc.contour.len()).map(|i| conc.point(i)).collect();
        let n = pts.len();
        let mut prefix = vec![0.0; n + 1];
        for i in 0..n {
            let (a, b) = (pts[i], pts[(i + 1) % n]);
            prefix[i + 1] = prefix[i] + a.0 * b.1 - b.0 * a.1;
        }
        SideAreas { pts, prefix }
    }

    /// Absolute areas of the polygons s → … → e → s and e → … → s → e.
    fn sides(&self, s: usize, e: usize) -> (f64, f64) {
        let total = self.prefix[self.pts.len()];
        let run = |a: usize, b: usize| {
            if a <= b {
                self.prefix[b] - self.prefix[a]
            } else {
                total - self.prefix[a] + self.prefix[b]
            }
        };
        let (p, q) = (self.pts[s], self.pts[e]);
        let close_se = q.0 * p.1 - p.0 * q.1;
        let first = (run(s, e) + close_se) / 2.0;
        let second = (run(e, s) - close_se) / 2.0;
        (first.abs(), second.abs())
    }
}

/// The 4-connected digital segment between two pixels (each step moves in x
/// or in y, towards the ideal line), so that removing it leaves no 8-connected
/// path across.
pub fn line4(a: (i64, i64), b: (i64, i64)) -> Vec<(i64, i64)> {
    let (dx, dy) = ((b.0 - a.0).abs(), (b.1 - a.1).abs());
    let (sx, sy) = ((b.0 - a.0).signum(), (b.1 - a.1).signum());
    let (mut x, mut y) = a;
    let (mut ix, mut iy) = (0, 0);
    let mut out = Vec::with_capacity((dx + dy + 1) as usize);
    out.push(a);
    while ix < dx || iy < dy {
        if (1 + 2 * ix) * dy < (1 + 2 * iy) * dx {
            x += sx;
            ix += 1;
        } else {
            y += sy;
            iy += 1;
        }
        out.push((x, y));
    }
    out
}

/// Whether the segment between two pixel centres runs over set pixels only
/// (sampled every quarter pixel).
fn segment_inside(m: &Mask, a: (i64, i64), b: (i64, i64)) -> bool {
    let (pa, pb) = (centre(a), centre(b));
    let len = ((pa.0 - pb.0).powi(2) + (pa.1 - pb.1).powi(2)).sqrt();
    let steps = (len * 4.0).ceil().max(1.0) as usize;
    (0..=steps).all(|k| {
        let t = k as f64 / steps as f64;
        let x = pa.0 + t * (pb.0 - pa.0);
        let y = pa.1 + t * (pb.1 - pa.1);
        m.get(x.floor() as i64, y.floor() as i64)
    })
}

/// Cuts `m` along the digital segment a–b into the two largest pieces, then
/// hands every other pixel (the cut, crumbs) to the side most of its
/// 8-neighbours belong to. `None` when the cut does not separate the mask.
fn cut_along(m: &Mask, a: (i64, i64), b: (i64, i64)) -> Option<(Mask, Mask)> {
    let win = m.bbox()?;
    let mut bits = m.crop(win).window_bits().to_vec();
    let inside = |x: i64, y: i64| {
        x >= win.x0 as i64 && y >= win.y0 as i64 && x < win.x1() as i64 && y < win.y1() as i64
    };
    for (x, y) in line4(a, b) {
        if inside(x, y) {
            bits[((y - win.y0 as i64) * win.w as i64 + x - win.x0 as i64) as usize] = 0;
        }
    }
    let (piece, sizes) = pieces(&bits, win.w as usize, win.h as usize);
    if sizes.len() < 2 {
        return None;
    }
    let mut order: Vec<usize> = (0..sizes.len()).collect();
    order.sort_by_key(|&k| std::cmp::Reverse(sizes[k]));
    let (first, second) = (order[0] as u32 + 1, order[1] as u32 + 1);
    let mut labels = Labels {
        m,
        win,
        lab: m
            .crop(win)
            .window_bits()
            .iter()
            .zip(&piece)
            .map(|(&set, &p)| match p {
                _ if set == 0 => 0,
                p if p == first => 1,
                p if p == second => 2,
                _ => FREE,
            })
            .collect(),
    };
    labels.grow();
    Some((labels.mask_of(1), labels.mask_of(2)))
}

/// 8-connected labelling of a row-major 0/1 window by flood fill: each set
/// pixel's piece number (from 1; 0 for background) and each piece's size.
fn pieces(bits: &[u8], w: usize, h: usize) -> (Vec<u32>, Vec<usize>) {
    let mut label = vec![0u32; bits.len()];
    let mut sizes = Vec::new();
    let mut stack = Vec::new();
    for start in 0..bits.len() {
        if bits[start] == 0 || label[start] != 0 {
            continue;
        }
        sizes.push(0);
        let id = sizes.len() as u32;
        label[start] = id;
        stack.push(start);
        while let Some(i) = stack.pop() {
            sizes[id as usize - 1] += 1;
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            for (dx, dy) in NEIGHBOURS {
                let (nx, ny) = (x + dx, y + dy);
                if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                    continue;
                }
                let j = ny as usize * w + nx as usize;
                if bits[j] != 0 && label[j] == 0 {
                    label[j] = id;
                    stack.push(j);
                }
            }
        }
    }
    (label, sizes)
}

/// Side labels over a mask's window: 0 background, 1 and 2 the sides,
/// `FREE` a mask pixel not yet handed to a side.
struct Labels<'a> {
    m: &'a Mask,
    win: Rect,
    lab: Vec<u8>,
}

const FREE: u8 = 255;

impl Labels<'_> {
    fn idx(&self, x: i64, y: i64) -> Option<usize> {
        let w = &self.win;
        let inside = x >= w.x0 as i64 && y >= w.y0 as i64 && x < w.x1() as i64 && y < w.y1() as i64;
        inside.then(|| ((y - w.y0 as i64) * w.w as i64 + x - w.x0 as i64) as usize)
    }

    /// Rounds of majority vote among labelled 8-neighbours, each round reading
    /// the previous one's labels, until every mask pixel has a side (the mask
    /// is connected, so every free pixel is eventually reached). Ties go to
    /// side 1.
    fn grow(&mut self) {
        loop {
            let mut changes = Vec::new();
            let mut free_left = false;
            for (i, &l) in self.lab.iter().enumerate() {
                if l != FREE {
                    continue;
                }
                free_left = true;
                let x = self.win.x0 as i64 + (i as u32 % self.win.w) as i64;
                let y = self.win.y0 as i64 + (i as u32 / self.win.w) as i64;
                let mut votes = [0u32; 3];
                for (dx, dy) in NEIGHBOURS {
                    if let Some(j) = self.idx(x + dx, y + dy) {
                        if let l @ 1..=2 = self.lab[j] {
                            votes[l as usize] += 1;
                        }
                    }
                }
                if votes[1] + votes[2] > 0 {
                    changes.push((i, if votes[2] > votes[1] { 2 } else { 1 }));
                }
            }
            if !free_left || changes.is_empty() {
                return;
            }
            for (i, l) in changes {
                self.lab[i] = l;
            }
        }
    }

    fn mask_of(&self, label: u8) -> Mask {
        let bits = self.lab.iter().map(|&l| (l == label) as u8).collect();
        Mask::from_window(self.m.width(), self.m.height(), self.win, bits).tight()
    }
}

const NEIGHBOURS: [(i64, i64); 8] = [
    (-1, -1),
    (0, -1),
    (1, -1),
    (-1, 0),
    (1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
];

/// Undoes cuts that the order of splitting made unnecessary: while two
/// touching parts have a union with `concave < τ`, the pair whose union is the
/// least concave is merged. A U-shaped jaw cut first across its base can
/// otherwise end as three parts or two depending on pixel noise; merging
/// makes the decomposition (close to) minimal, hence stable.
fn merge_needless_cuts(parts: &mut Vec<(Mask, Option<RBox>)>, tau: f64) {
    loop {
        let mut best: Option<(f64, usize, usize, Mask, Concavity)> = None;
        for i in 0..parts.len() {
            for j in i + 1..parts.len() {
                if !touch(&parts[i].0, &parts[j].0) {
                    continue;
                }
                let union = parts[i].0.or(&parts[j].0);
                let conc = Concavity::of(&union);
                let c = conc.max();
                if c < tau && best.as_ref().is_none_or(|b| c < b.0) {
                    best = Some((c, i, j, union, conc));
                }
            }
        }
        let Some((_, i, j, union, conc)) = best else {
            return;
        };
        parts.swap_remove(j);
        parts[i] = (union, conc.min_area_box());
    }
}

/// Halves, in place, every part whose box is more than `r` times as long as
/// it is wide, and the halves again, while there is room under `max_parts`
/// and both halves keep `min_side` pixels.
fn halve_elongated(
    parts: &mut Vec<(Mask, Option<RBox>)>,
    cuts: &mut Vec<Cut>,
    r: f64,
    max_parts: usize,
    min_side: f64,
) {
    let mut k = 0;
    while k < parts.len() {
        let halves = parts[k]
            .1
            .filter(|b| parts.len() < max_parts && b.w.max(b.h) > r * b.w.min(b.h))
            .and_then(|b| cut_across(&parts[k].0, &b))
            .filter(|(a, b, _)| a.area().min(b.area()) as f64 >= min_side);
        match halves {
            Some((a, b, cut)) => {
                let (ra, rb) = (min_area_box(&a), min_area_box(&b));
                parts[k] = (a, ra);
                parts.push((b, rb));
                cuts.push(cut);
            }
            None => k += 1,
        }
    }
}

/// The cut of `m` along the chord through the centre of its box `b`,
/// parallel to the box's short side: the two sides and the segment. The
/// segment runs 2 px past the mask on either side, since a slanted border
/// can pass a path round the chord's last inside pixel. `None` when the
/// centre is not in the mask (a curved part) or the chord does not separate
/// it.
fn cut_across(m: &Mask, b: &RBox) -> Option<(Mask, Mask, Cut)> {
    let (u, v) = b.axes();
    let d = if b.w >= b.h { v } else { u };
    let px = |t: f64| {
        let x = (b.cx + t * d.0).floor() as i64;
        let y = (b.cy + t * d.1).floor() as i64;
        (x, y)
    };
    let inside = |t: f64| {
        let (x, y) = px(t);
        m.get(x, y)
    };
    if !inside(0.0) {
        return None;
    }
    let end = |sign: f64| {
        let mut t = 0.0;
        while inside(sign * (t + 0.5)) {
            t += 0.5;
        }
        px(sign * (t + 2.0))
    };
    let (a, z) = (end(-1.0), end(1.0));
    let (one, two) = cut_along(m, a, z)?;
    Some((one, two, (centre(a), centre(z))))
}

/// Whether the pixels along a cut and their 4-neighbours meet more than one
/// part (a cut undone by merging lies inside one).
fn separates(cut: &Cut, parts: &[(Mask, Option<RBox>)]) -> bool {
    let px = |p: (f64, f64)| (p.0.floor() as i64, p.1.floor() as i64);
    let mut seen = None;
    for (x, y) in line4(px(cut.0), px(cut.1)) {
        for (nx, ny) in [(x, y), (x - 1, y), (x + 1, y), (x, y - 1), (x, y + 1)] {
            if let Some(k) = parts.iter().position(|(m, _)| m.get(nx, ny)) {
                if seen.is_some_and(|s| s != k) {
                    return true;
                }
                seen = Some(k);
            }
        }
    }
    false
}

/// Whether two disjoint masks share a pixel edge.
fn touch(a: &Mask, b: &Mask) -> bool {
    let (Some(ra), Some(rb)) = (a.bbox(), b.bbox()) else {
        return false;
    };
    let near = ra.intersect(&rb.grow(1, a.width(), a.height()));
    if near.is_empty() {
        return false;
    }
    a.crop(near).pixels().any(|(x, y)| {
        let (x, y) = (x as i64, y as i64);
        b.get(x - 1, y) || b.get(x + 1, y) || b.get(x, y - 1) || b.get(x, y + 1)
    })
}

/// Adds a stray component to the part whose centroid is nearest its own (it
/// becomes its own part when there is none yet).
fn attach_to_nearest(parts: &mut Vec<(Mask, Option<RBox>)>, crumb: Mask) {
    let c = crumb.centroid().unwrap_or_default();
    let d2 = |m: &Mask| {
        let p = m.centroid().unwrap_or_default();
        (p.0 - c.0).powi(2) + (p.1 - c.1).powi(2)
    };
    let nearest = (0..parts.len()).min_by(|&a, &b| d2(&parts[a].0).total_cmp(&d2(&parts[b].0)));
    let merged = match nearest {
        Some(k) => parts.swap_remove(k).0.or(&crumb),
        None => crumb,
    };
    let rbox = min_area_box(&merged);
    parts.push((merged, rbox));
}

/// Orders parts by angle around the instance centroid, counter-clockwise on
/// screen from the principal axis oriented towards the heavier tail.
fn sort_canonically(parts: &mut [(Mask, Option<RBox>)], instance: &Mask) {
    let Some((ax, ay, cx, cy)) = oriented_axis(instance) else {
        return;
    };
    let angle = |m: &Mask| {
        let (px, py) = m.centroid().unwrap_or((cx, cy));
        let (rx, ry) = (px - cx, py - cy);
        // y points down: counter-clockwise on screen is clockwise in (x, y).
        let a = (ax * ry - ay * rx).atan2(ax * rx + ay * ry);
        (-a).rem_euclid(std::f64::consts::TAU)
    };
    parts.sort_by(|(a, _), (b, _)| angle(a).total_cmp(&angle(b)).then(b.area().cmp(&a.area())));
}

/// The unit principal axis of the pixels (largest second moment) with the sign
/// that makes the third moment along it non-negative, and the centroid.
fn oriented_axis(m: &Mask) -> Option<(f64, f64, f64, f64)> {
    let (cx, cy) = m.centroid()?;
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for (x, y) in m.pixels() {
        let (dx, dy) = (x as f64 + 0.5 - cx, y as f64 + 0.5 - cy);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let (ax, ay) = (theta.cos(), theta.sin());
    let skew: f64 = m
        .pixels()
        .map(|(x, y)| ((x as f64 + 0.5 - cx) * ax + (y as f64 + 0.5 - cy) * ay).powi(3))
        .sum();
    let s = if skew < 0.0 { -1.0 } else { 1.0 };
    Some((s * ax, s * ay, cx, cy))
}

/// The part targets of one instance: its complete mask (amodal where known)
/// is split, and each part is intersected with the visible mask.
pub fn decouple(complete: &Mask, visible: &Mask, p: &Params) -> (Decomposition, Vec<Part>) {
    let dec = split(complete, p);
    let parts = part_targets(&dec, visible, p);
    (dec, parts)
}

/// φ, φ̂, u, v, rotated box and visible mask of each complete part.
pub fn part_targets(dec: &Decomposition, visible: &Mask, p: &Params) -> Vec<Part> {
    let phi: Vec<(f64, f64)> = dec
        .parts
        .iter()
        .map(|m| m.centroid().unwrap_or_default())
        .collect();
    dec.parts
        .iter()
        .zip(&dec.rboxes)
        .enumerate()
        .map(|(i, (m, rbox))| {
            let vis = m.and(visible);
            let f = phi[i];
            let fh = vis.centroid().unwrap_or(f);
            let v = (0..phi.len())
                .filter(|&j| j != i)
                .map(|j| [phi[j].0 - f.0, phi[j].1 - f.1])
                .collect();
            let area = vis.area();
            let need = (p.mask_min_px as f64).max(p.mask_min_frac * m.area() as f64);
            Part {
                segmentation: crate::rle::mask_to_json(&vis),
                centre: [f.0, f.1],
                visible_centre: [fh.0, fh.1],
                u: [f.0 - fh.0, f.1 - fh.1],
                v,
                rbox: rbox.map(|b| b.to_array()).unwrap_or_default(),
                area: area as f64,
                has_mask: area as f64 >= need,
            }
        })
        .collect()
}

/// [`RBox::min_area_of_mask`] at a fraction of the cost: from the hull of the
/// outer border pixels' centres (see [`Concavity::min_area_box`]).
pub fn min_area_box(m: &Mask) -> Option<RBox> {
    box_of_contours(&outer_contours(m))
}

fn box_of_contours(outers: &[Vec<(i64, i64)>]) -> Option<RBox> {
    let centres: Vec<(f64, f64)> = outers.iter().flatten().map(|&p| centre(p)).collect();
    RBox::min_area_of_points(&pixel_corners(&convex_hull(&centres)))
}
