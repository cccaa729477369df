//! A seeded simulator of the compliant pneumatic trunk.

pub mod cli;
