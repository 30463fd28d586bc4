//! The training loop: Adam with warm-up and a falling learning rate
//! ([`Schedule`]), per-tensor gradient-norm clipping, batches from a
//! producer thread ([`crate::data::batches`]) whose images run side by side
//! ([`batch_gradients`]), validation AP every `val_every` steps,
//! checkpoints (weights + optimizer state) that `resume` continues from.
//!
//! Learning rate: the paper trains detectron2 with Adam at 5e-3 and weight
//! decay 1e-4 on a GPU with pretrained-scale batches; from scratch with
//! batches of 2–4 crops, Adam at 5e-3 diverges. 2e-3 (a 200-step linear
//! warm-up, ×0.1 at 80% of the run, decay 1e-4) beat 1e-3 in a 12-minute
//! run on the L-connector (instance AP50 0.17 vs 0.13, part AP50 0.63 vs
//! 0.55 at ~800 steps), so it is the default; the linear schedule that
//! has since replaced the ×0.1 step is measured at [`Schedule`]. Under
//! it, 4e-3 was behind 2e-3 at every validation of a 24-minute valve run
//! each (`--set roi.mask_up=2`, in turn; val AP50 0.134 / 0.235 / 0.378
//! against 0.234 / 0.305 / 0.403 at 1000 / 2000 / 4000 steps) and ended
//! level (0.403 / 0.107 at 4916 steps against 0.410 / 0.104 at 4304).

use crate::checkpoint::{self, Model, ModelInfo};
use crate::config::NetConfig;
use crate::data::{batches, Scene, TrainSet};
use crate::detector::{train_loss, LossParts, TrainImage};
use crate::infer::{results, segment};
use crate::model::PartNet;
use anyhow::Result;
use burn::grad_clipping::GradientClippingConfig;
use burn::module::Module;
use burn::optim::decay::WeightDecayConfig;
use burn::optim::{AdamConfig, GradientsAccumulator, GradientsParams, ModuleOptimizer};
use burn::tensor::Device;
use partseg_core::coco::Dataset;
use partseg_core::eval::{evaluate, Summary};
use rand::SeedableRng;
use rayon::prelude::*;
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The folder inside a training output that holds its best model by
/// validation AP50.
pub const BEST: &str = "best";

/// Steps between flushes of the net's subnormal weights to zero
/// ([`PartNet::flush_subnormals`]). Why: weight decay keeps walking dead
/// weights into that range, and late in a run they slowed a step by a
/// fifth: 100 steps resumed from the 9295-step model took 46–50 s as
/// saved, 37–38 s flushed, with the same losses.
const FLUSH_EVERY: usize = 10;

/// How long and how to train.
#[derive(Clone, Debug)]
pub struct TrainOptions {
    /// Stop after this many steps in total (counting resumed ones) ...
    pub steps: usize,
    /// ... or after this much wall time in total (counting a resumed
    /// model's [`ModelInfo::train_seconds`]), whichever is first.
    pub time_limit: Option<Duration>,
    pub batch: usize,
    pub lr: f64,
    pub weight_decay: f64,
    pub clip_norm: f32,
    pub warmup: usize,
    pub schedule: Schedule,
    pub seed: u64,
    /// Validate (and checkpoint) every this many steps; 0 = only at the end.
    pub val_every: usize,
    /// Save and return [`Outcome::Paused`] once this process has trained
    /// this long (after at least one step), so that the caller can go on
    /// in a fresh process with [`Trainer::resume`].
    pub pause_after: Option<Duration>,
    /// Save (not validated) once this much time has passed since the last
    /// save of this process, validations' included, so that a run that is
    /// killed loses at most that much training.
    pub save_every: Option<Duration>,
}

impl Default for TrainOptions {
    fn default() -> Self {
        TrainOptions {
            steps: 1000,
            time_limit: None,
            batch: 2,
            lr: 2e-3,
            weight_decay: 1e-4,
            clip_norm: 10.0,
            warmup: 200,
            schedule: Schedule::Linear,
            seed: 0,
            val_every: 500,
            pause_after: None,
            save_every: None,
        }
    }
}

/// How [`Trainer::run`] ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// At `steps` or the time limit, validated and saved.
    Finished,
    /// At [`TrainOptions::pause_after`], saved (not validated) for a
    /// resume.
    Paused,
}

/// A validation set: ground truth and its images.
pub struct ValSet {
    pub gt: Dataset,
    pub images: Vec<image::GrayImage>,
}

/// Progress of one step.
pub struct StepReport {
    pub step: usize,
    pub total: usize,
    pub losses: LossParts,
    pub lr: f64,
    /// Training time so far, a resumed model's earlier runs included.
    pub elapsed: Duration,
}

