//! Rotated boxes `(cx, cy, w, h, angle°)` in detectron2's `RotatedBoxes`
//! convention, so that boxes, IoUs and regression targets can be checked
//! against detectron2 and mmcv.
//!
//! Convention: image coordinates (x right, y down); `angle` in degrees,
//! counter-clockwise *as seen on screen*. The box's `w` side runs along the
//! unit vector `u = (cos θ, −sin θ)` and its `h` side along `v = (sin θ, cos θ)`,
//! which are exactly the axes of detectron2's `get_rotated_vertices`.
//!
//! Boxes made here from masks or points ([`RBox::min_area_of_points`]) are in a
//! canonical form: `w ≥ h`, `angle ∈ (−90, 90]`, and squares with
//! `angle ∈ (−45, 45]`. Boxes from other sources are taken as they are; every
//! function accepts any angle.

use crate::hull::{convex_hull, polygon_area};
use crate::mask::Mask;
use serde::{Deserialize, Serialize};

/// A rotated rectangle: centre, side lengths, angle in degrees (CCW on screen).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RBox {
    pub cx: f64,
    pub cy: f64,
    pub w: f64,
    pub h: f64,
    pub angle: f64,
}

/// Boxes with less area than this have IoU 0 with everything (detectron2 uses
/// the same cut-off), so zero-area and NaN boxes never produce NaN.
const MIN_AREA: f64 = 1e-14;

/// detectron2's `_DEFAULT_SCALE_CLAMP = ln(1000 / 16)`: the largest log-scale
/// delta applied when decoding, so a wild prediction cannot overflow `exp`.
const SCALE_CLAMP: f64 = 4.135_166_556_742_356;

type Pt = (f64, f64);

