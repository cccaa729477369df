//! The API driven over HTTP: the real app on 127.0.0.1:0, on a temporary SQLite file (test
//! target `api`) or on a scratch PostgreSQL database of the server `MTGP_TEST_POSTGRES_URL`
//! names (target `api_postgres`, the same files; see `helpers::ON_POSTGRES`).

mod auth;
mod bad_input;
mod browser;
mod dashboard;
mod datasets;
mod durability;
mod faults;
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
mod scale_out;
mod shared_features;
mod spawned;
mod suggest;
mod warm;

/// Without a server to run on, the PostgreSQL target says so and runs nothing (before the test
/// harness starts, which would otherwise run every test on no database).
#[ctor::ctor(unsafe)]
fn run_on_postgres_or_say_why_not() {
    if helpers::ON_POSTGRES && std::env::var_os(mtgp_store::scratch::ENV).is_none() {
        eprintln!(
            "note: {} is not set, so the PostgreSQL half of the API tests (target api_postgres) \
             was not run",
            mtgp_store::scratch::ENV
        );
        std::process::exit(0);
    }
}
