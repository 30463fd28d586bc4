//! The tiny preset learns one synthetic scene of L-shaped objects (two
//! rectangular parts each): the loss falls and, after aggregation, mask
//! AP50 on that scene reaches 0.9 in 300 steps (under a minute on an idle
//! 2-core CPU). Why 300: at 200 steps AP50 was 0.95–1.0 across seeds here,
//! but a CPU of another SIMD width (other rounding in the GEMMs, hence
//! another trajectory) gave 0.894; at 300 it was 1.0 for seeds 0–7. Also:
//! a saved model loads back and gives identical outputs, and a batch's
//! gradients (one thread and graph per image) are the mean of each
//! image's gradients on the net itself. The `mask_fine` variant of the
//! mask head trains, saves and loads.

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::tensor::Device;
use partseg_core::coco::{Annotation, Category, Dataset, ImageInfo, Segmentation};
use partseg_core::mask::{Mask, Rect};
use partseg_core::rbox::{iou, RBox};
use partseg_core::rle::mask_to_json;
use partseg_net::checkpoint::{self, ModelInfo};
use partseg_net::config::{NetConfig, PerClass};
use partseg_net::data::{augment, gt_part, Scene, TrainSet};
use partseg_net::detector::{detect, normalise, train_loss};
use partseg_net::model::PartNet;
use partseg_net::train::{
    batch_gradients, validate, Observer, Outcome, StepReport, TrainOptions, Trainer, ValSet,
};
use rand::{Rng, SeedableRng};
use std::time::{Duration, Instant};

const W: u32 = 128;
const H: u32 = 128;

/// Pixels whose centres lie in the rectangle of centre c, half sides
/// (a, b) along unit vectors (cos t, −sin t) and (sin t, cos t).
fn rect(c: (f64, f64), a: f64, b: f64, t: f64) -> Mask {
    let (s, co) = t.to_radians().sin_cos();
    Mask::from_fn(W, H, Rect::new(0, 0, W, H), |x, y| {
        let (dx, dy) = (x as f64 + 0.5 - c.0, y as f64 + 0.5 - c.1);
        (dx * co - dy * s).abs() <= a && (dx * s + dy * co).abs() <= b
    })
}

/// An L: a 36×8 bar and an 8×16 foot at one end, turned by `t` degrees.
fn ell(c: (f64, f64), t: f64) -> [Mask; 2] {
    let (s, co) = t.to_radians().sin_cos();
    let along = |d: f64, e: f64| (c.0 + d * co + e * s, c.1 - d * s + e * co);
    [rect(c, 18.0, 4.0, t), rect(along(14.0, 12.0), 4.0, 8.0, t)]
}

fn scene() -> (Scene, Dataset) {
    let objects = [
        ((34.0, 34.0), 0.0),
        ((92.0, 30.0), 63.0),
        ((36.0, 94.0), -35.0),
        ((94.0, 92.0), 150.0),
    ];
    let mut pixels = vec![60u8; (W * H) as usize];
    let mut parts = Vec::new();
    let mut anns = Vec::new();
    for (k, &(c, t)) in objects.iter().enumerate() {
        let ps = ell(c, t);
        let phi: Vec<(f64, f64)> = ps.iter().map(|m| m.centroid().unwrap()).collect();
        for (i, m) in ps.iter().enumerate() {
            for (x, y) in m.pixels() {
                pixels[(y * W + x) as usize] = 180 + ((x * 7 + y * 13) % 20) as u8;
            }
            let j = 1 - i;
            let v = vec![[phi[j].0 - phi[i].0, phi[j].1 - phi[i].1]];
            parts.push(gt_part(m.clone(), 0, [0.0, 0.0], v).unwrap());
        }
        let whole = ps[0].or(&ps[1]);
        let b = whole.bbox().unwrap();
        anns.push(Annotation {
            id: k as u64 + 1,
            image_id: 1,
            category_id: 1,
            segmentation: Segmentation::Rle(mask_to_json(&whole)),
            area: whole.area() as f64,
            bbox: [b.x0 as f64, b.y0 as f64, b.w as f64, b.h as f64],
            iscrowd: 0,
            amodal_segmentation: None,
            rbox: None,
            visible_fraction: None,
            parts: None,
        });
    }
    let image = image::GrayImage::from_raw(W, H, pixels).unwrap();
    let gt = Dataset {
        images: vec![ImageInfo {
            id: 1,
            file_name: "ells.png".into(),
            width: W,
            height: H,
        }],
        annotations: anns,
        categories: vec![category()],
    };
    let complete = parts.iter().map(|p| p.rbox).collect();
    (
        Scene {
            image,
            parts,
            complete,
        },
        gt,
    )
}

