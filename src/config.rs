//! The configuration of a running service: the settings each layer owns, assembled in one value
//! (from the flags of `mtgp serve`, see `cli::serve`, or by a test).

use mtgp_core::CoreSettings;
use mtgp_http::HttpSettings;

/// Everything a running service needs, by layer.
#[derive(Debug, Clone)]
pub struct Config {
    /// The use cases: database, workers, cache, limits.
    pub core: CoreSettings,
    /// The HTTP layer: body limit, timeout, authentication, shedding.
    pub http: HttpSettings,
}

impl Config {
    /// Defaults for a database URL.
    pub fn new(database_url: impl Into<String>) -> Self {
        Self {
            core: CoreSettings::new(database_url),
            http: HttpSettings::default(),
        }
    }
}