fn cross(o: Pt, a: Pt, b: Pt) -> f64 {
    (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
}

/// An angle in degrees brought into `[−180, 180)`.
fn wrap180(a: f64) -> f64 {
    (a + 180.0).rem_euclid(360.0) - 180.0
}

impl RBox {
    pub fn new(cx: f64, cy: f64, w: f64, h: f64, angle: f64) -> RBox {
        RBox {
            cx,
            cy,
            w,
            h,
            angle,
        }
    }

    /// `[cx, cy, w, h, angle]`, the layout of COCO files and of detectron2 tensors.
    pub fn to_array(&self) -> [f64; 5] {
        [self.cx, self.cy, self.w, self.h, self.angle]
    }
    pub fn from_array(a: [f64; 5]) -> RBox {
        RBox::new(a[0], a[1], a[2], a[3], a[4])
    }

    pub fn area(&self) -> f64 {
        self.w * self.h
    }

    /// Unit vectors of the `w` and `h` sides on screen, `u` and `v`.
    pub fn axes(&self) -> (Pt, Pt) {
        let (s, c) = self.angle.to_radians().sin_cos();
        ((c, -s), (s, c))
    }

    /// Image-axes vector `(x, y)` on this box's [`RBox::axes`]: its `u` and
    /// `v` components.
    pub fn to_local(&self, (x, y): Pt) -> Pt {
        let (u, v) = self.axes();
        (x * u.0 + y * u.1, x * v.0 + y * v.1)
    }

    /// The inverse of [`RBox::to_local`]: `p·u + q·v` in image axes.
    pub fn from_local(&self, (p, q): Pt) -> Pt {
        let (u, v) = self.axes();
        (p * u.0 + q * v.0, p * u.1 + q * v.1)
    }

    /// The four corners in detectron2's order: `c + w/2·u + h/2·v`,
    /// `c + w/2·u − h/2·v`, then their reflections through the centre.
    pub fn corners(&self) -> [(f64, f64); 4] {
        let (u, v) = self.axes();
        let (a, b) = (self.w / 2.0, self.h / 2.0);
        let p0 = (self.cx + a * u.0 + b * v.0, self.cy + a * u.1 + b * v.1);
        let p1 = (self.cx + a * u.0 - b * v.0, self.cy + a * u.1 - b * v.1);
        [
            p0,
            p1,
            (2.0 * self.cx - p0.0, 2.0 * self.cy - p0.1),
            (2.0 * self.cx - p1.0, 2.0 * self.cy - p1.1),
        ]
    }

    /// Half extents of the axis-aligned bounding box.
    fn half_extents(&self) -> Pt {
        let (s, c) = self.angle.to_radians().sin_cos();
        let (a, b) = (self.w.abs() / 2.0, self.h.abs() / 2.0);
        (a * c.abs() + b * s.abs(), a * s.abs() + b * c.abs())
    }

    /// The axis-aligned bounding box `[x0, y0, x1, y1]`.
    pub fn bounds(&self) -> [f64; 4] {
        let (ex, ey) = self.half_extents();
        [self.cx - ex, self.cy - ey, self.cx + ex, self.cy + ey]
    }

    /// The tightest box enclosing the pixel squares of `mask` (not just their
    /// centres, so a 1-pixel mask gives a 1 × 1 box); `None` when empty.
    pub fn min_area_of_mask(mask: &Mask) -> Option<RBox> {
        RBox::min_area_of_points(&row_end_corners(mask))
    }

    /// The minimum-area box enclosing `pts`, in canonical form (see the module
    /// docs); `None` when no point is finite. One point gives a 0 × 0 box, two
    /// a segment of height 0.
    ///
    /// The minimum-area enclosing rectangle has a side on an edge of the convex
    /// hull (Freeman & Shapira 1975), so every hull edge's orientation is tried
    /// and the best kept. That is O(h²) in the hull size h, which for a mask is
    /// its few hundred hull vertices at most, so the bookkeeping of true
    /// rotating calipers (O(h)) would buy nothing measurable.
    pub fn min_area_of_points(pts: &[(f64, f64)]) -> Option<RBox> {
        let finite: Vec<Pt> = pts
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        let hull = convex_hull(&finite);
        match hull.len() {
            0 => None,
            1 => Some(RBox::new(hull[0].0, hull[0].1, 0.0, 0.0, 0.0)),
            n => {
                let mut best: Option<(f64, RBox)> = None;
                for i in 0..n {
                    let (area, b) = box_along_edge(&hull, hull[i], hull[(i + 1) % n]);
                    // A relative margin keeps the first of equal candidates, so
                    // rounding noise cannot flip an axis-aligned box to 90°.
                    if best.is_none_or(|(a, _)| area < a * (1.0 - 1e-12)) {
                        best = Some((area, b));
                    }
                }
                best.map(|(_, b)| b)
            }
        }
    }
}

/// The outer corners of each row's first and last set pixel. Every other
/// pixel square of a row lies between those two, so these points have the
/// same convex hull as all the mask's pixel squares, at 4 points per row
/// rather than per boundary pixel ([`Mask::boundary_corners`]).
fn row_end_corners(mask: &Mask) -> Vec<Pt> {
    let win = mask.window();
    let mut pts = Vec::new();
    for (i, row) in mask.window_bits().chunks(win.w.max(1) as usize).enumerate() {
        let (Some(a), Some(b)) = (
            row.iter().position(|&v| v != 0),
            row.iter().rposition(|&v| v != 0),
        ) else {
            continue;
        };
        let y = (win.y0 as usize + i) as f64;
        let (x0, x1) = (
            (win.x0 as usize + a) as f64,
            (win.x0 as usize + b + 1) as f64,
        );
        pts.extend([(x0, y), (x0, y + 1.0), (x1, y), (x1, y + 1.0)]);
    }
    pts
}

/// The bounding box of `hull` with one side parallel to edge `p → q`, and its area.
fn box_along_edge(hull: &[Pt], p: Pt, q: Pt) -> (f64, RBox) {
    let len = ((q.0 - p.0).powi(2) + (q.1 - p.1).powi(2)).sqrt();
    let e = ((q.0 - p.0) / len, (q.1 - p.1) / len);
    let n = (-e.1, e.0);
    let (mut lo_e, mut hi_e, mut lo_n, mut hi_n) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in hull {
        let (pe, pn) = (x * e.0 + y * e.1, x * n.0 + y * n.1);
        lo_e = lo_e.min(pe);
        hi_e = hi_e.max(pe);
        lo_n = lo_n.min(pn);
        hi_n = hi_n.max(pn);
    }
    let (me, mn) = ((lo_e + hi_e) / 2.0, (lo_n + hi_n) / 2.0);
    let (cx, cy) = (me * e.0 + mn * n.0, me * e.1 + mn * n.1);
    let (le, ln) = (hi_e - lo_e, hi_n - lo_n);
    let (w, h, u) = if le >= ln { (le, ln, e) } else { (ln, le, n) };
    (le * ln, canonical(cx, cy, w, h, u))
}

/// The box with `w ≥ h` along unit vector `u`, angle folded into (−90, 90]
/// (into (−45, 45] for squares, whose sides are interchangeable).
fn canonical(cx: f64, cy: f64, w: f64, h: f64, u: Pt) -> RBox {
    // u = (cos θ, −sin θ); `+ 0.0` turns a −0° into 0°.
    let mut a = (-u.1).atan2(u.0).to_degrees() + 0.0;
    let half_turn = if w - h <= 1e-9 * w { 90.0 } else { 180.0 };
    while a > half_turn / 2.0 {
        a -= half_turn;
    }
    while a <= -half_turn / 2.0 {
        a += half_turn;
    }
    RBox::new(cx, cy, w, h, a)
}

/// How far below a threshold an IoU bound may fall and still pass
/// [`PreparedBox::may_reach`]: far above the bounds' rounding, far below
/// any difference of IoU that matters.
const BOUND_SLACK: f64 = 1e-9;

/// A box made ready for many IoUs: corners in positive (shoelace)
/// orientation, area, axis-aligned bounds `[x0, y0, x1, y1]`, and its
/// centre, unit side directions and half sides (for [`PreparedBox::side_cover`]).
pub struct PreparedBox {
    poly: [Pt; 4],
    area: f64,
    bounds: [f64; 4],
    centre: Pt,
    axes: [Pt; 2],
    half: [f64; 2],
}

impl PreparedBox {
    pub fn new(b: &RBox) -> PreparedBox {
        let mut poly = b.corners();
        if polygon_area(&poly) < 0.0 {
            poly.reverse();
        }
        let (u, v) = b.axes();
        PreparedBox {
            poly,
            area: b.area().abs(),
            bounds: b.bounds(),
            centre: (b.cx, b.cy),
            axes: [u, v],
            half: [b.w.abs() / 2.0, b.h.abs() / 2.0],
        }
    }

    /// This box moved by `(dx, dy)`: the lattice of anchors prepares one box
    /// per anchor kind and moves it to each cell, no trigonometry per anchor.
    /// Equal to preparing the moved box up to rounding of the last bit.
    pub fn moved(&self, dx: f64, dy: f64) -> PreparedBox {
        let b = &self.bounds;
        PreparedBox {
            poly: self.poly.map(|(x, y)| (x + dx, y + dy)),
            area: self.area,
            bounds: [b[0] + dx, b[1] + dy, b[2] + dx, b[3] + dy],
            centre: (self.centre.0 + dx, self.centre.1 + dy),
            axes: self.axes,
            half: self.half,
        }
    }

    /// The box's area, `|w·h|`.
    pub fn area(&self) -> f64 {
        self.area
    }

    /// An upper bound of the IoU with `o`, 0 when the boxes do not overlap
    /// and NaN for NaN areas: the least of that of the axis-aligned bounds
    /// ([`iou_bound`]) and that of each box's own frame
    /// ([`PreparedBox::side_cover`]), far tighter for turned boxes. Dense
    /// proposals and anchors make many near but barely overlapping pairs,
    /// and this costs a small part of the polygon clipping.
    pub fn iou_upper(&self, o: &PreparedBox) -> f64 {
        let aabb = iou_bound(&self.bounds, self.area, &o.bounds, o.area);
        if aabb.is_nan() || aabb <= 0.0 {
            return aabb;
        }
        // Each cover is at most its box's area: the union stays positive.
        let inter = self.side_cover(o).min(o.side_cover(self));
        aabb.min(inter / (self.area + o.area - inter))
    }

    /// Whether the IoU with `o` can reach `t` (a test of upper bounds, no
    /// clipping), cheapest bound first: min / max of the areas (the IoU
    /// when one box holds the other; most anchors are of another size than
    /// a given part), then the axis-aligned bounds', then the side covers'
    /// ([`PreparedBox::iou_upper`]). NaN areas never reach. The bounds are
    /// held to `t` less [`BOUND_SLACK`]: for axis-aligned boxes they are
    /// the IoU itself, and their rounding (of corners moved by
    /// [`PreparedBox::moved`], say) must not drop a pair whose IoU is `t`.
    pub fn may_reach(&self, o: &PreparedBox, t: f64) -> bool {
        self.areas_may_reach(o, t) && {
            let t = t - BOUND_SLACK;
            iou_bound(&self.bounds, self.area, &o.bounds, o.area) >= t && self.iou_upper(o) >= t
        }
    }

    /// The first test of [`PreparedBox::may_reach`], on the areas alone
    /// (the IoU is at most the smaller over the larger): it needs no
    /// position, so it can rule out a whole kind of anchors at once.
    pub fn areas_may_reach(&self, o: &PreparedBox, t: f64) -> bool {
        let (lo, hi) = (self.area.min(o.area), self.area.max(o.area));
        lo >= (t - BOUND_SLACK) * hi
    }

    /// Whether the IoU exceeds `thresh`, clipping only when its upper
    /// bounds may ([`PreparedBox::may_reach`]). NaN areas fail the test
    /// and are never suppressed, as with iou().
    fn iou_exceeds(&self, o: &PreparedBox, thresh: f64) -> bool {
        self.may_reach(o, thresh) && self.iou(o) > thresh
    }

    /// Whether the axis-aligned bounds meet (touching included).
    fn bounds_meet(&self, o: &PreparedBox) -> bool {
        let (a, b) = (self.bounds, o.bounds);
        a[0] <= b[2] && b[0] <= a[2] && a[1] <= b[3] && b[1] <= a[3]
    }

    /// An upper bound of the area common to this box and `o`: in this
    /// box's frame the common part lies inside this box and inside `o`'s
    /// extent along each of this box's sides, a rectangle.
    fn side_cover(&self, o: &PreparedBox) -> f64 {
        let d = (o.centre.0 - self.centre.0, o.centre.1 - self.centre.1);
        let dot = |a: Pt, n: Pt| a.0 * n.0 + a.1 * n.1;
        (0..2)
            .map(|k| {
                let n = self.axes[k];
                let reach =
                    o.half[0] * dot(o.axes[0], n).abs() + o.half[1] * dot(o.axes[1], n).abs();
                let at = dot(d, n);
                ((at + reach).min(self.half[k]) - (at - reach).max(-self.half[k])).max(0.0)
            })
            .product()
    }

    /// IoU, 0 for (near) zero or NaN areas; boxes whose bounds do not meet
    /// are rejected before any clipping.
    fn iou(&self, o: &PreparedBox) -> f64 {
        if !(self.area > MIN_AREA && o.area > MIN_AREA) {
            return 0.0;
        }
        if !self.bounds_meet(o) {
            return 0.0;
        }
        let inter = clip_area(&self.poly, &o.poly);
        (inter / (self.area + o.area - inter)).clamp(0.0, 1.0)
    }
}

/// An upper bound of the IoU of two boxes from their axis-aligned bounds
/// (`[x0, y0, x1, y1]`, [`RBox::bounds`]) and areas: the intersection is at
/// most that of the bounds and at most the smaller area. The first, cheapest
/// test of [`PreparedBox::iou_upper`].
fn iou_bound(a: &[f64; 4], area_a: f64, b: &[f64; 4], area_b: f64) -> f64 {
    let w = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let h = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = (w * h).min(area_a.min(area_b));
    inter / (area_a + area_b - inter)
}

/// The part of convex polygon `poly` on the left of the directed line `p → q`
/// (one Sutherland–Hodgman step), into `out`. Points on the line count as
/// inside, so touching polygons give a zero-area sliver, never a NaN.
fn clip_half_plane(poly: &[Pt], p: Pt, q: Pt, out: &mut Vec<Pt>) {
    out.clear();
    let n = poly.len();
    for i in 0..n {
        let (prev, cur) = (poly[(i + n - 1) % n], poly[i]);
        let (dp, dc) = (cross(p, q, prev), cross(p, q, cur));
        if (dp >= 0.0) != (dc >= 0.0) {
            // Opposite signs: dp − dc is not zero.
            let t = dp / (dp - dc);
            out.push((prev.0 + t * (cur.0 - prev.0), prev.1 + t * (cur.1 - prev.1)));
        }
        if dc >= 0.0 {
            out.push(cur);
        }
    }
}

/// The area common to two positively oriented convex quadrilaterals.
fn clip_area(a: &[Pt; 4], b: &[Pt; 4]) -> f64 {
    let (mut poly, mut next) = (Vec::with_capacity(16), Vec::with_capacity(16));
    poly.extend_from_slice(a);
    for i in 0..4 {
        if poly.len() < 3 {
            return 0.0;
        }
        clip_half_plane(&poly, b[i], b[(i + 1) % 4], &mut next);
        std::mem::swap(&mut poly, &mut next);
    }
    if poly.len() < 3 {
        0.0
    } else {
        polygon_area(&poly).abs()
    }
}

/// The exact area common to two rotated boxes (convex polygon clipping).
pub fn intersection_area(a: &RBox, b: &RBox) -> f64 {
    clip_area(&PreparedBox::new(a).poly, &PreparedBox::new(b).poly)
}

/// Intersection over union of two rotated boxes, in `[0, 1]`; 0 when either
/// has (near) zero or NaN area. Both boxes are first shifted so that their
/// centres' midpoint is the origin, as detectron2 does, which keeps the
/// polygon arithmetic precise far from the image origin.
pub fn iou(a: &RBox, b: &RBox) -> f64 {
    let (sx, sy) = ((a.cx + b.cx) / 2.0, (a.cy + b.cy) / 2.0);
    let a = RBox::new(a.cx - sx, a.cy - sy, a.w, a.h, a.angle);
    let b = RBox::new(b.cx - sx, b.cy - sy, b.w, b.h, b.angle);
    PreparedBox::new(&a).iou(&PreparedBox::new(&b))
}

/// Greedy rotated non-maximum suppression, as detectron2's `nms_rotated`:
/// visiting boxes by descending score (NaN scores last, ties in index order),
/// keep a box unless its IoU with an already kept box exceeds `thresh`.
/// Returns the kept indices by descending score, the first `max_keep` of
/// them: the visit stops there, since the boxes after them rank below
/// (callers that truncate the result anyway skip that work). Panics if the
/// slices differ in length (a caller's bug, not user input).
///
/// Corners and bounds are computed once per box, not once per pair; image
/// coordinates are small enough for f64 that the centring [`iou`] does is not
/// needed here. Kept boxes are bucketed by their bounds ([`BoundsGrid`]), so
/// a box is compared only with kept boxes whose bounds meet its own: a dense
/// scene's 4 000 proposals a level keep ~1 500, and comparing each with every
/// kept one cost 40–60 ms.
pub fn nms(boxes: &[RBox], scores: &[f64], thresh: f64, max_keep: usize) -> Vec<usize> {
    assert_eq!(boxes.len(), scores.len(), "nms: one score per box");
    let key = |i: usize| {
        if scores[i].is_nan() {
            f64::NEG_INFINITY
        } else {
            scores[i]
        }
    };
    let mut order: Vec<usize> = (0..boxes.len()).collect();
    order.sort_by(|&i, &j| key(j).total_cmp(&key(i)));
    let prepared: Vec<PreparedBox> = boxes.iter().map(PreparedBox::new).collect();
    let mut keep: Vec<usize> = Vec::new();
    let mut seen = vec![usize::MAX; boxes.len()];
    // Boxes whose bounds do not meet have an IoU of 0, which suppresses only
    // below a threshold of 0: then every pair is compared. Cells as wide as
    // the median box: larger boxes span a few cells, and a few large boxes
    // do not coarsen the grid for all (cells as wide as the largest box
    // made a query scan a third of the kept boxes of an RPN level).
    let mut grid = (thresh >= 0.0).then(|| {
        let mut extents: Vec<f64> = prepared
            .iter()
            .map(|p| &p.bounds)
            .filter(|b| finite(b))
            .map(|b| (b[2] - b[0]).max(b[3] - b[1]))
            .collect();
        let mid = extents.len() / 2;
        let median = match extents.is_empty() {
            true => 0.0,
            false => *extents.select_nth_unstable_by(mid, f64::total_cmp).1,
        };
        BoundsGrid::new(&prepared, median)
    });
    for i in order {
        if keep.len() >= max_keep {
            break;
        }
        let p = &prepared[i];
        // A kept box filed under several of the cells `p` touches is
        // tested once; boxes whose bounds miss `p`'s have an IoU of 0.
        let suppressed = match &grid {
            Some(g) => g.near(p).any(|k| {
                let fresh = std::mem::replace(&mut seen[k], i) != i;
                fresh && prepared[k].bounds_meet(p) && prepared[k].iou_exceeds(p, thresh)
            }),
            None => keep.iter().any(|&k| prepared[k].iou_exceeds(p, thresh)),
        };
        if !suppressed {
            keep.push(i);
            if let Some(g) = &mut grid {
                g.insert(i, p);
            }
        }
    }
    keep
}

/// Box indices bucketed on a uniform grid by their axis-aligned bounds:
/// each box sits in every cell its bounds touch, so two boxes whose bounds
/// meet (touching included) share a cell, and a query looks only at the
/// boxes of the cells its own bounds touch. Boxes with non-finite bounds
/// meet no other box (their IoU bound is 0 or NaN) and are left out.
pub struct BoundsGrid {
    origin: [f64; 2],
    cell: f64,
    cols: usize,
    rows: usize,
    cells: Vec<Vec<usize>>,
}

impl BoundsGrid {
    /// An empty grid over the region the finite bounds of `region` span
    /// (bounds beyond it meet nothing inserted from it), cells `cell` wide
    /// or wider: at most about 4 per box of `region`, 4096 a side.
    pub fn new(region: &[PreparedBox], cell: f64) -> BoundsGrid {
        let (mut lo, mut hi, mut n) = ([f64::MAX; 2], [f64::MIN; 2], 0);
        for b in region.iter().map(|p| &p.bounds).filter(|b| finite(b)) {
            lo = [lo[0].min(b[0]), lo[1].min(b[1])];
            hi = [hi[0].max(b[2]), hi[1].max(b[3])];
            n += 1;
        }
        if n == 0 {
            (lo, hi) = ([0.0; 2], [0.0; 2]);
        }
        let span = [hi[0] - lo[0], hi[1] - lo[1]];
        let cell = cell
            .max((span[0] * span[1] / (4 * n + 16) as f64).sqrt())
            .max(span[0].max(span[1]) / 4096.0)
            .max(1e-9);
        let (cols, rows) = ((span[0] / cell) as usize + 1, (span[1] / cell) as usize + 1);
        BoundsGrid {
            origin: lo,
            cell,
            cols,
            rows,
            cells: vec![Vec::new(); cols * rows],
        }
    }

    /// The cells `[c0, c1] × [r0, r1]` that bounds `b` touch; `None` when
    /// they are not finite or miss the grid's region.
    fn span(&self, b: &[f64; 4]) -> Option<[usize; 4]> {
        let at = |v: f64, o: f64| ((v - o) / self.cell).floor();
        let (c0, c1) = (at(b[0], self.origin[0]), at(b[2], self.origin[0]));
        let (r0, r1) = (at(b[1], self.origin[1]), at(b[3], self.origin[1]));
        let (cm, rm) = ((self.cols - 1) as f64, (self.rows - 1) as f64);
        if !(finite(b) && c1 >= 0.0 && r1 >= 0.0 && c0 <= cm && r0 <= rm) {
            return None;
        }
        let clamp = |v: f64, m: f64| v.clamp(0.0, m) as usize;
        Some([clamp(c0, cm), clamp(c1, cm), clamp(r0, rm), clamp(r1, rm)])
    }

    /// Files box `i` under the cells its bounds touch.
    pub fn insert(&mut self, i: usize, b: &PreparedBox) {
        if let Some([c0, c1, r0, r1]) = self.span(&b.bounds) {
            for r in r0..=r1 {
                for c in c0..=c1 {
                    self.cells[r * self.cols + c].push(i);
                }
            }
        }
    }

    /// The boxes filed under the cells that `b`'s bounds touch: every box
    /// whose bounds meet `b`'s, some more than once.
    pub fn near<'a>(&'a self, b: &PreparedBox) -> impl Iterator<Item = usize> + 'a {
        // Bounds that meet nothing: empty ranges.
        let [c0, c1, r0, r1] = self.span(&b.bounds).unwrap_or([1, 0, 1, 0]);
        (r0..=r1).flat_map(move |r| {
            (c0..=c1).flat_map(move |c| self.cells[r * self.cols + c].iter().copied())
        })
    }
}