/// Receives training progress (the CLI draws a progress bar from it).
pub trait Observer {
    fn step(&mut self, _r: &StepReport) {}
    fn validation(&mut self, _step: usize, _s: &Summary) {}
}

/// An observer that ignores everything.
pub struct Quiet;
impl Observer for Quiet {}

/// How the learning rate falls after warm-up, as the run goes from its
/// start to its end (`steps`, or the time limit, whichever comes first).
///
/// Why linear is the default: a 60-minute one-object T-screw run with it
/// was ahead of the step schedule's at every validation from step 2000 on
/// (0.609 vs 0.531 AP50 at 2000, 0.779 vs 0.697 at 6000) and ended at a
/// test-set AP50 / AP75 / mIoU of 0.835 / 0.631 / 0.764 against 0.811 /
/// 0.595 / 0.743 (8179 and 7873 steps; one run each).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Schedule {
    /// ×0.1 from 80% of the way on.
    Step,
    /// Straight down to 0 at the end.
    Linear,
}

impl Schedule {
    /// Every schedule, in the order the error message names them.
    const ALL: [Schedule; 2] = [Schedule::Step, Schedule::Linear];
}

impl std::str::FromStr for Schedule {
    type Err = String;
    /// The names are [`Display`](std::fmt::Display)'s, so that `train`'s
    /// continuation writes a schedule back as it was given.
    fn from_str(s: &str) -> std::result::Result<Schedule, String> {
        Schedule::ALL
            .into_iter()
            .find(|k| k.to_string() == s)
            .ok_or_else(|| {
                let names: Vec<String> = Schedule::ALL.iter().map(|k| k.to_string()).collect();
                format!("unknown schedule {s:?} ({})", names.join(" or "))
            })
    }
}

impl std::fmt::Display for Schedule {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str(match self {
            Schedule::Step => "step",
            Schedule::Linear => "linear",
        })
    }
}

/// How far into the training `step` and `elapsed` are, in [0, 1]: by
/// steps or by the time limit, whichever is further — a run cut by
/// `--minutes` still gets its low-rate phase.
fn progress(o: &TrainOptions, step: usize, elapsed: Duration) -> f64 {
    let by_steps = step as f64 / o.steps.max(1) as f64;
    let by_time = o
        .time_limit
        .map_or(0.0, |l| elapsed.as_secs_f64() / l.as_secs_f64());
    by_steps.max(by_time).min(1.0)
}

/// The learning rate at `step`, `elapsed` into the training: warm-up, then
/// the schedule.
fn lr_at(o: &TrainOptions, step: usize, elapsed: Duration) -> f64 {
    let warm = ((step + 1) as f64 / o.warmup.max(1) as f64).min(1.0);
    let t = progress(o, step, elapsed);
    let decay = match o.schedule {
        Schedule::Step if t >= 0.8 => 0.1,
        Schedule::Step => 1.0,
        Schedule::Linear => 1.0 - t,
    };
    o.lr * warm * decay
}

fn optimizer(o: &TrainOptions) -> ModuleOptimizer {
    AdamConfig::new()
        .with_weight_decay(Some(WeightDecayConfig::new(o.weight_decay as f32)))
        .with_grad_clipping(Some(GradientClippingConfig::Norm(o.clip_norm)))
        .init()
}

/// Mask AP of `net` on `val` (instances after aggregation).
pub fn validate(net: &PartNet, info: &ModelInfo, val: &ValSet) -> Result<Summary> {
    let model = Model {
        net: net.valid(),
        info: info.clone(),
    };
    let mut all = Vec::new();
    for (im, img) in val.gt.images.iter().zip(&val.images) {
        let seg = segment(&model, img, &info.aggregate_params(), None);
        all.extend(results(&seg.instances, im.id, &im.file_name));
    }
    evaluate(&val.gt, &all, 200)
}

/// Trains `net` (fresh, or loaded with its optimizer state from `resume`)
/// and writes the model folder `out` at every validation and at the end.
pub struct Trainer {
    pub net: PartNet,
    pub info: ModelInfo,
    optim: ModuleOptimizer,
    opts: TrainOptions,
    /// Validation AP50 of the model in `best/` (of the resumed folder's
    /// at first).
    best_ap50: Option<f64>,
}

impl Trainer {
    /// A fresh network for `info.config` on `device` (autodiff is enabled
    /// here), initialised from `opts.seed` so that a run can be repeated.
    pub fn new(info: ModelInfo, opts: TrainOptions, device: &Device) -> Trainer {
        let device = device.clone().autodiff();
        device.seed(opts.seed);
        let net = PartNet::new(&info.config, &device);
        Trainer {
            net,
            info,
            optim: optimizer(&opts),
            opts,
            best_ap50: None,
        }
    }

