//! The sibling map: where the correlation head says a part's siblings are.
//!
//! The context square of a part ([`crate::detector::context_box`], turned
//! like the part) is divided into `G × G` cells in its frame. For each
//! cell the head predicts a logit — "a sibling's complete centre φ lies
//! in this cell" — and the centre's offset from the cell centre in cell
//! units. The v's of a part are the cells with probability ≥ a threshold,
//! best first, at most K = N_max − 1 of them: the cells are the v-slots and
//! their probabilities the validity.
//!
//! Every such cell, not only the local maxima: the siblings of a thin part
//! lie along its axis, a frame axis, often in neighbouring cells (a
//! wrench's five parts span 150 px, a cell is 21 px), and reading peaks
//! alone gave 98% of a wrench model's matched parts fewer v's than they
//! have siblings. Two cells on one sibling both link to it, which costs
//! nothing. Measured in session 20, each model tuned under each rule, test
//! AP50 / AP75 peaks → cells: wrench 0.527 / 0.197 → 0.546 / 0.227,
//! tri-sleeve 0.908 / 0.731 → 0.918 / 0.739, handle 0.792 / 0.548 → 0.784 /
//! 0.569; two-part objects have one sibling and do not change;
//! `models/default` untuned on 12 mixed scenes 0.684 / 0.357 → 0.692 /
//! 0.351 (validation 0.629 / 0.299 → 0.623 / 0.303).
//!
//! Why a map and not K regressed vectors: the siblings of a part are an
//! unordered set, and which sibling a regressed slot stands for flips
//! under small changes of pose or between the two readings of a
//! symmetric part; every such flip is a target that jumps. A cell
//! classifier has no slot order to learn, says "both sides" when the
//! features cannot tell, and regresses only a sub-cell remainder. Two
//! 12-minute L-connector runs side by side (~900 steps each): 58% of the
//! sibling centres within ε = 20 px with regressed slots, 76% with the map
//! (median error 16.8 → 9.8 px; instance AP50 0.22 → 0.30).
//!
//! The map is trained with a prior of 2% per cell and is cautious early
//! in training, so its peaks are read from a low probability by default
//! ([`crate::config::RoiConfig::sibling_thresh`], 0.1): a spurious v costs
//! little, since a link needs the confirmation of the other part. Trained
//! longer, some objects' maps do better read higher (a wrench model's at
//! 0.5), so `partseg tune` picks one threshold per class.
//!
//! Cell `(i, j)` (row i along the frame's y axis, column j along x) has
//! its centre at frame point `((j + ½)/G − ½, (i + ½)/G − ½)` in units of
//! the square's side, the convention of [`crate::frame`]. A sibling
//! outside the square is assigned to the nearest border cell, with an
//! offset beyond ½.

use crate::frame;
use partseg_core::rbox::RBox;

/// Training targets of one part's map, each of `G²` cells (row-major).
#[derive(Clone, Debug, PartialEq)]
pub struct MapTargets {
    /// 1 where a sibling's centre lies, else 0.
    pub cells: Vec<f32>,
    /// `2 · G²`: (x, y) offsets of that centre from the cell centre, in
    /// cells; 0 where `cells` is 0.
    pub offsets: Vec<f32>,
}

/// The continuous cell coordinate of `v` (image axes, px from the part
/// centre) along both frame axes of context square `ctx`.
fn cell_coords(ctx: &RBox, g: usize, v: [f64; 2]) -> [f64; 2] {
    let f = frame::to_frame(ctx, v);
    [(f[0] + 0.5) * g as f64, (f[1] + 0.5) * g as f64]
}

/// Targets for sibling offsets `vs` (image axes, px). Two siblings in one
/// cell (they are distinct parts, so rare) keep the first one's offset.
pub fn targets(ctx: &RBox, g: usize, vs: &[[f64; 2]]) -> MapTargets {
    let mut t = MapTargets {
        cells: vec![0.0; g * g],
        offsets: vec![0.0; 2 * g * g],
    };
    for &v in vs {
        let q = cell_coords(ctx, g, v);
        let [j, i] = q.map(|c| (c.floor().max(0.0) as usize).min(g - 1));
        let cell = i * g + j;
        if t.cells[cell] == 0.0 {
            t.cells[cell] = 1.0;
            t.offsets[2 * cell] = (q[0] - (j as f64 + 0.5)) as f32;
            t.offsets[2 * cell + 1] = (q[1] - (i as f64 + 0.5)) as f32;
        }
    }
    t
}

