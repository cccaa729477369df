//! The command line: one module per subcommand, each with its clap flags and what it runs.

pub mod serve;
pub mod token;
pub mod worker;