fn finite(b: &[f64; 4]) -> bool {
    b.iter().all(|v| v.is_finite())
}

/// Solidity of a mask as DESIGN.md and the paper define it: the *minimum* over
/// orientations of mask area / area of the axis-aligned bounding box at that
/// orientation, in `(0, 1]`; 0 for an empty mask.
///
/// This is the fill an axis-aligned box-based segmenter sees in the worst pose
/// of the object in a bin, which is why thin objects count as low-solidity even
/// when a rotated box would fit them well (compare [`rotated_fill`]). The box
/// area at angle θ is that of the convex hull of the pixel squares; it is
/// searched on a 0.25° grid over [0°, 90°) (it has period 90°) and refined by a
/// golden-section search around the best grid angle, so the value is exact to
/// about 1e-6.
pub fn solidity(mask: &Mask) -> f64 {
    let area = mask.area() as f64;
    let hull = convex_hull(&row_end_corners(mask));
    if area == 0.0 || hull.len() < 3 {
        return if area > 0.0 { 1.0 } else { 0.0 };
    }
    let box_area = |deg: f64| {
        let (s, c) = deg.to_radians().sin_cos();
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for &(x, y) in &hull {
            let (u, v) = (c * x - s * y, s * x + c * y);
            (x0, x1, y0, y1) = (x0.min(u), x1.max(u), y0.min(v), y1.max(v));
        }
        (x1 - x0) * (y1 - y0)
    };
    const STEP: f64 = 0.25;
    let best = (0..(90.0 / STEP) as usize)
        .map(|i| i as f64 * STEP)
        .max_by(|&a, &b| box_area(a).total_cmp(&box_area(b)))
        .unwrap_or(0.0);
    let (mut lo, mut hi) = (best - STEP, best + STEP);
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..40 {
        let (a, b) = (hi - g * (hi - lo), lo + g * (hi - lo));
        if box_area(a) > box_area(b) {
            hi = b;
        } else {
            lo = a;
        }
    }
    let max_box = box_area(best).max(box_area((lo + hi) / 2.0));
    (area / max_box).min(1.0)
}

