//! Label decoupling on known shapes: part counts, the τ guarantee, exact
//! partition of the mask and the offset identities.

use partseg_core::concavity::concavity;
use partseg_core::decouple::{decouple, split, Decomposition, Params};
use partseg_core::mask::{Mask, Rect};
use partseg_core::rle::json_to_mask;

const W: u32 = 160;
const H: u32 = 120;

/// Union of rectangles `(x0, y0, x1, y1)` (in the shape's own frame), rotated
/// by `deg` about `(cx, cy)` and rasterised at pixel centres.
fn shape(rects: &[(f64, f64, f64, f64)], deg: f64, cx: f64, cy: f64) -> Mask {
    let (s, c) = deg.to_radians().sin_cos();
    Mask::from_fn(W, H, Rect::new(0, 0, W, H), |x, y| {
        let (dx, dy) = (x as f64 + 0.5 - cx, y as f64 + 0.5 - cy);
        let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
        rects
            .iter()
            .any(|&(x0, y0, x1, y1)| u >= x0 && u < x1 && v >= y0 && v < y1)
    })
}

fn rectangle(deg: f64) -> Mask {
    shape(&[(-40.0, -10.0, 40.0, 10.0)], deg, 80.0, 60.0)
}
fn l_shape(deg: f64) -> Mask {
    shape(
        &[(-30.0, -30.0, -16.0, 30.0), (-30.0, 16.0, 30.0, 30.0)],
        deg,
        80.0,
        60.0,
    )
}
fn t_shape(deg: f64) -> Mask {
    shape(
        &[(-35.0, -30.0, 35.0, -16.0), (-7.0, -16.0, 7.0, 35.0)],
        deg,
        80.0,
        60.0,
    )
}
fn u_shape(deg: f64) -> Mask {
    shape(
        &[
            (-30.0, -30.0, -16.0, 30.0),
            (16.0, -30.0, 30.0, 30.0),
            (-30.0, 16.0, 30.0, 30.0),
        ],
        deg,
        80.0,
        60.0,
    )
}
fn disc(r: f64) -> Mask {
    Mask::from_fn(W, H, Rect::new(0, 0, W, H), |x, y| {
        (x as f64 + 0.5 - 80.0).powi(2) + (y as f64 + 0.5 - 60.0).powi(2) < r * r
    })
}

/// Parts are disjoint, their union is the mask, and each has concave < τ.
fn assert_valid(mask: &Mask, d: &Decomposition) {
    let total: u64 = d.parts.iter().map(|p| p.area()).sum();
    assert_eq!(total, mask.area(), "parts do not add up to the mask");
    let union = d.parts.iter().fold(Mask::empty(W, H), |u, p| u.or(p));
    assert_eq!(&union, mask, "union of parts differs from the mask");
    // Every cut left in the record separates two parts of a connected mask.
    assert_eq!(d.cuts.len() + 1, d.parts.len(), "cuts {:?}", d.cuts);
    for p in &d.parts {
        assert!(p.area() > 0);
        let c = concavity(p);
        assert!(c < d.tau, "part concavity {c} ≥ τ {}", d.tau);
    }
}

fn count(mask: &Mask) -> usize {
    let d = split(mask, &Params::default());
    assert_valid(mask, &d);
    d.parts.len()
}

#[test]
fn convex_shapes_stay_whole() {
    for deg in [0.0, 17.0, 45.0, 90.0] {
        assert_eq!(count(&rectangle(deg)), 1, "rectangle at {deg}°");
    }
    for r in [3.0, 10.0, 40.0] {
        assert_eq!(count(&disc(r)), 1, "disc of radius {r}");
    }
}

#[test]
fn an_l_gives_two_parts_at_every_angle() {
    for deg in [0.0, 10.0, 33.0, 60.0, 90.0, 135.0, 200.0] {
        assert_eq!(count(&l_shape(deg)), 2, "L at {deg}°");
    }
}

/// A T is cut from one inner corner to the other, across the stem's root
/// (both end points deep): bar + stem.
#[test]
fn a_t_gives_two_parts() {
    for deg in [0.0, 25.0, 90.0, 160.0] {
        let m = t_shape(deg);
        let d = split(&m, &Params::default());
        assert_valid(&m, &d);
        assert_eq!(d.parts.len(), 2, "T at {deg}°");
    }
}

