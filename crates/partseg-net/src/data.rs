//! Training data: partseg dataset folders (annotations with decoupled
//! `parts`) → [`Scene`]s in memory → augmented fixed-size crops
//! ([`TrainImage`]) made on a producer thread, ahead of the training step.
//!
//! Augmentation: a random crop of `train_size²` at full resolution (the
//! network sees parts at the scale it will segment them), a rotation by a
//! multiple of 90° and a flip (exact for masks, boxes and offsets), and
//! photometric jitter (gain, bias, gamma, Gaussian noise). A part keeps
//! being a target only while at least half of its visible pixels stay in
//! the crop. Its box target is the box of what stays visible in the crop,
//! or the view of its complete box
//! ([`crate::config::NetConfig::complete_boxes`]), which the crop does not
//! cut either.

use crate::config::PerClass;
use crate::detector::{normalise, GtPart, TrainImage};
use anyhow::{bail, Context, Result};
use partseg_core::coco::{Category, DatasetDir};
use partseg_core::mask::{Mask, Rect};
use partseg_core::rbox::RBox;
use partseg_core::{fsio, rle};
use rand::Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use std::collections::HashMap;
use std::path::Path;
use std::sync::mpsc::{sync_channel, Receiver};

/// One annotated image, at full size.
#[derive(Clone, Debug)]
pub struct Scene {
    pub image: image::GrayImage,
    pub parts: Vec<GtPart>,
    /// The complete part's rotated box of each of `parts` (the
    /// annotation's `rbox`).
    pub complete: Vec<RBox>,
}

/// A dataset loaded for training.
pub struct TrainSet {
    pub scenes: Vec<Scene>,
    /// Class `i` of the network.
    pub classes: Vec<Category>,
    /// The most parts of one instance of class `i`.
    pub class_parts: Vec<usize>,
}

impl TrainSet {
    /// The most parts of one instance of any class (N_max).
    pub fn max_parts(&self) -> usize {
        self.class_parts.iter().copied().max().unwrap_or(1)
    }
}

/// The detection target of an annotated part, if it has visible pixels.
pub fn gt_part(mask: Mask, class: usize, u: [f64; 2], v: Vec<[f64; 2]>) -> Option<GtPart> {
    let rbox = RBox::min_area_of_mask(&mask)?;
    Some(GtPart {
        rbox,
        class,
        mask,
        u,
        v,
    })
}

/// Loads a dataset folder whose annotations carry `parts` (`partseg
/// decouple`). Classes are the dataset's categories in id order.
pub fn load_train_set(dir: &Path) -> Result<TrainSet> {
    let ds = DatasetDir::load(dir)?;
    let mut classes = ds.coco.categories.clone();
    classes.sort_by_key(|c| c.id);
    let class_of: HashMap<u64, usize> =
        classes.iter().enumerate().map(|(i, c)| (c.id, i)).collect();
    let mut class_parts = vec![1; classes.len()];
    let mut with_parts = 0;
    for a in &ds.coco.annotations {
        let Some(parts) = &a.parts else { continue };
        with_parts += 1;
        let class = class_of[&a.category_id];
        class_parts[class] = class_parts[class].max(parts.len());
    }
    if with_parts == 0 {
        bail!(
            "{}: no annotation has `parts`; run `partseg decouple` on the dataset first",
            ds.annotations_path().display()
        );
    }
    // Decoding the masks and loading the images are most of the few
    // seconds a `train` process takes to start (and `--restart-every`
    // starts one every few minutes), so both run on rayon's pool;
    // `collect` keeps the serial order.
    let decoded: Vec<(u64, GtPart, RBox)> = ds
        .coco
        .annotations
        .par_iter()
        .filter_map(|a| a.parts.as_ref().map(|parts| (a, parts)))
        .flat_map_iter(|(a, parts)| parts.iter().enumerate().map(move |kp| (a, kp)))
        .filter(|(_, (_, p))| p.has_mask)
        .map(|(a, (k, p))| {
            let mask = rle::json_to_mask(&p.segmentation).with_context(|| {
                format!(
                    "{}: annotation {} part {k}",
                    ds.annotations_path().display(),
                    a.id
                )
            })?;
            let g = gt_part(mask, class_of[&a.category_id], p.u, p.v.clone());
            Ok(g.map(|g| (a.image_id, g, RBox::from_array(p.rbox))))
        })
        .filter_map(Result::transpose)
        .collect::<Result<_>>()?;
    let mut by_image: HashMap<u64, Vec<(GtPart, RBox)>> = HashMap::new();
    for (image_id, g, complete) in decoded {
        by_image.entry(image_id).or_default().push((g, complete));
    }
    let images: Vec<_> = ds
        .coco
        .images
        .par_iter()
        .map(|info| fsio::load_gray(&ds.image_path(info)))
        .collect::<Result<_, _>>()?;
    let scenes = ds
        .coco
        .images
        .iter()
        .zip(images)
        .map(|(info, image)| {
            let (parts, complete) = by_image
                .remove(&info.id)
                .unwrap_or_default()
                .into_iter()
                .unzip();
            Scene {
                image,
                parts,
                complete,
            }
        })
        .collect();
    Ok(TrainSet {
        scenes,
        classes,
        class_parts,
    })
}

