//! `partseg train`: trains the part-aware network on a decoupled dataset
//! (see `partseg_net::train`), with a progress bar showing the losses and
//! the ETA, validation AP on `--val`, and a model folder written at every
//! validation, every `--save-every` minutes and at the end (`--resume`
//! continues it), with the best model by validation AP50 in its `best/`
//! folder. With `--restart-every` it goes on in a fresh process every so
//! many minutes.

use anyhow::{anyhow, bail, Result};
use indicatif::{ProgressBar, ProgressStyle};
use partseg_core::eval::Summary;
use partseg_net::checkpoint::{load_info, ModelInfo};
use partseg_net::config::NetConfig;
use partseg_net::data::load_train_set;
use partseg_net::train::{
    load_val_set, Observer, Outcome, Schedule, StepReport, TrainOptions, Trainer, BEST,
};
use std::ffi::OsString;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Training dataset folder, decoupled (`partseg decouple`).
    #[arg(long)]
    pub data: PathBuf,
    /// Validation dataset folder: AP50/AP75 every --val-every steps.
    #[arg(long)]
    pub val: Option<PathBuf>,
    /// Network preset: tiny or default.
    #[arg(long, default_value = "default")]
    pub preset: String,
    /// Total training steps (a resumed model counts its earlier steps).
    #[arg(long, default_value_t = 6000)]
    pub steps: usize,
    /// Stop after this many minutes of training, even before --steps (a
    /// resumed model counts its earlier minutes, and the learning rate
    /// goes on falling from where it stood).
    #[arg(long, allow_negative_numbers = true)]
    pub minutes: Option<f64>,
    /// Continue from this model folder (weights, optimizer state, step).
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Crops per step.
    #[arg(long, default_value_t = 2)]
    pub batch: usize,
    /// Adam learning rate after warm-up.
    #[arg(long, allow_negative_numbers = true, default_value_t = 2e-3)]
    pub lr: f64,
    /// How the learning rate falls after warm-up: linear (down to 0 at the
    /// end of the run, as every shipped model was trained) or step (×0.1 for
    /// the last 20%, which did worse on the same data: docs/experiments.md).
    #[arg(long, default_value = "linear")]
    pub schedule: Schedule,
    /// Validate and write the model every this many steps (0: at the end only).
    #[arg(long, default_value_t = 500)]
    pub val_every: usize,
    /// Side of the square training crops (default: the preset's).
    #[arg(long)]
    pub crop: Option<usize>,
    /// Change one setting of the preset, KEY=VALUE with KEY a dotted path
    /// of model.json's `config` (e.g. roi.mask_pool=28); repeatable. Not
    /// with --resume: a model keeps its shape.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Save and go on in a fresh process (this program again, resuming
    /// --out with the same flags) after every this many minutes of
    /// training; 0: never. Why it exists: on some VMs a process that
    /// computed with subnormals ran ever slower as it aged (1.1× a fresh
    /// one's time per step after 2 minutes, 1.8× after 10; session 38).
    /// Why 0 is the default: with subnormals flushed (session 40) a wrench
    /// run's last 10 000 steps in one process kept their pace for 50
    /// minutes (140–196 s per 500 steps, no trend with age; session 62),
    /// and a restart costs ~2 s.
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.0)]
    pub restart_every: f64,
    /// Save (without validating) every this many minutes, so that a run
    /// that is stopped loses at most that; 0: only at validations and the
    /// end.
    #[arg(long, allow_negative_numbers = true, default_value_t = 2.0)]
    pub save_every: f64,
    /// Output model folder.
    #[arg(long)]
    pub out: PathBuf,
}

/// A progress bar on a terminal; plain lines (every 50 steps) in a log.
struct Progress {
    bar: ProgressBar,
}

impl Progress {
    fn say(&self, line: String) {
        if self.bar.is_hidden() {
            println!("{line}");
        } else {
            self.bar.println(line);
        }
    }
}