fn category() -> Category {
    Category {
        id: 1,
        name: "ell".into(),
        supercategory: None,
    }
}

struct Log(Vec<f32>);
impl Observer for Log {
    fn step(&mut self, r: &StepReport) {
        self.0.push(r.losses.total());
        if r.step.is_multiple_of(50) {
            eprintln!(
                "step {} loss {:.3} {:?} {:.1}s",
                r.step,
                r.losses.total(),
                r.losses,
                r.elapsed.as_secs_f64()
            );
        }
    }
}

#[test]
fn tiny_preset_overfits_one_scene_and_round_trips() {
    let (sc, gt) = scene();
    let mut cfg = NetConfig::preset("tiny", 1, 2).unwrap();
    cfg.train_size = W as usize;
    let info = ModelInfo::new(cfg, vec![category()], vec![2]);
    let opts = TrainOptions {
        steps: 300,
        time_limit: None,
        batch: 2,
        lr: 2e-3,
        warmup: 30,
        val_every: 0,
        ..TrainOptions::default()
    };
    let device = Device::flex();
    let mut tr = Trainer::new(info, opts, &device);
    let set = TrainSet {
        scenes: vec![sc.clone()],
        classes: vec![category()],
        class_parts: vec![2],
    };
    let val = ValSet {
        gt,
        images: vec![sc.image.clone()],
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("model");
    let mut log = Log(Vec::new());
    let t0 = Instant::now();
    tr.run(&set, None, &out, &mut log).unwrap();
    eprintln!(
        "{} steps in {:.1}s",
        tr.info.step,
        t0.elapsed().as_secs_f64()
    );
    let first: f32 = log.0[..10].iter().sum::<f32>() / 10.0;
    let last: f32 = log.0[log.0.len() - 10..].iter().sum::<f32>() / 10.0;
    assert!(last < 0.5 * first, "loss falls: {first} → {last}");
    let s = validate(&tr.net, &tr.info, &val).unwrap();
    eprintln!(
        "AP50 {:.3} AP75 {:.3} mIoU {:.3}",
        s.average.ap50, s.average.ap75, s.average.miou
    );
    assert!(s.average.ap50 >= 0.9, "AP50 {}", s.average.ap50);
    assert_refining_keeps_the_boxes_on_their_parts(&tr, &sc);

    assert_loads_back_identical(&tr, &out, &sc);
}

/// The box head's extra passes (`roi.refine_passes`, inference only) move
/// the boxes, and bring them at least as close to the true parts.
fn assert_refining_keeps_the_boxes_on_their_parts(tr: &Trainer, sc: &Scene) {
    let px: Vec<f32> = sc.image.as_raw().iter().map(|&v| normalise(v)).collect();
    let net = tr.net.valid();
    let boxes_at = |passes: usize| {
        let mut cfg = tr.info.config.clone();
        cfg.roi.refine_passes = passes;
        let found = detect(&net, &cfg, &px, W as usize, H as usize, None);
        found.iter().map(|d| d.rbox).collect::<Vec<_>>()
    };
    // Each true part's best rotated IoU with a detected box, on average.
    let fit = |boxes: &[RBox]| {
        let best = |g: &RBox| boxes.iter().map(|b| iou(b, g)).fold(0.0, f64::max);
        sc.parts.iter().map(|p| best(&p.rbox)).sum::<f64>() / sc.parts.len() as f64
    };
    let (plain, refined) = (boxes_at(0), boxes_at(2));
    eprintln!(
        "mean best box IoU: {:.3} → {:.3} refined",
        fit(&plain),
        fit(&refined)
    );
    assert_ne!(plain, refined, "the passes move the boxes");
    // 0.917 → 0.945 when written (300 steps, 64 RoIs a crop); with 128
    // the plain boxes already fit (0.960 → 0.957), so a hair of slack.
    assert!(fit(&refined) >= fit(&plain) - 0.01 && fit(&refined) > 0.8);
}

/// The model saved in `out` by `tr` loads back and detects exactly what
/// the trained net does on `sc`.
fn assert_loads_back_identical(tr: &Trainer, out: &std::path::Path, sc: &Scene) {
    let m = checkpoint::load(out, &Device::flex()).unwrap();
    assert_eq!(m.info.step, tr.info.step);
    assert_eq!(m.info.config, tr.info.config);
    let px: Vec<f32> = sc.image.as_raw().iter().map(|&v| normalise(v)).collect();
    let a = detect(&m.net, &m.info.config, &px, W as usize, H as usize, None);
    let trained = tr.net.valid();
    let b = detect(&trained, &tr.info.config, &px, W as usize, H as usize, None);
    assert!(!a.is_empty());
    assert_eq!(a.len(), b.len());
    for (p, q) in a.iter().zip(&b) {
        assert_eq!(
            (p.class, p.rbox, &p.probs, &p.u, &p.v),
            (q.class, q.rbox, &q.probs, &q.u, &q.v)
        );
        assert_eq!(p.score, q.score);
    }
}

/// `roi.mask_fine` (the mask head also reads the first backbone stage):
/// every parameter, the join's too, gets a gradient, and the model trains,
/// saves and loads back with the same outputs.
#[test]
fn a_fine_mask_head_trains_and_round_trips() {
    let (sc, _) = scene();
    let mut cfg = NetConfig::preset("tiny", 1, 2).unwrap();
    cfg.train_size = 96;
    cfg.roi.mask_fine = true;
    // A barely trained head's parts are kept, so there are masks to compare.
    cfg.roi.score_thresh = 0.0;
    let device = Device::flex();
    let net = PartNet::new(&cfg, &Device::flex().autodiff());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let batch: Vec<_> = (0..2)
        .map(|_| augment(&sc, 96, &PerClass::All(false), &mut rng))
        .collect();
    let (grads, _) = batch_gradients(&net, &cfg, &batch, &mut rng);
    let mut missing = Missing(&grads, 0, 0);
    net.visit(&mut missing);
    assert_eq!(missing.1, 0, "of {} parameters", missing.2);

    // A pause (here at once, so after the one step a pause waits for)
    // saves a model that resumes to the end of the run.
    let info = ModelInfo::new(cfg, vec![category()], vec![2]);
    let opts = TrainOptions {
        steps: 20,
        time_limit: None,
        warmup: 5,
        val_every: 0,
        pause_after: Some(Duration::ZERO),
        ..TrainOptions::default()
    };
    let mut tr = Trainer::new(info, opts.clone(), &device);
    let set = TrainSet {
        scenes: vec![sc.clone()],
        classes: vec![category()],
        class_parts: vec![2],
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("model");
    let paused = tr.run(&set, None, &out, &mut Log(Vec::new())).unwrap();
    assert_eq!((paused, tr.info.step), (Outcome::Paused, 1));
    assert_loads_back_identical(&tr, &out, &sc);
    let whole = TrainOptions {
        pause_after: None,
        ..opts
    };
    let optim_bytes = || std::fs::metadata(out.join("optimizer.bin")).unwrap().len();
    let paused_bytes = optim_bytes();
    let mut tr = Trainer::resume(&out, whole.clone(), &device).unwrap();
    let finished = tr.run(&set, None, &out, &mut Log(Vec::new())).unwrap();
    assert_eq!((finished, tr.info.step), (Outcome::Finished, 20));
    assert_loads_back_identical(&tr, &out, &sc);
    // Saves while going on (here after every step): each step finds the
    // folder saved at the step before it.
    let every_step = TrainOptions {
        steps: 23,
        save_every: Some(Duration::ZERO),
        ..whole
    };
    let mut tr = Trainer::resume(&out, every_step, &device).unwrap();
    let mut peek = SavedSteps(out.clone(), Vec::new());
    let finished = tr.run(&set, None, &out, &mut peek).unwrap();
    assert_eq!((finished, tr.info.step), (Outcome::Finished, 23));
    assert_eq!(peek.1, [20, 21, 22]);
    assert_loads_back_identical(&tr, &out, &sc);
    // The resumed run found Adam's state of each parameter under the same
    // id and saved it once, instead of a second, fresh state beside it (the
    // file twice the size; the record's header may differ by a few bytes).
    let resumed_bytes = optim_bytes();
    assert!(
        resumed_bytes < paused_bytes + paused_bytes / 10,
        "{resumed_bytes} bytes after the resume, {paused_bytes} before"
    );

    // model.json edited to describe another head, or a setting this
    // partseg does not know: refused, not loaded without the join.
    let json = out.join("model.json");
    let text = std::fs::read_to_string(&json).unwrap();
    for (from, to, says) in [
        ("\"mask_fine\":true", "\"mask_fine\":false", "2 unused"),
        (
            "\"mask_fine\":true",
            "\"mask_finer\":true",
            "unknown field `mask_finer`",
        ),
    ] {
        assert!(text.contains(from));
        std::fs::write(&json, text.replace(from, to)).unwrap();
        let err = format!("{:#}", checkpoint::load(&out, &device).err().unwrap());
        assert!(err.contains(says), "{err}");
    }
}

/// The step of the model saved in a folder, read at every step.
struct SavedSteps(std::path::PathBuf, Vec<usize>);
impl Observer for SavedSteps {
    fn step(&mut self, _r: &StepReport) {
        self.1.push(checkpoint::load_info(&self.0).unwrap().step);
    }
}

/// Counts the parameters without a gradient in a set, and all of them.
struct Missing<'a>(&'a GradientsParams, usize, usize);
impl ModuleVisitor for Missing<'_> {
    fn visit_float<const D: usize>(&mut self, p: &Param<burn::tensor::Tensor<D>>) {
        self.2 += 1;
        if self.0.get::<D>(p.id).is_none() {
            self.1 += 1;
        }
    }
}

