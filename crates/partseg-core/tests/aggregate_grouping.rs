//! Part aggregation on decoupled ground truth: exact regrouping, the
//! two-sided confirmation of links, and the scores of incomplete objects.

use partseg_core::aggregate::{
    bidirectional, bidirectional_groups, hungarian, HungarianParams, Instance, Params, PartPred,
};
use partseg_core::decouple::{decouple, Params as DecoupleParams};
use partseg_core::mask::{Mask, Rect};
use partseg_core::rle::json_to_mask;

const W: u32 = 200;
const H: u32 = 120;

fn l_at(x0: u32, y0: u32) -> Mask {
    Mask::from_fn(W, H, Rect::new(x0, y0, 50, 50), move |x, y| {
        x < x0 + 12 || y >= y0 + 38
    })
}

fn bar_at(x0: u32, y0: u32) -> Mask {
    Mask::from_fn(W, H, Rect::new(x0, y0, 40, 12), |_, _| true)
}

/// The decoupled parts of each object as perfect predictions.
fn oracle(objects: &[(Mask, u64)]) -> Vec<PartPred> {
    let mut out = Vec::new();
    for (m, class) in objects {
        let (_, parts) = decouple(m, m, &DecoupleParams::default());
        for p in parts {
            out.push(PartPred {
                mask: json_to_mask(&p.segmentation).unwrap(),
                score: 0.9,
                class: *class,
                visible_centre: (p.visible_centre[0], p.visible_centre[1]),
                u: (p.u[0], p.u[1]),
                v: p.v.iter().map(|v| (v[0], v[1])).collect(),
            });
        }
    }
    out
}

#[test]
fn touching_objects_are_regrouped_exactly() {
    // Two Ls side by side, touching, and a bar: 2 + 2 + 1 parts.
    let objects = [(l_at(10, 10), 1), (l_at(60, 10), 1), (bar_at(120, 30), 2)];
    let parts = oracle(&objects);
    assert_eq!(parts.len(), 5);
    let p = Params {
        close_radius: 0,
        ..Params::default()
    };
    let inst = bidirectional(&parts, &p);
    assert_eq!(inst.len(), 3);
    for (m, class) in &objects {
        let hit = inst.iter().find(|i| &i.mask == m).expect("object found");
        assert_eq!(hit.class, *class);
        assert!((hit.score - 0.9).abs() < 1e-12);
    }
}

#[test]
fn closing_fills_the_seam_between_parts_without_growing_the_object() {
    let objects = [(l_at(10, 10), 1)];
    let mut parts = oracle(&objects);
    // Open a one-pixel seam along the cut, as a network's part masks would.
    let seam = parts[0].mask.dilate(1).and(&parts[1].mask);
    parts[1].mask = parts[1].mask.and_not(&seam);
    let inst = bidirectional(&parts, &Params::default());
    assert_eq!(inst.len(), 1);
    assert!(inst[0].mask.iou(&objects[0].0) > 0.99);
}

/// The parts and score of each instance, in input order.
fn summary(inst: &[Instance]) -> Vec<(Vec<usize>, f64)> {
    inst.iter().map(|i| (i.parts.clone(), i.score)).collect()
}