impl Observer for Progress {
    fn step(&mut self, r: &StepReport) {
        let l = &r.losses;
        let msg = format!(
            "loss {:.3} (rpn {:.2}/{:.2} cls {:.2} box {:.2} mask {:.2} off {:.2} sib {:.2}) lr {:.1e}",
            l.total(),
            l.rpn_cls,
            l.rpn_box,
            l.cls,
            l.rbox,
            l.mask,
            l.offset,
            l.siblings,
            r.lr
        );
        if self.bar.is_hidden() && (r.step.is_multiple_of(50) || r.step == r.total) {
            let secs = r.elapsed.as_secs_f64();
            println!("step {}/{} {:.0}s: {msg}", r.step, r.total, secs);
        }
        self.bar.set_position(r.step as u64);
        self.bar.set_message(msg);
    }
    fn validation(&mut self, step: usize, s: &Summary) {
        self.say(format!(
            "step {step}: val AP50 {:.3}  AP75 {:.3}  mIoU {:.3}",
            s.average.ap50, s.average.ap75, s.average.miou
        ));
    }
}

pub fn run(args: Args) -> Result<()> {
    partseg_net::flush_subnormals_everywhere();
    match train(&args)? {
        Outcome::Finished => Ok(()),
        Outcome::Paused => go_on(&args),
    }
}

/// Trains until the run's end, or until `--restart-every` pauses it.
fn train(args: &Args) -> Result<Outcome> {
    if args.batch == 0 {
        bail!("--batch must be at least 1");
    }
    if args.steps == 0 {
        bail!("--steps must be at least 1");
    }
    if !(args.lr.is_finite() && args.lr > 0.0) {
        bail!("--lr must be a positive number, not {}", args.lr);
    }
    if let Some(m) = args.minutes {
        if !(m.is_finite() && m > 0.0) {
            bail!("--minutes must be a positive number, not {m}");
        }
    }
    // These flags take negative numbers (`allow_negative_numbers`), so
    // that `--save-every -1` gets this message, not clap's "unexpected
    // argument '-1'".
    for (flag, m) in [
        ("--restart-every", args.restart_every),
        ("--save-every", args.save_every),
    ] {
        if !(m.is_finite() && m >= 0.0) {
            bail!("{flag} must be a number of minutes (0: never), not {m}");
        }
    }
    if args.resume.is_some() && !args.set.is_empty() {
        bail!("--set changes a new model's settings; a resumed model keeps its own");
    }
    let set = load_train_set(&args.data)?;
    if set.scenes.is_empty() {
        bail!("{}: the dataset has no images", args.data.display());
    }
    let val = args.val.as_deref().map(load_val_set).transpose()?;
    let opts = TrainOptions {
        steps: args.steps,
        time_limit: args.minutes.map(|m| Duration::from_secs_f64(m * 60.0)),
        batch: args.batch,
        lr: args.lr,
        schedule: args.schedule,
        val_every: args.val_every,
        seed: args.seed,
        pause_after: minutes(args.restart_every),
        save_every: minutes(args.save_every),
        ..TrainOptions::default()
    };
    let device = partseg_net::device();
    let mut trainer = match &args.resume {
        Some(dir) => {
            let t = Trainer::resume(dir, opts, &device)?;
            if t.info.classes != set.classes {
                bail!(
                    "{}: the model's classes differ from the dataset's categories",
                    dir.display()
                );
            }
            t
        }
        None => {
            let mut cfg = NetConfig::preset(&args.preset, set.classes.len(), set.max_parts())?;
            if let Some(c) = args.crop {
                cfg.set("train_size", &c.to_string())
                    .map_err(|e| anyhow::anyhow!("--crop {c}: {e}"))?;
            }
            for kv in &args.set {
                let (k, v) = kv
                    .split_once('=')
                    .ok_or_else(|| anyhow::anyhow!("--set {kv}: expected KEY=VALUE"))?;
                cfg.set(k.trim(), v.trim())
                    .map_err(|e| anyhow::anyhow!("--set {kv}: {e}"))?;
            }
            Trainer::new(
                ModelInfo::new(cfg, set.classes.clone(), set.class_parts.clone()),
                opts,
                &device,
            )
        }
    };
    let from = match trainer.info.step {
        0 => String::new(),
        n => format!(" from step {n}"),
    };
    println!(
        "training {} preset ({} parameters){from} on {} images, {} classes, up to {} parts per object",
        trainer.info.config.preset,
        trainer.net.size(),
        set.scenes.len(),
        set.classes.len(),
        trainer.info.config.max_parts
    );
    let bar = ProgressBar::new(args.steps as u64);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} ETA {eta} {msg}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_position(trainer.info.step as u64);
    bar.reset_eta();
    let mut obs = Progress { bar };
    if trainer.run(&set, val.as_ref(), &args.out, &mut obs)? == Outcome::Paused {
        obs.bar.abandon();
        println!(
            "step {}: saved {}; going on in a fresh process (--restart-every {})",
            trainer.info.step,
            args.out.display(),
            args.restart_every
        );
        return Ok(Outcome::Paused);
    }
    obs.bar.finish();
    println!("wrote {} (step {})", args.out.display(), trainer.info.step);
    let best = args.out.join(BEST);
    if let Some((info, v)) = load_info(&best).ok().and_then(|i| i.val.map(|v| (i, v))) {
        println!(
            "best by validation AP50: step {} (AP50 {:.3}) in {}; \
             `partseg tune --model {} --data VAL` chooses its inference settings",
            info.step,
            v.ap50,
            best.display(),
            best.display()
        );
    }
    Ok(Outcome::Finished)
}

