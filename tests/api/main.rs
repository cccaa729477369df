//! The API driven over HTTP: the real app on 127.0.0.1:0 with a temporary SQLite file.

mod auth;
mod bad_input;
mod browser;
mod dashboard;
mod datasets;
mod durability;
mod flow;
mod helpers;
mod idempotency;
mod jobs;
mod layers;
mod limits;
mod logs;
mod model_config;
mod numerics;
mod openapi;
mod recovery;
mod spawned;
mod suggest;
mod warm;
