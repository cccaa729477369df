//! The configured limits on what one request may ask of the service: rows per upload, points per
//! prediction, restarts and iterations per model, and models training at once per dataset.
//!
//! A count over its limit is a 422 naming the field and the flag that sets the limit; a dataset
//! already at its training cap is a 409 (the request is fine, the dataset's state forbids it now,
//! like deleting a dataset while models train on it).

use crate::models::ModelConfig;
use crate::{CoreError, CoreResult, FieldError};

/// Limits of the use cases (`mtgp serve --max-*`); each service keeps the ones it enforces.
#[derive(Debug, Clone)]
pub struct Limits {
    /// Most rows in one upload (JSON or CSV observations, adaptation rows).
    pub max_upload_rows: usize,
    /// Most points in one prediction (`predict`, OIP `infer`) or rows in one `evaluate`.
    pub max_predict_points: usize,
    /// Most `restarts` a model config may ask for.
    pub max_restarts: usize,
    /// Most `max_iterations` a model config may ask for.
    pub max_iterations: usize,
    /// Most models of one dataset queued or training at once.
    pub max_training_per_dataset: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_upload_rows: 100_000,
            max_predict_points: 100_000,
            max_restarts: 1000,
            max_iterations: 10_000,
            max_training_per_dataset: 16,
        }
    }
}

/// A 422 for `field` holding `n` items where `limit` are allowed by `flag`.
fn over(field: &str, n: usize, limit: usize, what: &str, flag: &str) -> CoreError {
    CoreError::invalid(
        field,
        format!("{n} {what}; at most {limit} are allowed (--{flag})"),
    )
}

impl Limits {
    /// Checks the row count of an upload.
    pub fn check_rows(&self, field: &str, n: usize) -> CoreResult<()> {
        if n > self.max_upload_rows {
            return Err(over(
                field,
                n,
                self.max_upload_rows,
                "rows",
                "max-upload-rows",
            ));
        }
        Ok(())
    }

    /// Checks the point count of a prediction (or the row count of an evaluation).
    pub fn check_points(&self, field: &str, n: usize) -> CoreResult<()> {
        if n > self.max_predict_points {
            return Err(over(
                field,
                n,
                self.max_predict_points,
                "points",
                "max-predict-points",
            ));
        }
        Ok(())
    }

    /// The fields of a model config over their limits.
    pub fn config_errors(&self, cfg: &ModelConfig) -> Vec<FieldError> {
        let mut errors = Vec::new();
        if cfg.restarts > self.max_restarts {
            errors.push(FieldError::new(
                "restarts",
                format!(
                    "{} restarts; at most {} are allowed (--max-restarts)",
                    cfg.restarts, self.max_restarts
                ),
            ));
        }
        if cfg.max_iterations > self.max_iterations {
            errors.push(FieldError::new(
                "max_iterations",
                format!(
                    "{} iterations; at most {} are allowed (--max-iterations)",
                    cfg.max_iterations, self.max_iterations
                ),
            ));
        }
        errors
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_at_the_limit_pass_and_one_more_names_the_field_and_flag() {
        let limits = Limits {
            max_upload_rows: 3,
            max_predict_points: 2,
            ..Limits::default()
        };
        assert!(limits.check_rows("observations", 3).is_ok());
        assert!(limits.check_points("inputs", 2).is_ok());
        match limits.check_rows("observations", 4) {
            Err(CoreError::Invalid(e)) => {
                assert_eq!(e[0].field, "observations");
                assert!(e[0].message.contains("--max-upload-rows"), "{e:?}");
            }
            other => panic!("{other:?}"),
        }
        match limits.check_points("inputs", 3) {
            Err(CoreError::Invalid(e)) => {
                assert_eq!(e[0].field, "inputs");
                assert!(e[0].message.contains("at most 2"), "{e:?}");
            }
            other => panic!("{other:?}"),
        }
    }
}