    /// Continues the model folder `dir` (weights, optimizer state, step).
    pub fn resume(dir: &Path, opts: TrainOptions, device: &Device) -> Result<Trainer> {
        let device = device.clone().autodiff();
        let m = checkpoint::load(dir, &device)?;
        let optim = checkpoint::load_optimizer(dir, optimizer(&opts))?;
        let best = checkpoint::load_info(&dir.join(BEST)).ok();
        Ok(Trainer {
            net: m.net,
            info: m.info,
            optim,
            opts,
            best_ap50: best.and_then(|i| i.val).map(|v| v.ap50),
        })
    }

    /// One optimisation step on `batch`, `elapsed` into the training (all
    /// runs of it).
    pub fn step(
        &mut self,
        batch: &[TrainImage],
        elapsed: Duration,
        rng: &mut impl rand::Rng,
    ) -> (LossParts, f64) {
        let lr = lr_at(&self.opts, self.info.step, elapsed);
        let (grads, parts) = batch_gradients(&self.net, &self.info.config, batch, rng);
        self.net = self.optim.step(lr, self.net.clone(), grads);
        self.info.step += 1;
        if self.info.step.is_multiple_of(FLUSH_EVERY) {
            self.net = self.net.clone().flush_subnormals();
        }
        (parts, lr)
    }

    /// Writes the model folder (weights, optimizer, model.json).
    pub fn save(&self, out: &Path) -> Result<()> {
        checkpoint::save(out, &self.net.valid(), &self.info, Some(&self.optim))
    }

    /// Runs until `opts.steps` or the time limit; validates and saves every
    /// `val_every` steps and at the end, and saves without validating at
    /// `opts.save_every`. Or until `opts.pause_after`: then it saves
    /// without validating. A model folder saved without validating holds
    /// no validation figures until the next validation.
    pub fn run(
        &mut self,
        set: &TrainSet,
        val: Option<&ValSet>,
        out: &Path,
        obs: &mut dyn Observer,
    ) -> Result<Outcome> {
        let scenes: Arc<Vec<Scene>> = Arc::new(set.scenes.clone());
        let o = self.opts.clone();
        let rx = batches(
            scenes,
            self.info.config.train_size,
            self.info.config.complete_boxes.clone(),
            o.batch,
            o.seed ^ self.info.step as u64,
        );
        let mut rng =
            rand_chacha::ChaCha8Rng::seed_from_u64(o.seed.wrapping_add(self.info.step as u64));
        let earlier = Duration::from_secs_f64(self.info.train_seconds);
        let t0 = Instant::now();
        let spent = || earlier + t0.elapsed();
        let finished = |step: usize| step >= o.steps || o.time_limit.is_some_and(|l| spent() >= l);
        let mut saved = None;
        let mut last_save = Instant::now();
        while !finished(self.info.step) {
            let batch = rx
                .recv()
                .map_err(|_| anyhow::anyhow!("the data loader stopped"))?;
            let (losses, lr) = self.step(&batch, spent(), &mut rng);
            obs.step(&StepReport {
                step: self.info.step,
                total: o.steps,
                losses,
                lr,
                elapsed: spent(),
            });
            if o.val_every > 0 && self.info.step.is_multiple_of(o.val_every) {
                self.checkpoint(val, out, obs, spent)?;
                (saved, last_save) = (Some(self.info.step), Instant::now());
            }
            if finished(self.info.step) {
                break;
            }
            let pause = o.pause_after.is_some_and(|p| t0.elapsed() >= p);
            let due = o.save_every.is_some_and(|p| last_save.elapsed() >= p);
            if (pause || due) && saved != Some(self.info.step) {
                self.info.train_seconds = spent().as_secs_f64();
                self.info.val = None;
                self.save(out)?;
                (saved, last_save) = (Some(self.info.step), Instant::now());
            }
            if pause {
                return Ok(Outcome::Paused);
            }
        }
        if saved != Some(self.info.step) {
            self.checkpoint(val, out, obs, spent)?;
        }
        Ok(Outcome::Finished)
    }

    /// Validates (when there is a set), saves `out`, and also `out/best`
    /// when validation AP50 beats the best of this run and of the run it
    /// resumes (or when `out` has no `best/` yet).
    ///
    /// Why: validation AP50 on 12 scenes moves by a few points between
    /// checkpoints late in a run (0.545 at step 8000, 0.523 at the end of
    /// the 8822-step run), and a user wants the better one. `spent` is the
    /// training's time so far, read after the validation.
    fn checkpoint(
        &mut self,
        val: Option<&ValSet>,
        out: &Path,
        obs: &mut dyn Observer,
        spent: impl Fn() -> Duration,
    ) -> Result<()> {
        let s = val
            .map(|v| validate(&self.net, &self.info, v))
            .transpose()?;
        self.info.train_seconds = spent().as_secs_f64();
        let Some(s) = s else {
            return self.save(out);
        };
        obs.validation(self.info.step, &s);
        self.info.val = Some(s.average);
        self.save(out)?;
        let best = out.join(BEST);
        let better = self.best_ap50.is_none_or(|b| s.average.ap50 > b);
        if better || !best.join("model.json").is_file() {
            checkpoint::save(&best, &self.net.valid(), &self.info, None)?;
            self.best_ap50 = Some(s.average.ap50);
        }
        Ok(())
    }
}

