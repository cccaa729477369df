//! Which inputs a robot should measure next for a task (docs/design.md §1.11): the task a
//! model knows, a new one with a few rows given inline (the model adapted to them as adapt would,
//! nothing stored), or for a `descriptors` model one without rows, by its attributes. The
//! candidates are given or a grid over bounds; the picks are `mtgp-gp`'s greedy rank-one steps,
//! off the runtime.

mod candidates;
pub mod views;

use std::collections::BTreeMap;

use mtgp_gp::{
    CandidatePosterior, Criterion, Parallelism, Posterior, Standing as GpStanding, SuggestTask,
};
use mtgp_store::Store;
use serde_json::Value;

pub use candidates::{DEFAULT_GRID, MAX_CANDIDATES};
use views::{
    OutputVariance, Standing, SuggestCriterion, SuggestRequest, SuggestResponse, Suggested,
};

use crate::adapt::{NewRows, RequestRows, adapt_outputs, read_request_rows};
use crate::loaded::LoadedModel;
use crate::predict::TaskRef;
use crate::{
    CoreError, CoreResult, FieldError, Limits, LoadedModels, Predictor, blocking, in_two_halves,
};

/// The suggestion use case.
#[derive(Clone)]
pub struct Suggester {
    store: Store,
    loaded: LoadedModels,
    predictor: Predictor,
    limits: Limits,
}

/// The task a suggestion is for, resolved.
enum Target {
    Known(mtgp_gp::TaskId),
    Unseen(Vec<f64>),
    /// A task with rows given inline: the model adapted to them first.
    Rows(Box<RequestRows>),
}

impl Suggester {
    pub(crate) fn new(
        store: Store,
        loaded: LoadedModels,
        predictor: Predictor,
        limits: &Limits,
    ) -> Self {
        Self {
            store,
            loaded,
            predictor,
            limits: limits.clone(),
        }
    }

    /// `POST /v1/models/{id}/suggest`.
    #[tracing::instrument(skip_all, fields(model_id = id, task = %req.task))]
    pub async fn suggest(&self, id: &str, req: SuggestRequest) -> CoreResult<SuggestResponse> {
        self.limits
            .check_rows("observations", req.observations.len())?;
        let model = self.loaded.get(id).await?;
        let x = candidates::read(&req, model.inputs(), &self.limits)?;
        let n = x.len() / model.inputs().len().max(1);
        let count = match usize::try_from(req.count) {
            Ok(c) if c >= 1 && c <= n => c,
            _ => {
                return Err(CoreError::invalid(
                    "count",
                    format!("must be between 1 and the {n} candidates"),
                ));
            }
        };
        let selected = selected_outputs(&model, req.outputs.as_deref())?;
        let target = self.target(&model, id, &req).await?;
        let criterion = match req.criterion {
            SuggestCriterion::IntegratedVariance => Criterion::IntegratedVariance,
            SuggestCriterion::MaxVariance => Criterion::MaxVariance,
        };
        let task = req.task.clone();
        let work = model.clone();
        let points = x.clone();
        let names: Vec<String> = selected
            .iter()
            .map(|&k| model.outputs()[k].0.clone())
            .collect();
        let suggestion = blocking(move || -> CoreResult<mtgp_gp::Suggestion> {
            let posteriors = match &target {
                Target::Rows(rows) => {
                    let new = NewRows {
                        task: &task,
                        descriptor: &rows.descriptor,
                        targets: &rows.targets,
                        optimize: true,
                    };
                    let adapted = adapt_outputs(work.outputs(), &new, work.shared_features())?;
                    selected
                        .iter()
                        .map(|&k| adapted[k].1.posterior.clone())
                        .collect::<Vec<_>>()
                }
                _ => selected
                    .iter()
                    .map(|&k| work.outputs()[k].1.clone())
                    .collect(),
            };
            let task = match &target {
                Target::Known(t) => SuggestTask::Known(*t),
                Target::Unseen(a) => SuggestTask::Unseen(a),
                Target::Rows(_) => SuggestTask::Known(
                    posteriors[0]
                        .task(&task)
                        .ok_or_else(|| CoreError::Internal(anyhow::anyhow!("adapted task lost")))?,
                ),
            };
            let outputs = candidate_posteriors(&posteriors, task, &points)?;
            // A step's per-output products (a few megabytes each) on two threads at once.
            let greedy = Parallelism::rayon(2, 0);
            Ok(mtgp_gp::suggest(outputs, count, criterion, greedy)?)
        })
        .await??;
        let dim = model.inputs().len();
        let standing = |s: &GpStanding| Standing {
            criterion: s.criterion,
            outputs: per_output(&names, s),
        };
        Ok(SuggestResponse {
            task: req.task,
            criterion: req.criterion,
            inputs: model.inputs().to_vec(),
            candidates: n,
            before: standing(&suggestion.before),
            suggestions: suggestion
                .picks
                .iter()
                .map(|p| Suggested {
                    inputs: x[p.candidate * dim..(p.candidate + 1) * dim].to_vec(),
                    candidate: p.candidate,
                    criterion: p.after.criterion,
                    outputs: per_output(&names, &p.after),
                })
                .collect(),
        })
    }

