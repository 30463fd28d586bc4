//! The `partseg` command line: one subcommand per pipeline stage.

mod cmd;
mod http;

use clap::{Parser, Subcommand};

/// Part-aware instance segmentation of thin, concave industrial parts in a bin.
#[derive(Parser, Debug)]
#[command(name = "partseg", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Generate copy-paste training scenes with exact visible and amodal masks.
    Synth(cmd::synth::Args),
    /// Split instance labels into near-convex parts with their u and v offsets.
    Decouple(cmd::decouple::Args),
    /// Group a dataset's ground-truth parts back into instances (oracle test).
    Aggregate(cmd::aggregate::Args),
    /// Train the part-aware network.
    Train(cmd::train::Args),
    /// Choose a model's inference settings (test-time flip, box passes, NMS, mask margin, ε, sibling thresholds, score power) on a validation set.
    Tune(cmd::tune::Args),
    /// Copy a model with 16-bit weights (half the file).
    Compact(cmd::compact::Args),
    /// Segment images with a trained model.
    Segment(cmd::segment::Args),
    /// COCO mask AP50 / AP75 / AP and mIoU per class.
    Eval(cmd::eval::Args),
    /// Convert a labelme folder or instance-ID PNGs into a partseg dataset.
    Import(cmd::import::Args),
    /// Make a fresh scene, segment it with the shipped model, score it.
    Demo(cmd::demo::Args),
    /// Serve a model over HTTP (POST an image to /segment, get its instances as JSON).
    Serve(cmd::serve::Args),
}

fn main() {
    // Die quietly on a closed pipe (`partseg synth --list | head`), as Unix tools
    // do, instead of panicking inside println!.
    #[cfg(unix)]
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    partseg_net::keep_freed_memory();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        // `--help`, `--version`: printed as clap prints them.
        Err(e) if !e.use_stderr() => e.exit(),
        Err(e) => {
            eprintln!("partseg: {}", usage_error(&e.to_string()));
            std::process::exit(2);
        }
    };
    let result = match cli.command {
        Command::Synth(a) => cmd::synth::run(a),
        Command::Decouple(a) => cmd::decouple::run(a),
        Command::Aggregate(a) => cmd::aggregate::run(a),
        Command::Train(a) => cmd::train::run(a),
        Command::Tune(a) => cmd::tune::run(a),
        Command::Compact(a) => cmd::compact::run(a),
        Command::Segment(a) => cmd::segment::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::Import(a) => cmd::import::run(a),
        Command::Demo(a) => cmd::demo::run(a),
        Command::Serve(a) => cmd::serve::run(a),
    };
    if let Err(e) = result {
        // One line: the error and its causes, joined.
        let msg: Vec<String> = e.chain().map(|c| c.to_string()).collect();
        eprintln!("partseg: error: {}", msg.join(": "));
        std::process::exit(1);
    }
}

/// A clap usage error on one line, as every other error: its lines up to
/// the usage text or the pointer to `--help` (the problem, the possible
/// values, a tip), joined.
fn usage_error(text: &str) -> String {
    let lines: Vec<&str> = text
        .lines()
        .map(str::trim)
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .filter(|l| !l.is_empty())
        .collect();
    lines.join("; ")
}