/// One part's predicted map, kept with its detection so that its v's can
/// be read again at another threshold (`partseg tune`) without running the
/// network.
#[derive(Clone, Debug, PartialEq)]
pub struct SiblingMap {
    /// The part's context square.
    pub ctx: RBox,
    /// Cells a side, `G`.
    pub grid: usize,
    /// `G²` cell probabilities (sigmoid of the logits).
    pub probs: Vec<f32>,
    /// `2 · G²` sub-cell offsets.
    pub offsets: Vec<f32>,
}

impl SiblingMap {
    /// The v's (image axes, px): the cells that are ≥ `thresh`, most
    /// probable first, at most `max` of them (module docs).
    pub fn decode(&self, thresh: f64, max: usize) -> Vec<[f64; 2]> {
        let (g, probs, offsets) = (self.grid, &self.probs, &self.offsets);
        let mut cells: Vec<(f32, usize)> = (0..g * g)
            .filter(|&c| probs[c] as f64 >= thresh)
            .map(|c| (probs[c], c))
            .collect();
        cells.sort_by(|a, b| b.0.total_cmp(&a.0));
        cells.truncate(max);
        cells
            .into_iter()
            .map(|(_, c)| {
                let (i, j) = (c / g, c % g);
                let qx = j as f64 + 0.5 + offsets[2 * c] as f64;
                let qy = i as f64 + 0.5 + offsets[2 * c + 1] as f64;
                frame::from_frame(&self.ctx, [qx / g as f64 - 0.5, qy / g as f64 - 0.5])
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 2], b: [f64; 2]) -> bool {
        (a[0] - b[0]).abs() < 1e-4 && (a[1] - b[1]).abs() < 1e-4
    }

    #[test]
    fn cells_follow_the_frame_of_the_turned_square() {
        // A square of side 80 turned by 90°: its x axis is the image's −y.
        let ctx = RBox::new(50.0, 50.0, 80.0, 80.0, 90.0);
        let t = targets(&ctx, 8, &[[0.0, -35.0]]);
        // Frame x = +35 px = 0.4375 sides → column (0.9375·8) = 7.5 → 7,
        // frame y = 0 → row 4 (coordinate 4.0: the lower edge of row 4).
        let cell = 4 * 8 + 7;
        assert_eq!(t.cells.iter().sum::<f32>(), 1.0);
        assert_eq!(t.cells[cell], 1.0);
        assert!((t.offsets[2 * cell] - 0.0).abs() < 1e-6);
        assert!((t.offsets[2 * cell + 1] + 0.5).abs() < 1e-6);
    }

    #[test]
    fn decoding_perfect_targets_gives_back_the_siblings() {
        let ctx = RBox::new(10.0, -4.0, 128.0, 128.0, -33.0);
        // Two inside the square, one far outside it.
        let vs = [[30.0, 12.5], [-16.0, 0.0], [200.0, -90.0]];
        let t = targets(&ctx, 8, &vs);
        let map = |probs: &[f32]| SiblingMap {
            ctx,
            grid: 8,
            probs: probs.to_vec(),
            offsets: t.offsets.clone(),
        };
        let got = map(&t.cells).decode(0.5, 3);
        assert_eq!(got.len(), 3);
        for v in vs {
            assert!(got.iter().any(|&g| close(g, v)), "{v:?} not in {got:?}");
        }
        // At most `max`, most probable first.
        let mut p = t.cells.clone();
        let best = p.iter().position(|&x| x == 1.0).unwrap();
        p[best] = 0.9;
        assert_eq!(map(&p).decode(0.5, 1).len(), 1);
        assert!(map(&p).decode(0.95, 3).len() == 2);
    }

    #[test]
    fn siblings_in_neighbouring_cells_are_two_vs() {
        // A bar-like part's siblings along its axis: two in neighbouring
        // cells of one row, a weaker one apart, one below the threshold.
        let ctx = RBox::new(0.0, 0.0, 64.0, 64.0, 0.0);
        let mut p = vec![0.0f32; 16];
        p[5] = 0.9; // (1, 1)
        p[6] = 0.7; // its neighbour (1, 2)
        p[15] = 0.6; // (3, 3)
        p[0] = 0.4; // (0, 0): below 0.5
        let map = SiblingMap {
            ctx,
            grid: 4,
            probs: p,
            offsets: vec![0.0; 32],
        };
        let got = map.decode(0.5, 5);
        // Cell (row i, column j) centre: frame ((j + ½)/4 − ½)·64 px.
        let want = [[-8.0, -8.0], [8.0, -8.0], [24.0, 24.0]];
        assert_eq!(got.len(), want.len(), "{got:?}");
        for (g, w) in got.iter().zip(want) {
            assert!(close(*g, w), "{got:?}");
        }
        // The most probable first when `max` cuts.
        assert_eq!(map.decode(0.5, 2).len(), 2);
        assert!(close(map.decode(0.5, 1)[0], [-8.0, -8.0]));
    }
}