/// How well the tightest rotated box fits a mask: area over the area of
/// [`RBox::min_area_of_mask`], in `(0, 1]`; 0 for an empty mask. Parts are cut
/// so that this is high: it is what a rotated proposal sees.
pub fn rotated_fill(mask: &Mask) -> f64 {
    match RBox::min_area_of_mask(mask) {
        Some(b) if b.area() > 0.0 => mask.area() as f64 / b.area(),
        _ => 0.0,
    }
}

/// The axes on which a box delta measures the centre's shift.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DeltaAxes {
    /// The image's, as detectron2's `Box2BoxTransformRotated`: `(x' − x)/w`
    /// and `(y' − y)/h`. On a thin box turned 90° a shift across it is
    /// divided by its long side and one along it by its short side, so the
    /// error that costs IoU is the one the loss barely sees.
    #[default]
    Image,
    /// The source box's own, `u` and `v` (mmrotate's `proj_xy`): the shift
    /// along `u` over `w` and along `v` over `h`, the same at every angle.
    Box,
}

/// The parametrisation of box regression: detectron2's per-term weights
/// `(wx, wy, ww, wh, wa)` and the axes of the centre's shift.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoxCoder {
    pub weights: [f64; 5],
    pub axes: DeltaAxes,
}

impl BoxCoder {
    /// Regression targets from `src` to `dst`: `dx = wx·sx/w`, `dy = wy·sy/h`
    /// for the centre's shift `(sx, sy)` on [`BoxCoder::axes`],
    /// `dw = ww·ln(w'/w)`, `dh = wh·ln(h'/h)`, `da = wa·rad(angle' − angle)`
    /// with the angle difference first brought into `[−180, 180)`.
    pub fn encode(&self, src: &RBox, dst: &RBox) -> [f64; 5] {
        let [wx, wy, ww, wh, wa] = self.weights;
        let (sx, sy) = self.shift_to(src, (dst.cx - src.cx, dst.cy - src.cy));
        [
            wx * sx / src.w,
            wy * sy / src.h,
            ww * (dst.w / src.w).ln(),
            wh * (dst.h / src.h).ln(),
            wa * wrap180(dst.angle - src.angle).to_radians(),
        ]
    }