/// The largest difference between two gradient sets over `net`'s
/// parameters, relative to each parameter's largest gradient (∞ when a
/// parameter has a gradient in one set only).
struct GradDiff<'a>(&'a GradientsParams, &'a GradientsParams, f32);
impl ModuleVisitor for GradDiff<'_> {
    fn visit_float<const D: usize>(&mut self, p: &Param<burn::tensor::Tensor<D>>) {
        let d = match (self.0.get::<D>(p.id), self.1.get::<D>(p.id)) {
            (Some(a), Some(b)) => {
                let diff = (a.clone() - b).abs().max().into_scalar::<f32>();
                diff / a.abs().max().into_scalar::<f32>().max(1e-12)
            }
            (None, None) => 0.0,
            _ => f32::INFINITY,
        };
        self.2 = self.2.max(d);
    }
}

#[test]
fn batch_gradients_are_the_mean_of_each_images_gradients() {
    let (sc, _) = scene();
    let mut cfg = NetConfig::preset("tiny", 1, 2).unwrap();
    cfg.train_size = 96;
    let device = Device::flex().autodiff();
    device.seed(3);
    let net = PartNet::new(&cfg, &device);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let batch: Vec<_> = (0..2)
        .map(|_| augment(&sc, 96, &PerClass::All(false), &mut rng))
        .collect();
    let mut seeds = rng.clone();
    let (grads, parts) = batch_gradients(&net, &cfg, &batch, &mut rng);
    // The same losses one after the other, on the net itself.
    let mut expected = None::<GradientsParams>;
    let mut total = 0.0;
    for im in &batch {
        let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(seeds.gen());
        let (loss, p) = train_loss(&net, &cfg, &[im], &mut r);
        total += p.total() / 2.0;
        let g = GradientsParams::from_grads((loss / 2.0).backward(), &net);
        expected = Some(match expected {
            None => g,
            Some(prev) => {
                let mut acc = burn::optim::GradientsAccumulator::<PartNet>::new();
                acc.accumulate(&net, prev);
                acc.accumulate(&net, g);
                acc.grads()
            }
        });
    }
    let expected = expected.unwrap();
    assert_eq!(grads.len(), expected.len());
    let mut diff = GradDiff(&expected, &grads, 0.0);
    net.visit(&mut diff);
    assert!(diff.2 < 1e-5, "relative gradient difference {}", diff.2);
    assert!(
        (parts.total() - total).abs() < 1e-5 * total,
        "{} vs {total}",
        parts.total()
    );
}
