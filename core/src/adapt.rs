//! Adaptation to a new load from a few rows: a ready child model made synchronously against the
//! parent's cached factor (`optimize: "new_task"` or `"none"`), or a queued full retrain (`"all"`).
//! The new task and its rows go into the dataset in the same transaction as the child model. A row
//! may carry only some of the outputs ([`rows`]).

mod records;
mod rows;
pub mod views;

use std::sync::Arc;
use std::time::Instant;

use mtgp_gp::{AdaptOptions, Adapted, NewTask, TrainingData};
use mtgp_store::models::{NewModel, ReadyModel};
use mtgp_store::observations::{NewObservation, NewTaskRow};
use mtgp_store::{Store, new_id};
use serde_json::{Value, json};

pub use views::{AdaptMode, AdaptRequest};

use crate::jobs::TrainingSnapshot;
use crate::loaded::LoadedModel;
use crate::model_config::{ModelConfig, TaskSimilarityConfig};
use crate::models::views::ModelView;
use crate::request_key::{RequestKey, answered};
use crate::{CoreError, CoreResult, Limits, LoadedModels, Models, blocking, in_two_halves};
use records::{AdaptedRecords, adapted_records};
pub(crate) use rows::{NewRows, RequestRows, read_request_rows};

/// The adaptation use case.
#[derive(Clone)]
pub struct Adapter {
    store: Store,
    loaded: LoadedModels,
    models: Models,
    limits: Limits,
}

/// What an adaptation made.
pub enum AdaptOutcome {
    /// A ready child (201).
    Ready(ModelView),
    /// A queued retrain (202).
    Queued(ModelView),
}

/// The new task's numeric attribute vector for a `descriptors` model (empty otherwise).
fn descriptor_vector(
    cfg: &ModelConfig,
    attributes: &serde_json::Map<String, Value>,
) -> CoreResult<Vec<f64>> {
    let TaskSimilarityConfig::Descriptors {
        attributes: names, ..
    } = &cfg.task_similarity
    else {
        return Ok(vec![]);
    };
    names
        .iter()
        .map(|a| {
            attributes.get(a).and_then(Value::as_f64).ok_or_else(|| {
                CoreError::invalid(
                    format!("attributes.{a}"),
                    "required numeric attribute of this model",
                )
            })
        })
        .collect()
}

/// Appends `k` rows of a (possibly new) task to a training set.
fn extend_data(
    data: &TrainingData,
    task: &str,
    attrs: &[f64],
    inputs: &[f64],
    outputs: &[f64],
) -> CoreResult<TrainingData> {
    let mut names = data.task_names().to_vec();
    let mut attributes = data.task_attributes().to_vec();
    let t = match data.task_index(task) {
        Some(t) => t,
        None => {
            names.push(task.to_owned());
            if !attributes.is_empty() {
                attributes.push(attrs.to_vec());
            }
            names.len() - 1
        }
    };
    let mut x = data.inputs().to_vec();
    x.extend_from_slice(inputs);
    let mut tasks = data.tasks().to_vec();
    tasks.extend(std::iter::repeat_n(t, outputs.len()));
    let mut y = data.outputs().to_vec();
    y.extend_from_slice(outputs);
    Ok(TrainingData::new(
        x,
        data.dim(),
        tasks,
        y,
        names,
        attributes,
    )?)
}

impl Adapter {
    pub(crate) fn new(store: Store, loaded: LoadedModels, models: Models, limits: &Limits) -> Self {
        Self {
            store,
            loaded,
            models,
            limits: limits.clone(),
        }
    }

    /// `POST /v1/models/{id}/adapt`.
    #[tracing::instrument(skip_all, fields(model_id = id, task = %req.task))]
    pub async fn adapt(
        &self,
        id: &str,
        req: AdaptRequest,
        request: Option<&RequestKey>,
    ) -> CoreResult<AdaptOutcome> {
        self.limits
            .check_rows("observations", req.observations.len())?;
        let parent = self.loaded.get(id).await?;
        let RequestRows {
            cfg,
            dataset,
            rows,
            existing,
            descriptor,
            targets,
        } = read_request_rows(
            &self.store,
            &parent,
            id,
            (&req.task, &req.attributes),
            &req.observations,
        )
        .await?;
        let new_tasks: Vec<NewTaskRow> = if existing {
            vec![]
        } else {
            vec![NewTaskRow {
                name: req.task.clone(),
                attributes: req.attributes.clone(),
            }]
        };
        let stored: Vec<NewObservation> = rows
            .iter()
            .map(|r| NewObservation {
                task: req.task.clone(),
                values: r.clone(),
            })
            .collect();

        if req.optimize == AdaptMode::All {
            if matches!(
                cfg.task_similarity,
                TaskSimilarityConfig::FeaturesFrom { .. }
            ) {
                return Err(CoreError::invalid(
                    "optimize",
                    "\"all\" cannot retrain a model with frozen task features",
                ));
            }
            let parent_snapshot: TrainingSnapshot =
                serde_json::from_str(&self.store.model_snapshot(id).await?)
                    .map_err(|e| CoreError::Internal(e.into()))?;
            let mut snapshot = parent_snapshot.clone();
            for (name, out) in snapshot.outputs.iter_mut() {
                let rows = &targets[name];
                out.data = extend_data(
                    &out.data,
                    &req.task,
                    &descriptor,
                    &rows.points,
                    &rows.values,
                )?;
                out.spec.options.initial = None;
            }
            // A retrain is a new training model of the dataset: held to its cap like any other.
            let new_id = self
                .models
                .queue(
                    cfg.name.clone(),
                    &dataset.id,
                    Some(id.to_owned()),
                    &json!(cfg),
                    &snapshot,
                    &new_tasks,
                    &stored,
                    request,
                )
                .await?;
            let view = self.models.accepted(&new_id).await?;
            answered(&self.store, request, &view).await;
            return Ok(AdaptOutcome::Queued(view));
        }

        let optimize = req.optimize == AdaptMode::NewTask;
        let task = req.task.clone();
        let work = parent.clone();
        // The adaptation and everything derived from the child factors (reports, the JSON of the
        // fitted outputs) run off the runtime.
        let records = blocking(move || -> CoreResult<AdaptedRecords> {
            let started = Instant::now();
            let rows = NewRows {
                task: &task,
                descriptor: &descriptor,
                targets: &targets,
                optimize,
            };
            let adapted = adapt_outputs(work.outputs(), &rows, work.shared_features())?;
            adapted_records(
                work.inputs(),
                adapted,
                started.elapsed().as_secs_f64(),
                optimize,
                work.shared_features(),
            )
        })
        .await??;
        let stored_rows = (&new_tasks[..], &stored[..]);
        self.store_adapted(
            &parent,
            id,
            &cfg,
            &dataset.id,
            records,
            stored_rows,
            request,
        )
        .await
    }