/// With `max_elongation`, a straight bar (no concavity for τ to cut) is
/// halved across its long axis until no part is longer than that many times
/// its width: a 1:12 bar into four 1:3 quarters of equal area.
#[test]
fn max_elongation_halves_a_bar_into_equal_pieces() {
    for deg in [0.0, 20.0, 45.0, 90.0, 118.0] {
        let m = shape(&[(-60.0, -5.0, 60.0, 5.0)], deg, 80.0, 60.0);
        let p = Params {
            max_elongation: Some(4.0),
            ..Params::default()
        };
        let d = split(&m, &p);
        assert_valid(&m, &d);
        assert_eq!(d.parts.len(), 4, "bar at {deg}°: {:?}", d.rboxes);
        for (part, rbox) in d.parts.iter().zip(&d.rboxes) {
            let b = rbox.unwrap();
            assert!(b.w.max(b.h) <= 4.0 * b.w.min(b.h), "{b:?} at {deg}°");
            let share = part.area() as f64 / m.area() as f64;
            assert!((share - 0.25).abs() < 0.03, "share {share} at {deg}°");
        }
        assert_eq!(count(&m), 1, "without it the bar stays whole");
    }
    // Below the limit a part stays whole, and `max_parts` caps the halving.
    let whole = Params {
        max_elongation: Some(4.5),
        ..Params::default()
    };
    assert_eq!(split(&rectangle(17.0), &whole).parts.len(), 1);
    let capped = Params {
        max_elongation: Some(1.0),
        max_parts: 3,
        ..Params::default()
    };
    let m = rectangle(30.0);
    let d = split(&m, &capped);
    assert_valid(&m, &d);
    assert_eq!(d.parts.len(), 3);
}

/// A U is cut across each arm above the base: two arms and the base.
#[test]
fn a_u_gives_three_parts() {
    for deg in [0.0, 30.0, 90.0, 250.0] {
        assert_eq!(count(&u_shape(deg)), 3, "U at {deg}°");
    }
}

#[test]
fn offsets_close_the_loop_and_fully_visible_parts_have_no_u() {
    let m = u_shape(20.0);
    let (dec, parts) = decouple(&m, &m, &Params::default());
    assert_eq!(parts.len(), 3);
    for (i, p) in parts.iter().enumerate() {
        assert_eq!(p.u, [0.0, 0.0]);
        assert_eq!(p.centre, p.visible_centre);
        assert!(p.has_mask);
        assert_eq!(p.v.len(), parts.len() - 1);
        let others = (0..parts.len()).filter(|&j| j != i);
        for (v, j) in p.v.iter().zip(others) {
            let q = parts[j].centre;
            assert!((p.centre[0] + v[0] - q[0]).abs() < 1e-9);
            assert!((p.centre[1] + v[1] - q[1]).abs() < 1e-9);
        }
        let vis = json_to_mask(&p.segmentation).unwrap();
        assert_eq!(vis, dec.parts[i]);
        assert_eq!(p.area, vis.area() as f64);
    }
}

#[test]
fn occlusion_moves_the_visible_centre_and_can_remove_the_mask_target() {
    let m = l_shape(0.0);
    // Hide everything right of x = 70: the horizontal arm loses most of itself.
    let visible = m.and_not(&Mask::from_fn(W, H, Rect::new(70, 0, 90, H), |_, _| true));
    let (dec, parts) = decouple(&m, &visible, &Params::default());
    assert_eq!(parts.len(), 2);
    for (p, whole) in parts.iter().zip(&dec.parts) {
        let vis = whole.and(&visible);
        let (fx, fy) = whole.centroid().unwrap();
        assert_eq!(p.centre, [fx, fy]);
        if let Some((hx, hy)) = vis.centroid() {
            assert_eq!(p.visible_centre, [hx, hy]);
            assert!((p.u[0] - (fx - hx)).abs() < 1e-12 && (p.u[1] - (fy - hy)).abs() < 1e-12);
        }
    }
    assert!(
        parts.iter().any(|p| p.u[0] > 1.0),
        "the cut arm's u points right"
    );
    // Hide one arm completely: that part keeps its place but has no mask.
    let arm = dec
        .parts
        .iter()
        .max_by_key(|p| p.bbox().unwrap().w)
        .unwrap();
    let (_, parts) = decouple(&m, &m.and_not(arm), &Params::default());
    let hidden: Vec<_> = parts.iter().filter(|p| !p.has_mask).collect();
    assert_eq!(hidden.len(), 1);
    assert_eq!(hidden[0].area, 0.0);
    assert_eq!(hidden[0].u, [0.0, 0.0]);
}