/// A square-preserving transform: crop at `(x0, y0)` to `s × s`, then
/// `rot` quarter turns (each `(x, y) ↦ (y, s − x)`), then an optional
/// horizontal flip `(x, y) ↦ (s − x, y)`.
#[derive(Clone, Copy, Debug)]
struct View {
    x0: i64,
    y0: i64,
    s: i64,
    rot: u8,
    flip: bool,
}

impl View {
    /// Output pixel → source pixel (integer pixel indices).
    fn source(&self, mut x: i64, mut y: i64) -> (i64, i64) {
        let s = self.s;
        if self.flip {
            x = s - 1 - x;
        }
        for _ in 0..self.rot {
            // Inverse of (x, y) ↦ (y, s−1−x) on pixel indices.
            (x, y) = (s - 1 - y, x);
        }
        (x + self.x0, y + self.y0)
    }

    /// A vector in source axes → output axes.
    fn vector(&self, v: [f64; 2]) -> [f64; 2] {
        let (mut x, mut y) = (v[0], v[1]);
        for _ in 0..self.rot {
            (x, y) = (y, -x);
        }
        if self.flip {
            x = -x;
        }
        [x, y]
    }

    /// u of a part whose visible mask `m` the crop may cut (source axes):
    /// u = φ − φ̂ is relative to the visible centre, and the crop moves
    /// that centre to the centroid of what stays inside.
    fn cropped_u(&self, m: &Mask, u: [f64; 2]) -> [f64; 2] {
        let (x0, y0) = (self.x0.max(0) as u32, self.y0.max(0) as u32);
        let win = Rect::new(x0, y0, self.s as u32, self.s as u32);
        match (m.centroid(), m.crop(win).centroid()) {
            (Some(full), Some(inside)) => [u[0] + full.0 - inside.0, u[1] + full.1 - inside.1],
            _ => u,
        }
    }

    /// A point in source image coordinates (pixel centres at +0.5) →
    /// output coordinates.
    fn point(&self, (x, y): (f64, f64)) -> (f64, f64) {
        let s = self.s as f64;
        let (mut x, mut y) = (x - self.x0 as f64, y - self.y0 as f64);
        for _ in 0..self.rot {
            (x, y) = (y, s - x);
        }
        if self.flip {
            x = s - x;
        }
        (x, y)
    }

    /// The view of box `b`, in canonical form; not clipped to the crop.
    fn rbox(&self, b: &RBox) -> RBox {
        let corners = b.corners().map(|c| self.point(c));
        RBox::min_area_of_points(&corners).unwrap_or(*b)
    }