    /// The inverse of [`BoxCoder::encode`], as detectron2's `apply_deltas`:
    /// log-scale deltas are clamped at ln(1000/16) and the angle comes back
    /// in `[−180, 180)`.
    pub fn decode(&self, src: &RBox, deltas: [f64; 5]) -> RBox {
        let [wx, wy, ww, wh, wa] = self.weights;
        let dw = (deltas[2] / ww).min(SCALE_CLAMP);
        let dh = (deltas[3] / wh).min(SCALE_CLAMP);
        let (dx, dy) = self.shift_from(src, (deltas[0] / wx * src.w, deltas[1] / wy * src.h));
        RBox::new(
            src.cx + dx,
            src.cy + dy,
            dw.exp() * src.w,
            dh.exp() * src.h,
            wrap180((deltas[4] / wa).to_degrees() + src.angle),
        )
    }

    /// An image-axes shift on this coder's axes for box `b`.
    fn shift_to(&self, b: &RBox, d: Pt) -> Pt {
        match self.axes {
            DeltaAxes::Image => d,
            DeltaAxes::Box => b.to_local(d),
        }
    }

    /// The inverse of [`BoxCoder::shift_to`].
    fn shift_from(&self, b: &RBox, d: Pt) -> Pt {
        match self.axes {
            DeltaAxes::Image => d,
            DeltaAxes::Box => b.from_local(d),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mask::Rect;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn corners_follow_detectron2() {
        // θ = 90°: the w side points up on screen (CCW as seen).
        let c = RBox::new(10.0, 20.0, 4.0, 2.0, 90.0).corners();
        let want = [(11.0, 18.0), (9.0, 18.0), (9.0, 22.0), (11.0, 22.0)];
        for (p, q) in c.iter().zip(want) {
            assert!(close(p.0, q.0, 1e-12) && close(p.1, q.1, 1e-12), "{c:?}");
        }
    }

    #[test]
    fn local_axes_at_90_degrees_and_back() {
        // θ = 90°: u points up the screen, v to the right.
        let b = RBox::new(10.0, 20.0, 4.0, 2.0, 90.0);
        let (p, q) = b.to_local((3.0, -5.0));
        assert!(close(p, 5.0, 1e-12) && close(q, 3.0, 1e-12), "{p} {q}");
        let b = RBox::new(0.0, 0.0, 4.0, 2.0, -37.0);
        let (x, y) = b.from_local(b.to_local((1.25, -2.5)));
        assert!(close(x, 1.25, 1e-12) && close(y, -2.5, 1e-12), "{x} {y}");
    }

    #[test]
    fn iou_hand_cases() {
        let a = RBox::new(5.0, 5.0, 4.0, 2.0, 30.0);
        assert!(close(iou(&a, &a), 1.0, 1e-12));
        assert_eq!(iou(&a, &RBox::new(50.0, 5.0, 4.0, 2.0, 30.0)), 0.0);
        // Unit squares about one centre, one turned 45°: the common part is a
        // regular octagon of area 2√2 − 2, the union 4 − 2√2, IoU = 1/√2.
        let s = RBox::new(3.0, 3.0, 1.0, 1.0, 0.0);
        let r = RBox::new(3.0, 3.0, 1.0, 1.0, 45.0);
        assert!(close(
            intersection_area(&s, &r),
            2.0 * 2f64.sqrt() - 2.0,
            1e-12
        ));
        assert!(close(iou(&s, &r), 1.0 / 2f64.sqrt(), 1e-12));
        // Nested: the area ratio.
        let big = RBox::new(0.0, 0.0, 10.0, 6.0, 17.0);
        let small = RBox::new(0.5, -0.3, 3.0, 2.0, 17.0);
        assert!(close(iou(&big, &small), 6.0 / 60.0, 1e-12));
        // Touching along an edge.
        let l = RBox::new(0.0, 0.0, 2.0, 2.0, 0.0);
        let rt = RBox::new(2.0, 0.0, 2.0, 2.0, 0.0);
        assert!(close(iou(&l, &rt), 0.0, 1e-12));
        // The same box at angle + 180° is the same set.
        let flipped = RBox::new(5.0, 5.0, 4.0, 2.0, 210.0);
        assert!(close(iou(&a, &flipped), 1.0, 1e-12));
    }

    #[test]
    fn degenerate_boxes_give_zero_not_nan() {
        let a = RBox::new(0.0, 0.0, 4.0, 2.0, 10.0);
        for d in [
            RBox::new(0.0, 0.0, 0.0, 2.0, 10.0),
            RBox::new(0.0, 0.0, 4.0, 0.0, 0.0),
            RBox::new(0.0, 0.0, f64::NAN, 2.0, 0.0),
            RBox::new(f64::NAN, 0.0, 2.0, 2.0, 0.0),
        ] {
            assert_eq!(iou(&a, &d), 0.0, "{d:?}");
            assert_eq!(iou(&d, &a), 0.0, "{d:?}");
        }
        let far = RBox::new(1e7, 1e7, 3.0, 1.0, 33.0);
        assert!(close(iou(&far, &far), 1.0, 1e-9));
    }

    #[test]
    fn bounded_nms_equals_nms_by_every_iou() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        // Dense (every box meets many) to sparse (a few grid cells apart),
        // with boxes that touch edge to edge and boxes off to infinity.
        for span in [100.0, 100.0, 400.0, 2000.0].repeat(5) {
            let mut boxes: Vec<RBox> = (0..150)
                .map(|_| {
                    RBox::new(
                        rng.gen_range(0.0..span),
                        rng.gen_range(0.0..span),
                        rng.gen_range(3.0..60.0),
                        rng.gen_range(3.0..20.0),
                        rng.gen_range(-90.0..90.0),
                    )
                })
                .collect();
            boxes[7] = RBox::new(10.0, 10.0, 10.0, 10.0, 0.0);
            boxes[8] = RBox::new(20.0, 10.0, 10.0, 10.0, 0.0);
            boxes[9] = RBox::new(f64::INFINITY, 10.0, 10.0, 10.0, 0.0);
            boxes[10] = RBox::new(f64::NAN, 10.0, 10.0, 10.0, 0.0);
            let scores: Vec<f64> = (0..150).map(|_| rng.gen()).collect();
            for thresh in [-0.1, 0.0, 0.1, 0.5, 0.7] {
                let mut order: Vec<usize> = (0..150).collect();
                order.sort_by(|&i, &j| scores[j].total_cmp(&scores[i]));
                let mut want: Vec<usize> = Vec::new();
                for i in order {
                    if want.iter().all(|&k| iou(&boxes[k], &boxes[i]) <= thresh) {
                        want.push(i);
                    }
                }
                assert_eq!(
                    nms(&boxes, &scores, thresh, usize::MAX),
                    want,
                    "thresh {thresh}"
                );
                let k = want.len() / 2;
                assert_eq!(
                    nms(&boxes, &scores, thresh, k),
                    want[..k],
                    "thresh {thresh}, {k}"
                );
            }
        }
    }

    #[test]
    fn side_cover_and_iou_upper_bound_the_exact_values_and_are_tight_for_a_cross() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut random = || {
            RBox::new(
                rng.gen_range(0.0..60.0),
                rng.gen_range(0.0..60.0),
                rng.gen_range(1.0..60.0),
                rng.gen_range(1.0..20.0),
                rng.gen_range(-90.0..90.0),
            )
        };
        for _ in 0..2000 {
            let (a, b) = (random(), random());
            let (pa, pb) = (PreparedBox::new(&a), PreparedBox::new(&b));
            let exact = intersection_area(&a, &b);
            for cover in [pa.side_cover(&pb), pb.side_cover(&pa)] {
                assert!(cover >= exact - 1e-9, "{a:?} {b:?}: {cover} < {exact}");
            }
            let (upper, v) = (pa.iou_upper(&pb), iou(&a, &b));
            // Rectangles that do not overlap have a separating side (SAT).
            assert!(
                upper >= v - 1e-9 && (v > 0.0 || upper == 0.0),
                "{a:?} {b:?}"
            );
        }
        // Two 100 × 10 bars crossing at right angles, turned by 45°, share
        // 10 × 10; their axis-aligned bounds allow the whole bar.
        let (a, b) = (
            RBox::new(50.0, 50.0, 100.0, 10.0, 45.0),
            RBox::new(50.0, 50.0, 100.0, 10.0, -45.0),
        );
        let (pa, pb) = (PreparedBox::new(&a), PreparedBox::new(&b));
        assert!(close(pa.side_cover(&pb), 100.0, 1e-9));
        assert!(close(pb.side_cover(&pa), 100.0, 1e-9));
        assert!(close(
            iou_bound(&pa.bounds, pa.area, &pb.bounds, pb.area),
            1.0,
            1e-9
        ));
    }

