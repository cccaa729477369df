//! The crate's tests: one binary, one module per area. The synthetic problems, the dense reference
//! GP and the internals they check come from `mtgp_gp::testkit`.

mod adapt;
mod adapt_chain;
mod adapt_nearly_identical_tasks;
mod battery;
mod battery_layout;
mod battery_numerics;
mod cv;
mod degenerate;
mod fit;
mod kronecker;
mod optimize;
mod predict;
mod shared_features;
mod suggest;
mod tasks;
