//! What the handlers share: the use cases of `mtgp-core`, each a handler's `State` by `FromRef`,
//! and the metrics recorder `/metrics` renders.

use std::sync::Arc;

use axum::extract::FromRef;
use metrics_exporter_prometheus::PrometheusHandle;
use mtgp_core::{Adapter, Core, Datasets, Health, Models, Plots, Predictor, Suggester};

/// The router's state. Every request's handler gets its own copy, so it is one shared pointer:
/// a copy of the services themselves would be dozens of reference counts touched from both cores
/// on every request.
#[derive(Clone)]
pub struct AppState(Arc<Shared>);

struct Shared {
    core: Core,
    metrics: PrometheusHandle,
}

impl AppState {
    /// The state of an app over `core`.
    pub fn new(core: Core, metrics: PrometheusHandle) -> Self {
        Self(Arc::new(Shared { core, metrics }))
    }

    /// The prediction use cases, borrowed (a handler that takes them as its state copies one
    /// more shared pointer per request).
    pub fn predictor(&self) -> &Predictor {
        self.0.core.predictor()
    }
}

macro_rules! from_core {
    ($ty:ty, $get:ident) => {
        impl FromRef<AppState> for $ty {
            fn from_ref(state: &AppState) -> Self {
                state.0.core.$get().clone()
            }
        }
    };
}

from_core!(Datasets, datasets);
from_core!(Models, models);
from_core!(Predictor, predictor);
from_core!(Adapter, adapter);
from_core!(Suggester, suggester);
from_core!(Health, health);
from_core!(Plots, plots);

impl FromRef<AppState> for PrometheusHandle {
    fn from_ref(state: &AppState) -> Self {
        state.0.metrics.clone()
    }
}