/// The gradients of the batch's mean loss, each image's forward and
/// backward pass on its own thread.
///
/// Why: burn-flex keeps about one core busy on a detection step, and a
/// graph is differentiated under one lock, so images sharing a graph run
/// one after the other. Each image gets its own autodiff copy of the net
/// (`valid().train()`: the same parameters and ids, a graph of its own);
/// the per-image gradients, each of loss / batch size, are then summed in
/// image order. Image `i` samples with its own seed drawn from `rng`, so
/// the step does not depend on the thread count. On the 2-core machine a
/// batch of 2 takes 0.6 s instead of 1.0 s.
pub fn batch_gradients(
    net: &PartNet,
    cfg: &NetConfig,
    batch: &[TrainImage],
    rng: &mut impl rand::Rng,
) -> (GradientsParams, LossParts) {
    let seeds: Vec<u64> = batch.iter().map(|_| rng.gen()).collect();
    let n = batch.len() as f64;
    let per_image: Vec<(GradientsParams, LossParts)> = batch
        .par_iter()
        .zip(seeds)
        .map(|(im, seed)| {
            let copy = net.valid().train();
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let (loss, parts) = train_loss(&copy, cfg, &[im], &mut rng);
            let grads = GradientsParams::from_grads((loss / n).backward(), &copy);
            (grads, parts)
        })
        .collect();
    let mut acc = GradientsAccumulator::<PartNet>::new();
    let mut mean = LossParts::default();
    for (grads, parts) in per_image {
        acc.accumulate(net, grads);
        mean.add_scaled(&parts, 1.0 / n as f32);
    }
    (acc.grads(), mean)
}

impl PartNet {
    /// Number of trainable scalars.
    pub fn size(&self) -> usize {
        self.num_params()
    }
}

/// Loads a validation dataset folder (ground truth and images).
pub fn load_val_set(dir: &Path) -> Result<ValSet> {
    let ds = partseg_core::coco::DatasetDir::load(dir)?;
    let images = ds
        .coco
        .images
        .iter()
        .map(|i| partseg_core::fsio::load_gray(&ds.image_path(i)))
        .collect::<Result<Vec<_>>>()?;
    Ok(ValSet {
        gt: ds.coco,
        images,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule_names_parse_back_and_unknown_ones_are_refused() {
        for k in Schedule::ALL {
            assert_eq!(k.to_string().parse::<Schedule>(), Ok(k));
        }
        assert_eq!(
            "cosine".parse::<Schedule>(),
            Err("unknown schedule \"cosine\" (step or linear)".to_string())
        );
    }

    #[test]
    fn step_schedule_warms_up_then_decays_by_steps_or_time() {
        let o = TrainOptions {
            steps: 1000,
            warmup: 100,
            lr: 1.0,
            schedule: Schedule::Step,
            time_limit: Some(Duration::from_secs(100)),
            ..TrainOptions::default()
        };
        let at = |step, secs| lr_at(&o, step, Duration::from_secs(secs));
        assert!((at(49, 0) - 0.5).abs() < 1e-12);
        assert_eq!(at(500, 10), 1.0);
        assert!((at(800, 10) - 0.1).abs() < 1e-12, "80% of the steps");
        assert!((at(300, 80) - 0.1).abs() < 1e-12, "80% of the time");
        let no_limit = TrainOptions {
            time_limit: None,
            ..o
        };
        assert_eq!(lr_at(&no_limit, 300, Duration::from_secs(10_000)), 1.0);
    }

    #[test]
    fn linear_schedule_falls_to_zero_at_the_steps_or_the_time_limit() {
        let o = TrainOptions {
            steps: 1000,
            warmup: 100,
            lr: 1.0,
            schedule: Schedule::Linear,
            time_limit: Some(Duration::from_secs(100)),
            ..TrainOptions::default()
        };
        let at = |step, secs| lr_at(&o, step, Duration::from_secs(secs));
        assert!(
            (at(49, 0) - 0.5 * 0.951).abs() < 1e-12,
            "warm-up times the fall"
        );
        assert!((at(500, 10) - 0.5).abs() < 1e-12, "half the steps");
        assert!(
            (at(300, 75) - 0.25).abs() < 1e-12,
            "three quarters of the time"
        );
        assert_eq!(at(1000, 10), 0.0);
        assert_eq!(at(10, 200), 0.0, "past the time limit");
    }
}