    #[test]
    fn a_moved_prepared_box_is_the_prepared_moved_box() {
        let b = RBox::new(0.0, 0.0, 22.6, 11.3, -60.0);
        let (dx, dy) = (186.0, 94.0);
        let moved = PreparedBox::new(&b).moved(dx, dy);
        let direct = PreparedBox::new(&RBox::new(dx, dy, b.w, b.h, b.angle));
        let pts = |p: &PreparedBox| {
            let mut v: Vec<f64> = p.poly.iter().flat_map(|&(x, y)| [x, y]).collect();
            v.extend(p.bounds);
            v.extend([p.centre.0, p.centre.1, p.area]);
            v.extend(p.axes.iter().flat_map(|&(x, y)| [x, y]).chain(p.half));
            v
        };
        for (m, d) in pts(&moved).iter().zip(pts(&direct)) {
            assert!(close(*m, d, 1e-12), "{m} vs {d}");
        }
        assert_eq!(moved.area(), b.w * b.h);
    }

    #[test]
    fn nms_keeps_best_of_overlapping() {
        let boxes = [
            RBox::new(0.0, 0.0, 10.0, 4.0, 0.0),
            RBox::new(0.5, 0.0, 10.0, 4.0, 5.0),
            RBox::new(30.0, 0.0, 10.0, 4.0, 0.0),
            RBox::new(0.0, 0.0, 10.0, 4.0, 90.0),
        ];
        let scores = [0.5, 0.9, 0.8, f64::NAN];
        // Box 3 crosses box 1 (IoU ≈ 16/64 < 0.5), so it stays, last.
        assert_eq!(nms(&boxes, &scores, 0.5, usize::MAX), vec![1, 2, 3]);
        assert_eq!(nms(&boxes, &scores, 0.5, 2), vec![1, 2]);
        assert_eq!(nms(&boxes, &scores, 0.5, 0), Vec::<usize>::new());
        assert_eq!(nms(&boxes, &scores, 0.1, usize::MAX), vec![1, 2]);
    }

