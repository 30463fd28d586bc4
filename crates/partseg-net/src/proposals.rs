//! RPN outputs → rotated proposals: per level, the top-scoring anchors are
//! decoded, degenerate boxes dropped, rotated NMS applied; the levels are
//! then merged by score (detectron2's `find_top_rrpn_proposals`).

use partseg_core::rbox::{nms, RBox};
use rayon::prelude::*;

/// One level's RPN output for one image, on the CPU.
pub struct LevelOutput<'a> {
    /// Objectness logits, one per anchor.
    pub logits: &'a [f32],
    /// Anchor `k` moved by its box deltas, asked only for the anchors
    /// ranked into the `pre_nms` best (inference computes the deltas of
    /// those alone).
    pub boxes: &'a (dyn Fn(usize) -> RBox + Sync),
}

/// Boxes smaller than this (pixels) on either side are dropped.
const MIN_SIDE: f64 = 1.0;

/// The proposals of one image, best first, with their objectness logits.
pub fn proposals(
    levels: &[LevelOutput],
    pre_nms: usize,
    post_nms: usize,
    nms_thresh: f64,
) -> Vec<(RBox, f32)> {
    // Levels are independent until the final ranking: one task each.
    let mut all: Vec<(RBox, f32)> = levels
        .par_iter()
        .flat_map_iter(|lv| level_proposals(lv, pre_nms, post_nms, nms_thresh))
        .collect();
    all.sort_by(|a, b| b.1.total_cmp(&a.1));
    all.truncate(post_nms);
    all
}

/// [`proposals`] of levels given as their logits and, per level, the
/// function that gives the box of anchor `k` ([`LevelOutput`]).
pub fn proposals_of<F>(
    logits: &[Vec<f32>],
    boxes: &[F],
    pre_nms: usize,
    post_nms: usize,
    nms_thresh: f64,
) -> Vec<(RBox, f32)>
where
    F: Fn(usize) -> RBox + Sync,
{
    let levels: Vec<LevelOutput> = logits
        .iter()
        .zip(boxes)
        .map(|(logits, boxes)| LevelOutput { logits, boxes })
        .collect();
    proposals(&levels, pre_nms, post_nms, nms_thresh)
}

/// The `pre_nms` best anchors of one level, decoded and suppressed; at
/// most `post_nms` survive (no more of one level can reach the final
/// `post_nms`).
fn level_proposals(
    lv: &LevelOutput,
    pre_nms: usize,
    post_nms: usize,
    nms_thresh: f64,
) -> Vec<(RBox, f32)> {
    let mut order: Vec<usize> = (0..lv.logits.len()).collect();
    let k = pre_nms.min(order.len());
    if k == 0 {
        return Vec::new();
    }
    order.select_nth_unstable_by(k - 1, |&a, &b| lv.logits[b].total_cmp(&lv.logits[a]));
    order.truncate(k);
    let mut boxes = Vec::with_capacity(k);
    let mut scores = Vec::with_capacity(k);
    for &i in &order {
        let b = (lv.boxes)(i);
        let finite = b.to_array().iter().all(|v| v.is_finite());
        if finite && b.w >= MIN_SIDE && b.h >= MIN_SIDE {
            boxes.push(b);
            scores.push(lv.logits[i] as f64);
        }
    }
    nms(&boxes, &scores, nms_thresh, post_nms)
        .into_iter()
        .map(|i| (boxes[i], scores[i] as f32))
        .collect()
}

pub fn deltas_at(flat: &[f32], i: usize) -> [f64; 5] {
    std::array::from_fn(|k| flat[5 * i + k] as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::NetConfig;

    #[test]
    fn decodes_suppresses_and_ranks() {
        let anchors = [
            RBox::new(10.0, 10.0, 8.0, 8.0, 0.0),
            RBox::new(11.0, 10.0, 8.0, 8.0, 0.0),
            RBox::new(40.0, 10.0, 8.0, 8.0, 0.0),
            RBox::new(70.0, 10.0, 8.0, 8.0, 0.0),
        ];
        let logits = [2.0, 1.0, 0.5, 3.0];
        // Anchor 2 is stretched to 16 wide and turned by 0.5 rad.
        let mut deltas = vec![0.0f32; 20];
        deltas[12] = 2f32.ln();
        deltas[14] = 0.5;
        let coder = NetConfig::preset("tiny", 1, 1).unwrap().rpn_coder();
        let table = |k: usize| coder.decode(&anchors[k], deltas_at(&deltas, k));
        let lv = LevelOutput {
            logits: &logits,
            boxes: &table,
        };
        let p = proposals(&[lv], 4, 10, 0.5);
        let idx: Vec<f32> = p.iter().map(|x| x.1).collect();
        assert_eq!(idx, vec![3.0, 2.0, 0.5], "anchor 1 suppressed by anchor 0");
        let b = p[2].0;
        assert!((b.w - 16.0).abs() < 1e-6 && (b.angle - 0.5f64.to_degrees()).abs() < 1e-4);
        // pre_nms keeps the best two only.
        let lv = LevelOutput {
            logits: &logits,
            boxes: &table,
        };
        assert_eq!(proposals(&[lv], 2, 10, 0.5).len(), 2);
    }
}
