//! The new task's features (docs/design.md §1.8, "Starts"): the best of the known tasks'
//! features, then L-BFGS from each of them and from seeded random starts.

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use super::AdaptOptions;
use crate::error::GpError;
use crate::objective::Evaluation;
use crate::optimize::{Settings, Tolerance, maximize};

/// How far (per feature dimension) the new task's features may go beyond the known ones.
const FEATURE_MARGIN: f64 = 3.0;

/// The new task's features: the best of the known tasks' features, then (when optimizing) L-BFGS
/// from each known task's features and from seeded random starts in the box the known features
/// span, widened by [`FEATURE_MARGIN`]. Returns the features and the number of starts.
pub(super) fn choose_features(
    known: &[Vec<f64>],
    options: &AdaptOptions,
    objective: &dyn Fn(&[f64]) -> Result<Evaluation, GpError>,
) -> Result<(Vec<f64>, usize), GpError> {
    let dim = known[0].len();
    let mut best: Option<(Vec<f64>, f64)> = None;
    let mut last_error = None;
    let mut consider = |phi: Vec<f64>, value: f64| {
        if best.as_ref().is_none_or(|(_, v)| value > *v) {
            best = Some((phi, value));
        }
    };
    for phi in known {
        match objective(phi) {
            Ok(e) => consider(phi.clone(), e.value),
            Err(e) => last_error = Some(e),
        }
    }
    let mut count = known.len();
    if options.optimize {
        let bounds: Vec<(f64, f64)> = (0..dim)
            .map(|d| {
                let lo = known.iter().map(|f| f[d]).fold(f64::INFINITY, f64::min);
                let hi = known.iter().map(|f| f[d]).fold(f64::NEG_INFINITY, f64::max);
                (lo - FEATURE_MARGIN, hi + FEATURE_MARGIN)
            })
            .collect();
        let mut rng = StdRng::seed_from_u64(options.seed);
        let restarts = options.restarts.max(1);
        let starts: Vec<Vec<f64>> = (0..restarts)
            .map(|i| match known.get(i) {
                Some(f) => f.clone(),
                None => bounds
                    .iter()
                    .map(|&(lo, hi)| rng.random_range(lo..hi))
                    .collect(),
            })
            .collect();
        let settings = Settings {
            max_iterations: options.max_iterations.max(1),
            scale: 1.0,
            tolerance: Tolerance::TIGHT,
        };
        for start in &starts {
            let mut f = |phi: &[f64]| objective(phi);
            match maximize(&mut f, start, &bounds, settings, &mut |_, _| Ok(())) {
                Ok(o) => consider(o.theta, o.value),
                Err(e) => last_error = Some(e),
            }
        }
        count = starts.len();
    }
    match best {
        Some((phi, _)) => Ok((phi, count)),
        None => Err(last_error.unwrap_or(GpError::AllRestartsFailed {
            restarts: count,
            last: "no start".into(),
        })),
    }
}