    #[test]
    fn min_area_box_of_pixels() {
        let one = Mask::from_fn(10, 10, Rect::new(3, 4, 1, 1), |_, _| true);
        assert_eq!(
            RBox::min_area_of_mask(&one),
            Some(RBox::new(3.5, 4.5, 1.0, 1.0, 0.0))
        );
        let bar = Mask::from_fn(30, 30, Rect::new(2, 5, 10, 4), |_, _| true);
        assert_eq!(
            RBox::min_area_of_mask(&bar),
            Some(RBox::new(7.0, 7.0, 10.0, 4.0, 0.0))
        );
        let tall = Mask::from_fn(30, 30, Rect::new(2, 5, 4, 10), |_, _| true);
        assert_eq!(
            RBox::min_area_of_mask(&tall),
            Some(RBox::new(4.0, 10.0, 10.0, 4.0, 90.0))
        );
        assert_eq!(RBox::min_area_of_mask(&Mask::empty(5, 5)), None);
        let seg = RBox::min_area_of_points(&[(0.0, 0.0), (3.0, 4.0)]).unwrap();
        assert!(close(seg.w, 5.0, 1e-12) && close(seg.h, 0.0, 1e-12));
    }

    #[test]
    fn row_ends_have_the_hull_of_all_pixel_squares() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for _ in 0..50 {
            let bits = (0..30 * 25).map(|_| rng.gen_bool(0.1) as u8).collect();
            let m = Mask::from_window(40, 30, Rect::new(3, 2, 30, 25), bits);
            let a = convex_hull(&row_end_corners(&m));
            let b = convex_hull(&m.boundary_corners());
            assert_eq!(a, b);
        }
    }

    #[test]
    fn min_area_box_of_rasterised_rotated_rectangles() {
        for (i, &angle) in [0.0, 12.0, 33.0, 45.0, 61.0, 89.0, -20.0, -75.0]
            .iter()
            .enumerate()
        {
            let truth = RBox::new(40.3 + i as f64, 37.8, 50.0, 14.0, angle);
            let m = Mask::from_fn(90, 80, Rect::new(0, 0, 90, 80), |x, y| {
                let (p, q) = truth.to_local((x as f64 + 0.5 - truth.cx, y as f64 + 0.5 - truth.cy));
                p.abs() <= truth.w / 2.0 && q.abs() <= truth.h / 2.0
            });
            let b = RBox::min_area_of_mask(&m).unwrap();
            // Pixel squares reach up to √2/2 beyond the centres they are drawn by.
            assert!(
                close(b.cx, truth.cx, 1.0) && close(b.cy, truth.cy, 1.0),
                "{b:?}"
            );
            assert!(
                close(b.w, truth.w, 1.5) && close(b.h, truth.h, 1.5),
                "{b:?}"
            );
            let da = wrap180(b.angle - truth.angle);
            assert!(da.abs() <= 2.0 || (da.abs() - 180.0).abs() <= 2.0, "{b:?}");
            assert!(b.w >= b.h && b.angle > -90.0 && b.angle <= 90.0);
        }
    }

    #[test]
    fn solidity_and_rotated_fill_of_square_bar_and_l() {
        // A square's worst orientation is 45°: its box is twice its area.
        let sq = Mask::from_fn(20, 20, Rect::new(3, 3, 7, 7), |_, _| true);
        assert!(close(solidity(&sq), 0.5, 1e-9));
        assert!(close(rotated_fill(&sq), 1.0, 1e-12));
        // A 16×2 bar at 45° fills 32 / (18/√2)² of its box.
        let bar = Mask::from_fn(20, 20, Rect::new(2, 9, 16, 2), |_, _| true);
        assert!(close(solidity(&bar), 32.0 / 162.0, 1e-9));
        assert!(close(rotated_fill(&bar), 1.0, 1e-12));
        // Two 10×2 bars meeting at a corner: 36 pixels in a 10×10 box (the
        // 45° candidate, 14.1 × 8.5, is larger, so it sets the solidity).
        let l = Mask::from_fn(20, 20, Rect::new(0, 0, 10, 10), |x, y| x < 2 || y < 2);
        assert_eq!(l.area(), 36);
        assert!(close(rotated_fill(&l), 0.36, 1e-12));
        // Its largest box (132.1110 px², by a 1e-4° brute-force scan of the
        // hull in Python) is at an oblique angle.
        assert!(close(solidity(&l), 36.0 / 132.111_025_509, 1e-6));
        assert_eq!(solidity(&Mask::empty(4, 4)), 0.0);
        assert_eq!(rotated_fill(&Mask::empty(4, 4)), 0.0);
    }

    const W: [f64; 5] = [10.0, 10.0, 5.0, 5.0, 1.0];

    fn coder(axes: DeltaAxes) -> BoxCoder {
        BoxCoder { weights: W, axes }
    }

    #[test]
    fn deltas_round_trip_and_wrap() {
        let src = RBox::new(30.0, 40.0, 20.0, 8.0, 170.0);
        let dst = RBox::new(33.0, 38.5, 26.0, 7.0, -175.0);
        for axes in [DeltaAxes::Image, DeltaAxes::Box] {
            let c = coder(axes);
            let d = c.encode(&src, &dst);
            // 170° → −175° is a 15° turn, not −345°.
            assert!(close(d[4], 15f64.to_radians(), 1e-12));
            let back = c.decode(&src, d);
            for (x, y) in back.to_array().iter().zip(dst.to_array()) {
                assert!(close(*x, y, 1e-9), "{axes:?}: {back:?}");
            }
            let huge = c.decode(&src, [0.0, 0.0, 1e3, 1e3, 0.0]);
            assert!(close(huge.w, src.w * 1000.0 / 16.0, 1e-6));
        }
        assert!(close(
            coder(DeltaAxes::Image).encode(&src, &dst)[0],
            10.0 * 3.0 / 20.0,
            1e-12
        ));
    }

    /// A 100 × 10 bar turned 90° (its w side runs up the screen) and the
    /// same bar 2 px to the right, across it: on the image's axes that is
    /// 2 / 100 of the long side, on the box's 2 / 10 of the short side.
    #[test]
    fn a_shift_across_a_turned_bar_is_measured_by_its_short_side() {
        let bar = RBox::new(50.0, 50.0, 100.0, 10.0, 90.0);
        let moved = RBox { cx: 52.0, ..bar };
        let image = coder(DeltaAxes::Image).encode(&bar, &moved);
        let own = coder(DeltaAxes::Box).encode(&bar, &moved);
        assert!(close(image[0], 10.0 * 2.0 / 100.0, 1e-12) && close(image[1], 0.0, 1e-12));
        assert!(close(own[0], 0.0, 1e-12) && close(own[1], 10.0 * 2.0 / 10.0, 1e-12));
    }

    /// Turning the whole picture leaves a box-axes delta as it was (and an
    /// unturned box's is the image-axes one).
    #[test]
    fn box_axes_deltas_do_not_change_when_the_picture_turns() {
        let src = RBox::new(30.0, 40.0, 60.0, 9.0, 20.0);
        let dst = RBox::new(33.0, 36.5, 66.0, 7.0, 26.0);
        let turn = |b: &RBox, deg: f64| {
            // CCW on screen (y down) about the origin.
            let (s, c) = deg.to_radians().sin_cos();
            RBox::new(
                b.cx * c + b.cy * s,
                -b.cx * s + b.cy * c,
                b.w,
                b.h,
                b.angle + deg,
            )
        };
        let own = coder(DeltaAxes::Box);
        let want = own.encode(&src, &dst);
        for deg in [-20.0, 35.0, 90.0, 137.0] {
            let got = own.encode(&turn(&src, deg), &turn(&dst, deg));
            for (g, w) in got.iter().zip(want) {
                assert!(close(*g, w, 1e-9), "{deg}°: {got:?} vs {want:?}");
            }
        }
        let flat = turn(&src, -20.0);
        let flat_dst = turn(&dst, -20.0);
        let image = coder(DeltaAxes::Image).encode(&flat, &flat_dst);
        for (g, w) in image.iter().zip(want) {
            assert!(close(*g, w, 1e-9), "{image:?} vs {want:?}");
        }
    }
}