#[test]
fn unpaired_parts_rank_by_completeness_or_drop_by_the_papers_rule() {
    let mut parts = oracle(&[(l_at(10, 10), 1), (bar_at(120, 30), 2)]);
    // A stray part that claims a sibling nobody confirms.
    let mut stray = parts[2].clone();
    stray.mask = bar_at(120, 80);
    stray.visible_centre = (140.0, 86.0);
    stray.v = vec![(-120.0, -40.0)];
    parts.push(stray);
    // Break the L's confirmation from one end: part 1 no longer points back.
    let mut one_sided = parts.clone();
    one_sided[1].v = vec![(50.0, 50.0)];
    // The L is whole, the bar is a one-part object, the stray claims two parts.
    assert_eq!(
        summary(&bidirectional(&parts, &Params::default())),
        [(vec![0, 1], 0.9), (vec![2], 0.9), (vec![3], 0.45)]
    );
    // An unconfirmed link leaves both L parts unpaired: half an L each.
    assert_eq!(
        summary(&bidirectional(&one_sided, &Params::default())),
        [
            (vec![0], 0.45),
            (vec![1], 0.45),
            (vec![2], 0.9),
            (vec![3], 0.45)
        ]
    );
    let paper = Params {
        drop_unpaired: true,
        ..Params::default()
    };
    let kept = |inst: Vec<Instance>| inst.into_iter().map(|i| i.parts).collect::<Vec<_>>();
    assert_eq!(kept(bidirectional(&parts, &paper)), [vec![0, 1], vec![2]]);
    assert_eq!(kept(bidirectional(&one_sided, &paper)), [vec![2]]);
    let hung = HungarianParams {
        drop_unpaired: true,
        ..HungarianParams::default()
    };
    assert!(hungarian(&parts, &hung).iter().all(|i| i.parts != [3]));
}

#[test]
fn noisy_offsets_within_epsilon_still_match() {
    let mut parts = oracle(&[(l_at(10, 10), 1), (l_at(60, 10), 1)]);
    for (k, p) in parts.iter_mut().enumerate() {
        let s = if k % 2 == 0 { 1.0 } else { -1.0 };
        p.u = (p.u.0 + 2.0 * s, p.u.1 - 1.5 * s);
    }
    let inst = bidirectional(&parts, &Params::default());
    assert_eq!(inst.len(), 2);
    let groups = bidirectional_groups(
        &parts,
        &Params {
            eps: 1.0,
            ..Params::default()
        },
    );
    assert_eq!(groups.len(), 4, "ε below the error links nothing");
}

#[test]
fn score_is_the_mean_of_the_parts() {
    let mut parts = oracle(&[(l_at(10, 10), 3)]);
    parts[0].score = 0.9;
    parts[1].score = 0.5;
    let inst = bidirectional(&parts, &Params::default());
    assert_eq!(inst.len(), 1);
    assert!((inst[0].score - 0.7).abs() < 1e-12);
    assert_eq!(inst[0].class, 3);
}

#[test]
fn parts_of_two_classes_are_never_linked() {
    // One L whose two parts the network gave two classes: their offsets
    // agree, but an object's parts share its class, so neither grouping
    // method joins them.
    let mut parts = oracle(&[(l_at(10, 10), 1)]);
    parts[1].class = 2;
    let inst = bidirectional(&parts, &Params::default());
    assert_eq!(
        inst.iter().map(|i| i.parts.clone()).collect::<Vec<_>>(),
        [vec![0], vec![1]]
    );
    let hung = hungarian(&parts, &HungarianParams::default());
    assert_eq!(hung.len(), 2);
    // Of one class again, both join them.
    parts[1].class = 1;
    assert_eq!(bidirectional(&parts, &Params::default()).len(), 1);
    assert_eq!(hungarian(&parts, &HungarianParams::default()).len(), 1);
}

#[test]
fn the_hungarian_baseline_groups_well_separated_objects() {
    let objects = [(l_at(10, 10), 1), (l_at(120, 40), 1), (bar_at(80, 100), 2)];
    let parts = oracle(&objects);
    let inst = hungarian(
        &parts,
        &HungarianParams {
            close_radius: 0,
            ..HungarianParams::default()
        },
    );
    assert_eq!(inst.len(), 3);
    for (m, _) in &objects {
        assert!(inst.iter().any(|i| &i.mask == m));
    }
}

