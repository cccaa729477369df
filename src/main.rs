//! The `mtgp` command line: serve | worker | simulate | experiment | token.

use clap::{Parser, Subcommand};

#[global_allocator]
static ALLOCATOR: mtgp::allocator::Allocator = mtgp::allocator::Allocator;

#[derive(Parser)]
#[command(
    name = "mtgp",
    version,
    about = "Multi-task Gaussian process models of compliant robots, served over HTTP"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the HTTP service (embedded SQLite, training workers in the same process).
    Serve(mtgp::cli::serve::ServeArgs),
    /// Run training workers only (no HTTP) against the database a `serve` uses.
    Worker(mtgp::cli::worker::WorkerCommand),
    /// Write a simulated data set of the compliant trunk as CSV.
    Simulate(mtgp::cli::simulate::SimulateArgs),
    /// Run the thesis's evaluation protocol offline on the simulator.
    Experiment(mtgp::cli::experiment::ExperimentArgs),
    /// Which rows of a new load to measure: the new task's error against its rows when `suggest`
    /// picks them, at random, or evenly spaced.
    Collection(mtgp::cli::collection::CollectionArgs),
    /// The six cables with their own task features and with shared ones: the new load's error
    /// per cable at 2, 4 and 8 of its rows and at 70 %.
    Sharing(mtgp::cli::sharing::SharingArgs),
    /// Create, list and revoke the API's bearer tokens.
    Token(mtgp::cli::token::TokenArgs),
}

fn main() -> anyhow::Result<()> {
    // Before any thread exists, so that every thread inherits the mode (see `float_mode`).
    mtgp::float_mode::with_subnormals_flushed(run)
}

fn run() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Serve(args) => mtgp::cli::serve::run(args),
        Command::Worker(args) => mtgp::cli::worker::run(args),
        Command::Simulate(args) => mtgp_lab::sim::write_csv(&args.into()),
        Command::Experiment(args) => mtgp_lab::experiment::run(&args.into()),
        Command::Collection(args) => mtgp::cli::collection::run(args),
        Command::Sharing(args) => mtgp::cli::sharing::run(args),
        Command::Token(args) => mtgp::cli::token::run(args),
    }
}