/// Replaces this process with a fresh one that resumes `--out` with the
/// run's flags (elsewhere than on Unix: runs it and exits with its status).
fn go_on(args: &Args) -> Result<()> {
    let mut cmd = Command::new(this_program()?);
    cmd.args(continuation(args));
    std::io::stdout().flush()?;
    #[cfg(unix)]
    let e = {
        use std::os::unix::process::CommandExt;
        if let Some(arg0) = std::env::args_os().next() {
            cmd.arg0(arg0);
        }
        cmd.exec()
    };
    #[cfg(not(unix))]
    let e = match cmd.status() {
        Ok(status) => std::process::exit(status.code().unwrap_or(1)),
        Err(e) => e,
    };
    Err(anyhow!(
        "could not start a fresh process ({e}); `partseg train --resume {}` goes on from the saved model",
        args.out.display()
    ))
}

/// A number of minutes as a duration, `None` for 0 (never).
fn minutes(m: f64) -> Option<Duration> {
    (m > 0.0).then(|| Duration::from_secs_f64(m * 60.0))
}

/// This program's file. On Linux through /proc, which runs the same
/// program even after a rebuild has replaced the file.
fn this_program() -> Result<PathBuf> {
    let proc = Path::new("/proc/self/exe");
    if cfg!(target_os = "linux") && proc.exists() {
        return Ok(proc.to_path_buf());
    }
    Ok(std::env::current_exe()?)
}

/// The arguments that go on with this run from its saved `--out`: all its
/// flags but those only a new model reads (--preset, --crop, --set).
fn continuation(a: &Args) -> Vec<OsString> {
    let mut v: Vec<OsString> = vec!["train".into(), "--data".into(), a.data.clone().into()];
    let mut flag = |name: &str, value: OsString| v.extend([name.into(), value]);
    if let Some(val) = &a.val {
        flag("--val", val.clone().into());
    }
    if let Some(m) = a.minutes {
        flag("--minutes", m.to_string().into());
    }
    flag("--steps", a.steps.to_string().into());
    flag("--batch", a.batch.to_string().into());
    flag("--lr", a.lr.to_string().into());
    flag("--schedule", a.schedule.to_string().into());
    flag("--val-every", a.val_every.to_string().into());
    flag("--seed", a.seed.to_string().into());
    flag("--restart-every", a.restart_every.to_string().into());
    flag("--save-every", a.save_every.to_string().into());
    flag("--resume", a.out.clone().into());
    flag("--out", a.out.clone().into());
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        args: Args,
    }

    fn parse<I: IntoIterator<Item = OsString>>(argv: I) -> Args {
        let argv = std::iter::once(OsString::from("partseg")).chain(argv);
        Cli::try_parse_from(argv).unwrap().args
    }

    #[test]
    fn the_continuation_keeps_every_flag_but_a_new_models_and_resumes_out() {
        let argv = "--data d --val v --preset tiny --steps 7 --minutes 1.5 --batch 3 \
                    --lr 0.0015 --schedule step --val-every 4 --crop 96 --set roi.nms=0.6 \
                    --seed 9 --restart-every 0.25 --save-every 0.5 --resume old --out new";
        let a = parse(argv.split_whitespace().map(OsString::from));
        let cont = continuation(&a);
        assert_eq!(cont[0], "train");
        let mut back = parse(cont.into_iter().skip(1));
        assert_eq!(back.resume.as_deref(), Some(Path::new("new")));
        assert_eq!((back.crop, back.set.len()), (None, 0));
        back.resume = a.resume.clone();
        back.preset = a.preset.clone();
        back.crop = a.crop;
        back.set = a.set.clone();
        assert_eq!(format!("{back:?}"), format!("{a:?}"));
    }
}