#[test]
fn a_link_that_would_exceed_the_predicted_part_count_is_refused() {
    // Two touching Ls; part 2 (of the second L) also claims part 1 (of the
    // first) with a link as good as its true one: its union with either L
    // would make a 3-part object of 2-part predictions, so the more certain
    // true links win and the objects stay apart.
    let objects = [(l_at(10, 10), 1), (l_at(60, 10), 1)];
    let mut parts = oracle(&objects);
    let (c1, c2) = (parts[1].centre(), parts[2].centre());
    parts[2].v.push((c1.0 - c2.0, c1.1 - c2.1));
    parts[1].v.push((c2.0 - c1.0 + 0.5, c2.1 - c1.1));
    for p in &mut parts[1..3] {
        p.v.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    // Both now predict N = 3; their partners predict N = 2 and cap the groups.
    let inst = bidirectional(
        &parts,
        &Params {
            close_radius: 0,
            ..Params::default()
        },
    );
    assert_eq!(inst.len(), 2);
    for (m, _) in &objects {
        assert!(inst.iter().any(|i| &i.mask == m));
    }
}

/// A 12×12 square part at `x0` of `class` with visible centre = complete
/// centre and the given v's.
fn square(x0: u32, class: u64, v: Vec<(f64, f64)>) -> PartPred {
    PartPred {
        mask: Mask::from_fn(W, H, Rect::new(x0, 10, 12, 12), |_, _| true),
        score: 0.9,
        class,
        visible_centre: (x0 as f64 + 6.0, 16.0),
        u: (0.0, 0.0),
        v,
    }
}

#[test]
fn class_part_counts_let_chains_form_and_keep_single_part_classes() {
    // Three parts in a row whose ends see only their neighbour (as far
    // siblings outside a network's context would be), and a one-part object
    // of class 2 with a spurious v.
    let parts = vec![
        square(10, 1, vec![(20.0, 0.0)]),
        square(30, 1, vec![(-20.0, 0.0), (20.0, 0.0)]),
        square(50, 1, vec![(-20.0, 0.0)]),
        square(120, 2, vec![(30.0, 30.0)]),
    ];
    let inst = bidirectional(&parts, &Params::default());
    assert_eq!(
        summary(&inst),
        [(vec![0, 1], 0.6), (vec![2], 0.45), (vec![3], 0.45)],
        "by predicted counts, an end part caps its object at 2 parts, \
         while the middle part's count (3) makes the pair two thirds of one"
    );
    let known = Params {
        class_parts: [(1, 3), (2, 1)].into(),
        ..Params::default()
    };
    let inst = bidirectional(&parts, &known);
    assert_eq!(summary(&inst), [(vec![0, 1, 2], 0.9), (vec![3], 0.9)]);
    // The class count still refuses a third part; completeness follows it.
    let two = Params {
        class_parts: [(1, 2)].into(),
        ..Params::default()
    };
    assert_eq!(
        summary(&bidirectional(&parts, &two)),
        [(vec![0, 1], 0.9), (vec![2], 0.45), (vec![3], 0.45)]
    );
}

#[test]
fn a_score_weight_lets_sure_parts_link_before_a_weak_one_fills_the_cap() {
    // Two-part objects. A and B are sure and link with errors of 1 px each
    // way; a weak fragment C links to B exactly. Ordered by error alone, C
    // takes B's second place and A is left alone; with the score term, A–B
    // goes first and C is left alone.
    let mut parts = vec![
        square(10, 1, vec![(21.0, 0.0)]),
        square(30, 1, vec![(-21.0, 0.0), (20.0, 0.0)]),
        square(50, 1, vec![(-20.0, 0.0)]),
    ];
    parts[2].score = 0.3;
    let by_error = Params {
        class_parts: [(1, 2)].into(),
        ..Params::default()
    };
    assert_eq!(
        bidirectional_groups(&parts, &by_error),
        [vec![0], vec![1, 2]]
    );
    let by_score = Params {
        score_weight: 4.0,
        ..by_error
    };
    assert_eq!(
        bidirectional_groups(&parts, &by_score),
        [vec![0, 1], vec![2]]
    );
}