    /// Source pixel → output pixel (the inverse of [`View::source`]): the
    /// pixel whose centre [`View::point`] moves the source pixel's centre
    /// to (exact: both centres are integers plus one half).
    fn target(&self, x: i64, y: i64) -> (i64, i64) {
        let (x, y) = self.point((x as f64 + 0.5, y as f64 + 0.5));
        ((x - 0.5).round() as i64, (y - 0.5).round() as i64)
    }

    /// The output window that source window `win` lands on, clipped to
    /// the crop; `None` when it misses the crop. Quarter turns and flips
    /// map a rectangle of pixels onto one.
    fn window(&self, win: Rect) -> Option<Rect> {
        let crop = Rect::new(self.x0 as u32, self.y0 as u32, self.s as u32, self.s as u32);
        let c = win.intersect(&crop);
        if c.is_empty() {
            return None;
        }
        let a = self.target(c.x0 as i64, c.y0 as i64);
        let b = self.target(c.x1() as i64 - 1, c.y1() as i64 - 1);
        let (ox, oy) = (a.0.min(b.0) as u32, a.1.min(b.1) as u32);
        let (w, h) = (
            (a.0 - b.0).unsigned_abs() + 1,
            (a.1 - b.1).unsigned_abs() + 1,
        );
        Some(Rect::new(ox, oy, w as u32, h as u32))
    }

    /// The view of `m`, read only where `m`'s window lands (a scene's part
    /// is a small window of the image, and most miss the crop).
    fn mask(&self, m: &Mask) -> Mask {
        let s = self.s as u32;
        let Some(win) = self.window(m.window()) else {
            return Mask::empty(s, s);
        };
        Mask::from_fn(s, s, win, |x, y| {
            let (sx, sy) = self.source(x as i64, y as i64);
            m.get(sx, sy)
        })
    }
}

/// Photometric jitter of one sample (gain, bias, gamma) as a table of
/// the 256 grey levels.
fn jitter(rng: &mut impl Rng) -> [u8; 256] {
    let gain: f32 = rng.gen_range(0.75..1.3);
    let bias: f32 = rng.gen_range(-25.0..25.0);
    let gamma: f32 = rng.gen_range(0.8..1.25);
    std::array::from_fn(|v| {
        ((255.0 * (v as f32 / 255.0).powf(gamma)) * gain + bias).clamp(0.0, 255.0) as u8
    })
}

/// An augmented `size × size` training sample of `scene` (see module docs),
/// whose box targets are the complete parts' for the classes that
/// `complete_boxes` is on for.
pub fn augment(
    scene: &Scene,
    size: usize,
    complete_boxes: &PerClass,
    rng: &mut impl Rng,
) -> TrainImage {
    let (w, h) = (scene.image.width() as i64, scene.image.height() as i64);
    let s = size as i64;
    let x0 = if w > s { rng.gen_range(0..=w - s) } else { 0 };
    let y0 = if h > s { rng.gen_range(0..=h - s) } else { 0 };
    let view = View {
        x0,
        y0,
        s,
        rot: rng.gen_range(0..4),
        flip: rng.gen(),
    };
    let tone = jitter(rng);
    let noise = Normal::new(0.0f32, rng.gen_range(0.0..6.0)).expect("finite σ");
    let mut pixels = Vec::with_capacity(size * size);
    for y in 0..s {
        for x in 0..s {
            let (sx, sy) = view.source(x, y);
            let v = if (0..w).contains(&sx) && (0..h).contains(&sy) {
                tone[scene.image.get_pixel(sx as u32, sy as u32)[0] as usize]
            } else {
                0
            };
            let v = (v as f32 + noise.sample(rng)).clamp(0.0, 255.0) as u8;
            pixels.push(normalise(v));
        }
    }
    let parts = scene
        .parts
        .iter()
        .zip(&scene.complete)
        .filter_map(|(p, complete)| {
            let area = p.mask.area();
            let m = view.mask(&p.mask);
            if (m.area() as f64) < 0.5 * area as f64 {
                return None;
            }
            let v = p.v.iter().map(|&v| view.vector(v)).collect();
            let mut g = gt_part(m, p.class, view.vector(view.cropped_u(&p.mask, p.u)), v)?;
            if complete_boxes.on(p.class) {
                g.rbox = view.rbox(complete);
            }
            Some(g)
        })
        .collect();
    TrainImage {
        width: size,
        height: size,
        pixels,
        parts,
    }
}