#[test]
fn the_part_order_is_the_same_for_a_rotated_copy() {
    // An asymmetric L (one long arm): the part listed first is the same
    // physical part (same area) whatever the rotation.
    let asym = |deg| {
        shape(
            &[(-40.0, -20.0, -26.0, 25.0), (-40.0, 11.0, 45.0, 25.0)],
            deg,
            80.0,
            60.0,
        )
    };
    let first = |deg| split(&asym(deg), &Params::default()).parts[0].area() as f64;
    let a0 = first(0.0);
    for deg in [30.0, 95.0, 180.0, 260.0] {
        assert!((first(deg) - a0).abs() / a0 < 0.1, "order flips at {deg}°");
    }
}

#[test]
fn awkward_masks_never_panic_and_still_partition() {
    let params = Params::default();
    let ring = Mask::from_fn(W, H, Rect::new(0, 0, W, H), |x, y| {
        let r2 = (x as f64 + 0.5 - 80.0).powi(2) + (y as f64 + 0.5 - 60.0).powi(2);
        (15.0 * 15.0..35.0 * 35.0).contains(&r2)
    });
    let neck = shape(
        &[
            (-50.0, -20.0, -10.0, 20.0),
            (-10.0, 0.0, 10.0, 1.0),
            (10.0, -20.0, 50.0, 20.0),
        ],
        0.0,
        80.0,
        60.0,
    );
    let two_pieces =
        rectangle(0.0).and_not(&Mask::from_fn(W, H, Rect::new(75, 0, 10, H), |_, _| true));
    let corner_l = Mask::from_fn(W, H, Rect::new(0, 0, 40, 40), |x, y| x < 8 || y < 8);
    let pixel = Mask::from_fn(W, H, Rect::new(10, 10, 1, 1), |_, _| true);
    let sliver = Mask::from_fn(W, H, Rect::new(0, 50, W, 1), |_, _| true);
    let whole = Mask::from_fn(W, H, Rect::new(0, 0, W, H), |_, _| true);
    let cases = [
        ("ring", ring.clone()),
        ("neck", neck.clone()),
        ("two pieces", two_pieces.clone()),
        ("L in the image corner", corner_l.clone()),
        ("one pixel", pixel),
        ("one-pixel line", sliver),
        ("whole image", whole),
        ("empty", Mask::empty(W, H)),
    ];
    for (name, m) in &cases {
        let d = split(m, &params);
        let total: u64 = d.parts.iter().map(|p| p.area()).sum();
        assert_eq!(total, m.area(), "{name}");
        let union = d.parts.iter().fold(Mask::empty(W, H), |u, p| u.or(p));
        assert_eq!(&union, m, "{name}");
        let _ = decouple(m, m, &params);
    }
    assert_eq!(
        split(&ring, &params).parts.len(),
        1,
        "holes are not concavity"
    );
    assert_eq!(split(&neck, &params).parts.len(), 2, "the neck is cut");
    assert_eq!(
        split(&two_pieces, &params).parts.len(),
        2,
        "one part per piece"
    );
    assert_eq!(split(&corner_l, &params).parts.len(), 2);
}

#[test]
fn the_fast_rotated_box_equals_the_exact_one() {
    use partseg_core::decouple::min_area_box;
    use partseg_core::rbox::RBox;
    for m in [l_shape(33.0), u_shape(250.0), disc(10.0), rectangle(17.0)] {
        let (a, b) = (
            min_area_box(&m).unwrap(),
            RBox::min_area_of_mask(&m).unwrap(),
        );
        for (x, y) in a.to_array().iter().zip(b.to_array()) {
            assert!((x - y).abs() < 1e-9, "{a:?} vs {b:?}");
        }
    }
}