    /// The request's task: inline rows first, then a task the model knows, then attributes.
    async fn target(
        &self,
        model: &LoadedModel,
        id: &str,
        req: &SuggestRequest,
    ) -> CoreResult<Target> {
        if !req.observations.is_empty() {
            let rows = read_request_rows(
                &self.store,
                model,
                id,
                (&req.task, &req.attributes),
                &req.observations,
            )
            .await?;
            return Ok(Target::Rows(Box::new(rows)));
        }
        if model.task(&req.task).is_none()
            && let Some(names) = model.descriptors()
            && !req.attributes.is_empty()
        {
            let mut errors = Vec::new();
            let vector: Vec<f64> = names
                .iter()
                .filter_map(|a| {
                    let v = req.attributes.get(a).and_then(Value::as_f64);
                    if v.is_none() {
                        errors.push(FieldError::new(
                            format!("attributes.{a}"),
                            "required numeric attribute of this model",
                        ));
                    }
                    v
                })
                .collect();
            if !errors.is_empty() {
                return Err(CoreError::Invalid(errors));
            }
            return Ok(Target::Unseen(vector));
        }
        Ok(
            match self.predictor.resolve(model, &req.task, "task").await? {
                TaskRef::Known(t) => Target::Known(t),
                TaskRef::Unseen(a) => Target::Unseen(a),
            },
        )
    }
}

/// The indices of the outputs a request names (every output by default).
fn selected_outputs(model: &LoadedModel, names: Option<&[String]>) -> CoreResult<Vec<usize>> {
    let all = model.outputs();
    let Some(names) = names else {
        return Ok((0..all.len()).collect());
    };
    if names.is_empty() {
        return Err(CoreError::invalid(
            "outputs",
            "must name at least one output",
        ));
    }
    let mut errors = Vec::new();
    let mut selected = Vec::new();
    for (i, name) in names.iter().enumerate() {
        match all.iter().position(|(n, _)| n == name) {
            None => errors.push(FieldError::new(
                format!("outputs[{i}]"),
                format!("not an output of the model {:?}", model.output_names()),
            )),
            Some(k) if selected.contains(&k) => {
                errors.push(FieldError::new(format!("outputs[{i}]"), "named twice"))
            }
            Some(k) => selected.push(k),
        }
    }
    if errors.is_empty() {
        Ok(selected)
    } else {
        Err(CoreError::Invalid(errors))
    }
}

/// Every output's candidate posterior, half of them on a second thread (each reads its own factor).
fn candidate_posteriors(
    posteriors: &[Posterior],
    task: SuggestTask<'_>,
    x: &[f64],
) -> CoreResult<Vec<CandidatePosterior>> {
    in_two_halves(posteriors, |p| {
        Ok(p.candidate_posterior(task, x, Parallelism::SEQUENTIAL)?)
    })
}

fn per_output(names: &[String], s: &GpStanding) -> BTreeMap<String, OutputVariance> {
    names
        .iter()
        .enumerate()
        .map(|(k, name)| {
            (
                name.clone(),
                OutputVariance {
                    mean_variance: s.mean_variance[k],
                    max_variance: s.max_variance[k],
                },
            )
        })
        .collect()
}