/// Starts a thread that makes batches of `batch` augmented samples forever
/// (until the receiver is dropped), a few batches ahead.
pub fn batches(
    scenes: std::sync::Arc<Vec<Scene>>,
    size: usize,
    complete_boxes: PerClass,
    batch: usize,
    seed: u64,
) -> Receiver<Vec<TrainImage>> {
    let (tx, rx) = sync_channel(3);
    std::thread::spawn(move || {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        loop {
            let b: Vec<TrainImage> = (0..batch)
                .map(|_| {
                    let sc = &scenes[rng.gen_range(0..scenes.len())];
                    augment(sc, size, &complete_boxes, &mut rng)
                })
                .collect();
            if tx.send(b).is_err() {
                return;
            }
        }
    });
    rx
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// The crop of side `s` at `(x0, y0)` in every turn and flip.
    fn every_view(x0: i64, y0: i64, s: i64) -> impl Iterator<Item = View> {
        (0..4).flat_map(move |rot| {
            [false, true].map(move |flip| View {
                x0,
                y0,
                s,
                rot,
                flip,
            })
        })
    }

    #[test]
    fn views_move_masks_and_vectors_consistently() {
        // A pixel at (3, 1) with a vector pointing to pixel (7, 1) = (+4, 0).
        let m = Mask::from_fn(10, 10, Rect::new(0, 0, 10, 10), |x, y| (x, y) == (3, 1));
        let m2 = Mask::from_fn(10, 10, Rect::new(0, 0, 10, 10), |x, y| (x, y) == (7, 1));
        for view in every_view(0, 0, 10) {
            let a = view.mask(&m).centroid().unwrap();
            let b = view.mask(&m2).centroid().unwrap();
            let v = view.vector([4.0, 0.0]);
            assert!(
                (b.0 - a.0 - v[0]).abs() < 1e-12 && (b.1 - a.1 - v[1]).abs() < 1e-12,
                "{view:?}"
            );
        }
        // One quarter turn: (x, y) ↦ (y, s − 1 − x) on pixels.
        let view = View {
            x0: 0,
            y0: 0,
            s: 10,
            rot: 1,
            flip: false,
        };
        assert_eq!(view.mask(&m).pixels().next(), Some((1, 6)));
    }

    #[test]
    fn a_view_reads_the_same_pixels_as_a_scan_of_the_whole_crop() {
        // Windows inside, across and beyond the crop's edges, every turn.
        let blob = |win: Rect| Mask::from_fn(50, 40, win, |x, y| (x * 7 + y * 3) % 5 != 0);
        let masks = [
            blob(Rect::new(12, 9, 9, 6)),
            blob(Rect::new(0, 0, 14, 30)),
            blob(Rect::new(30, 25, 20, 15)),
            blob(Rect::new(44, 0, 6, 8)),
        ];
        for view in every_view(8, 5, 30) {
            for m in &masks {
                let scan = Mask::from_fn(30, 30, Rect::new(0, 0, 30, 30), |x, y| {
                    let (sx, sy) = view.source(x as i64, y as i64);
                    m.get(sx, sy)
                });
                assert_eq!(view.mask(m), scan, "{view:?} {:?}", m.window());
            }
            for (x, y) in [(8, 5), (37, 34), (20, 11)] {
                let (tx, ty) = view.target(x, y);
                assert_eq!(view.source(tx, ty), (x, y));
            }
        }
    }

    #[test]
    fn a_view_moves_a_box_as_it_moves_the_mask() {
        // A slanted bar inside the crop: the view of its box is the box of
        // its view, for every turn and flip.
        let bar = Mask::from_fn(60, 50, Rect::new(0, 0, 60, 50), |x, y| {
            let (x, y) = (x as f64 - 30.0, y as f64 - 24.0);
            (0.8 * x + 0.6 * y).abs() < 9.0 && (-0.6 * x + 0.8 * y).abs() < 2.5
        });
        let b = RBox::min_area_of_mask(&bar).unwrap();
        for view in every_view(7, 3, 44) {
            let want = RBox::min_area_of_mask(&view.mask(&bar)).unwrap();
            let got = view.rbox(&b);
            let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
            assert!(
                close(got.cx, want.cx)
                    && close(got.cy, want.cy)
                    && close(got.w, want.w)
                    && close(got.h, want.h)
                    && partseg_core::rbox::iou(&got, &want) > 1.0 - 1e-9,
                "{view:?}: {got:?} vs {want:?}"
            );
        }
    }

    #[test]
    fn complete_boxes_box_the_whole_part() {
        // A 24×4 bar whose right half something hides: its visible box is
        // 12×4, its complete box 24×4, and the target follows the setting.
        let image = image::GrayImage::new(40, 40);
        let seen = Mask::from_fn(40, 40, Rect::new(4, 10, 12, 4), |_, _| true);
        let scene = Scene {
            image,
            parts: vec![gt_part(seen.clone(), 0, [6.0, 0.0], vec![]).unwrap()],
            complete: vec![RBox::new(16.0, 12.0, 24.0, 4.0, 0.0)],
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for (complete, want) in [(false, (12.0, 4.0)), (true, (24.0, 4.0))] {
            for _ in 0..8 {
                let im = augment(&scene, 40, &PerClass::All(complete), &mut rng);
                let b = im.parts[0].rbox;
                assert!(
                    (b.w - want.0).abs() < 1e-9 && (b.h - want.1).abs() < 1e-9,
                    "complete {complete}: {b:?}"
                );
                // The visible pixels lie in one half of the complete box.
                let m = &im.parts[0].mask;
                let (cx, cy) = m.centroid().unwrap();
                let off = ((cx - b.cx).powi(2) + (cy - b.cy).powi(2)).sqrt();
                let want_off = if complete { 6.0 } else { 0.0 };
                assert!((off - want_off).abs() < 1e-9, "complete {complete}: {off}");
            }
        }
    }

    #[test]
    fn complete_boxes_per_class_box_only_those_classes_whole() {
        // Two half-hidden 24×4 bars, of classes 0 and 1: with the switch on
        // for class 1 only, its box is the complete 24×4, class 0's the
        // visible 12×4.
        let image = image::GrayImage::new(40, 40);
        let bar = |y| Mask::from_fn(40, 40, Rect::new(4, y, 12, 4), |_, _| true);
        let scene = Scene {
            image,
            parts: vec![
                gt_part(bar(4), 0, [6.0, 0.0], vec![]).unwrap(),
                gt_part(bar(24), 1, [6.0, 0.0], vec![]).unwrap(),
            ],
            complete: vec![
                RBox::new(16.0, 6.0, 24.0, 4.0, 0.0),
                RBox::new(16.0, 26.0, 24.0, 4.0, 0.0),
            ],
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let im = augment(&scene, 40, &PerClass::Each(vec![false, true]), &mut rng);
        let long_side = |c: usize| {
            let b = im.parts.iter().find(|p| p.class == c).unwrap().rbox;
            b.w.max(b.h)
        };
        assert_eq!((long_side(0), long_side(1)), (12.0, 24.0));
    }

    #[test]
    fn a_crop_that_cuts_a_part_keeps_its_complete_centre() {
        // A 20×4 bar from x = 0 to 20 on a 40×40 image; the crop starts at
        // x = 10, so only its right half stays. Its complete centre φ is
        // put on the centre of pixel (25, 20), so that the view can move it.
        let image = Rect::new(0, 0, 40, 40);
        let bar = Mask::from_fn(40, 40, Rect::new(0, 10, 20, 4), |_, _| true);
        let phi = Mask::from_fn(40, 40, image, |x, y| (x, y) == (25, 20));
        let (full, c) = (bar.centroid().unwrap(), phi.centroid().unwrap());
        let u = [c.0 - full.0, c.1 - full.1];
        for view in every_view(10, 0, 30) {
            let inside = view.mask(&bar).centroid().unwrap();
            let u2 = view.vector(view.cropped_u(&bar, u));
            let want = view.mask(&phi).centroid().unwrap();
            let got = (inside.0 + u2[0], inside.1 + u2[1]);
            assert!(
                (got.0 - want.0).abs() < 1e-9 && (got.1 - want.1).abs() < 1e-9,
                "{view:?}: {got:?} vs {want:?}"
            );
        }
    }

    /// A part of a bar `x0..x1` on row band `y0..y0 + 4` of a 24×16 image.
    fn bar_part(x0: u32, x1: u32, y0: u32) -> partseg_core::coco::Part {
        let m = Mask::from_fn(24, 16, Rect::new(0, 0, 24, 16), |x, y| {
            (x0..x1).contains(&x) && (y0..y0 + 4).contains(&y)
        });
        let c = [f64::from(x0 + x1) / 2.0, f64::from(y0) + 2.0];
        partseg_core::coco::Part {
            segmentation: rle::mask_to_json(&m),
            centre: c,
            visible_centre: c,
            u: [0.0, 0.0],
            v: vec![],
            rbox: [c[0], c[1], f64::from(x1 - x0), 4.0, 0.0],
            area: m.area() as f64,
            has_mask: true,
        }
    }

    #[test]
    fn train_set_keeps_each_images_parts_in_order_and_names_a_bad_image() {
        use partseg_core::coco::{Annotation, Category, Dataset, ImageInfo, Segmentation};
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("images")).unwrap();
        // Image i holds one annotation per x in bars[i]: two bars, both
        // starting at that x, one on rows 1–4 and one on rows 9–12.
        let bars: [&[u32]; 3] = [&[1, 3], &[5], &[2, 4, 6]];
        let mut coco = Dataset {
            categories: vec![Category {
                id: 1,
                name: "bar".into(),
                supercategory: None,
            }],
            ..Dataset::default()
        };
        for (i, xs) in bars.iter().enumerate() {
            let id = i as u64 + 1;
            let name = format!("{i}.png");
            image::GrayImage::new(24, 16)
                .save(dir.path().join("images").join(&name))
                .unwrap();
            coco.images.push(ImageInfo {
                id,
                file_name: name,
                width: 24,
                height: 16,
            });
            for &x in xs.iter() {
                let parts = vec![bar_part(x, x + 12, 1), bar_part(x, x + 8, 9)];
                coco.annotations.push(Annotation {
                    id: coco.annotations.len() as u64 + 1,
                    image_id: id,
                    category_id: 1,
                    segmentation: Segmentation::Rle(parts[0].segmentation.clone()),
                    area: 0.0,
                    bbox: [0.0; 4],
                    iscrowd: 0,
                    amodal_segmentation: None,
                    rbox: None,
                    visible_fraction: None,
                    parts: Some(parts),
                });
            }
        }
        let ds = DatasetDir {
            root: dir.path().to_path_buf(),
            coco,
        };
        ds.save().unwrap();
        let set = load_train_set(dir.path()).unwrap();
        assert_eq!(set.class_parts, vec![2]);
        for (scene, xs) in set.scenes.iter().zip(bars) {
            // Centroids: the 12-px bar's at (x + 6, 3), the 8-px one's at (x + 4, 11).
            let want: Vec<(f64, f64)> = xs
                .iter()
                .flat_map(|&x| [(f64::from(x) + 6.0, 3.0), (f64::from(x) + 4.0, 11.0)])
                .collect();
            let got: Vec<(f64, f64)> = scene
                .parts
                .iter()
                .map(|p| p.mask.centroid().unwrap())
                .collect();
            assert_eq!(got, want);
        }
        std::fs::write(dir.path().join("images/1.png"), b"not a png").unwrap();
        let e = load_train_set(dir.path()).err().unwrap().to_string();
        assert!(e.contains("1.png") && e.contains("cannot decode"), "{e}");
    }
}