    #[allow(clippy::too_many_arguments)]
    async fn store_adapted(
        &self,
        parent: &LoadedModel,
        parent_id: &str,
        cfg: &ModelConfig,
        dataset_id: &str,
        records: AdaptedRecords,
        (new_tasks, rows): (&[NewTaskRow], &[NewObservation]),
        request: Option<&RequestKey>,
    ) -> CoreResult<AdaptOutcome> {
        let AdaptedRecords {
            outputs,
            snapshot,
            reports,
            posteriors,
        } = records;
        let id = new_id();
        let ready = ReadyModel {
            model: NewModel {
                id: id.clone(),
                name: cfg.name.clone(),
                dataset_id: Some(dataset_id.to_owned()),
                parent_id: Some(parent_id.to_owned()),
                config: json!(cfg).to_string(),
                snapshot,
                outputs: posteriors.iter().map(|(n, _)| n.clone()).collect(),
            },
            training: json!({ "outputs": reports }).to_string(),
            outputs,
        };
        let kept = request.map(|k| k.kept(201));
        self.store
            .create_ready_model(&ready, new_tasks, rows, kept.as_ref())
            .await?;
        self.loaded.insert(Arc::new(
            LoadedModel::new(
                id.clone(),
                Some(dataset_id.to_owned()),
                parent.inputs().to_vec(),
                parent.descriptors().map(<[String]>::to_vec),
                posteriors,
            )?
            .with_shared_features(parent.shared_features()),
        ));
        let view = self.models.get(&id).await?;
        answered(&self.store, request, &view).await;
        Ok(AdaptOutcome::Ready(view))
    }
}

/// Adapts (or conditions) one output's posterior to the new rows.
fn adapt_output(name: &str, post: &mtgp_gp::Posterior, rows: &NewRows<'_>) -> CoreResult<Adapted> {
    let mine = &rows.targets[name];
    Ok(match post.task(rows.task) {
        Some(t) => post.condition(t, &mine.points, &mine.values)?,
        None => post.adapt(new_task_rows(name, rows), adapt_options(rows))?,
    })
}

/// Every output's adaptation, in output order. They are independent: with more than one output
/// half of them run on a second thread (each reads its own parent factor, so two cores read two
/// factors at once). Outputs that share their task features (`shared`) adapt to a new task
/// together: its features are fitted once on all their rows (docs/design.md §1.12). Blocking.
pub(crate) fn adapt_outputs(
    outputs: &[(String, mtgp_gp::Posterior)],
    rows: &NewRows<'_>,
    shared: bool,
) -> CoreResult<Vec<(String, Adapted)>> {
    let new_task = outputs
        .first()
        .is_some_and(|(_, post)| post.task(rows.task).is_none());
    if shared && new_task {
        let tasks = outputs
            .iter()
            .map(|(name, post)| (post, new_task_rows(name, rows)))
            .collect();
        let adapted = mtgp_gp::Posterior::adapt_shared(tasks, adapt_options(rows))?;
        return Ok(outputs
            .iter()
            .map(|(name, _)| name.clone())
            .zip(adapted)
            .collect());
    }
    in_two_halves(outputs, |(name, post)| {
        Ok((name.clone(), adapt_output(name, post, rows)?))
    })
}

/// Output `name`'s rows of the new task.
fn new_task_rows(name: &str, rows: &NewRows<'_>) -> NewTask {
    NewTask {
        name: rows.task.to_owned(),
        attributes: rows.descriptor.to_vec(),
        inputs: rows.targets[name].points.clone(),
        outputs: rows.targets[name].values.clone(),
    }
}

fn adapt_options(rows: &NewRows<'_>) -> AdaptOptions {
    AdaptOptions {
        optimize: rows.optimize,
        ..AdaptOptions::default()
    }
}

#[cfg(test)]
mod tests;
