//! One module per subcommand, each with its clap `Args` and a `run`.

pub mod aggregate;
pub mod compact;
pub mod decouple;
pub mod demo;
pub mod eval;
pub mod import;
pub mod segment;
pub mod serve;
pub mod synth;
pub mod train;
pub mod tune;
