//! Datasets: a named table of numeric columns; its tasks (the loads); all-or-nothing uploads of
//! rows as JSON or CSV; paging through the stored rows.

pub mod ingest;
pub mod views;

use std::collections::{BTreeMap, HashSet};

use mtgp_store::Store;
use mtgp_store::datasets::Dataset;
use mtgp_store::observations::{NewObservation, NewTaskRow};
use mtgp_store::tasks::Task;
use serde_json::Map;

use crate::names::{attribute_problems, name_problem};
use crate::request_key::{RequestKey, answered};
use crate::{CoreError, CoreResult, FieldError, Limits};
use ingest::{MAX_ERRORS, parse_csv, parse_json_rows};
use views::{
    CreateDataset, CreateTask, DatasetView, Inserted, ObservationPage, ObservationQuery,
    ObservationView, ObservationsUpload, TaskView,
};

/// Largest page of rows.
const MAX_PAGE: i64 = 1000;

/// An upload's body as it arrived: its media type (lower-cased, without parameters) and bytes.
#[derive(Debug, Clone, Copy)]
pub struct Upload<'a> {
    /// `text/csv`, `application/json` or `application/*+json`.
    pub media_type: &'a str,
    /// The body.
    pub bytes: &'a [u8],
}

/// Whether a media type is JSON (`application/json`, `application/*+json`).
pub fn is_json(media: &str) -> bool {
    media == "application/json" || (media.starts_with("application/") && media.ends_with("+json"))
}

/// The dataset use cases.
#[derive(Clone)]
pub struct Datasets {
    store: Store,
    limits: Limits,
}

impl From<Dataset> for DatasetView {
    fn from(d: Dataset) -> Self {
        DatasetView {
            id: d.id,
            name: d.name,
            columns: d.columns,
            description: d.description,
            task_count: d.task_count,
            observation_count: d.observation_count,
            created_at: d.created_at,
        }
    }
}

impl From<Task> for TaskView {
    fn from(t: Task) -> Self {
        TaskView {
            name: t.name,
            attributes: t.attributes,
            observation_count: t.observation_count,
            created_at: t.created_at,
        }
    }
}

impl Datasets {
    pub(crate) fn new(store: Store, limits: &Limits) -> Self {
        Self {
            store,
            limits: limits.clone(),
        }
    }

    /// Creates a dataset.
    #[tracing::instrument(skip_all, fields(name = %req.name))]
    pub async fn create(
        &self,
        req: CreateDataset,
        key: Option<&RequestKey>,
    ) -> CoreResult<DatasetView> {
        let mut errors = Vec::new();
        if let Some(p) = name_problem(&req.name) {
            errors.push(FieldError::new("name", p));
        } else if uuid::Uuid::parse_str(&req.name).is_ok() {
            errors.push(FieldError::new("name", "must not have the form of an id"));
        }
        if req.columns.is_empty() {
            errors.push(FieldError::new("columns", "must name at least one column"));
        }
        let mut seen = HashSet::new();
        for (i, c) in req.columns.iter().enumerate() {
            if let Some(p) = name_problem(c) {
                errors.push(FieldError::new(format!("columns[{i}]"), p));
            } else if c == "task" {
                errors.push(FieldError::new(
                    format!("columns[{i}]"),
                    "\"task\" is reserved for the task column of uploads",
                ));
            } else if !seen.insert(c.as_str()) {
                errors.push(FieldError::new(format!("columns[{i}]"), "duplicate column"));
            }
        }
        if !errors.is_empty() {
            return Err(CoreError::Invalid(errors));
        }
        let kept = key.map(|k| k.kept(201));
        let view: DatasetView = self
            .store
            .create_dataset(
                &req.name,
                &req.columns,
                req.description.as_deref(),
                kept.as_ref(),
            )
            .await?
            .into();
        answered(&self.store, key, &view).await;
        Ok(view)
    }

    /// Every dataset.
    pub async fn list(&self) -> CoreResult<Vec<DatasetView>> {
        Ok(self
            .store
            .datasets()
            .await?
            .into_iter()
            .map(Into::into)
            .collect())
    }

    /// The dataset with id or name `key`.
    pub async fn get(&self, key: &str) -> CoreResult<DatasetView> {
        Ok(self.store.dataset(key).await?.into())
    }

    /// Deletes a dataset (a conflict while one of its models is queued or training).
    pub async fn delete(&self, key: &str) -> CoreResult<()> {
        let d = self.store.dataset(key).await?;
        Ok(self.store.delete_dataset(&d.id).await?)
    }

    /// Creates a task.
    #[tracing::instrument(skip_all, fields(dataset = key, task = %req.name))]
    pub async fn create_task(
        &self,
        key: &str,
        req: CreateTask,
        request: Option<&RequestKey>,
    ) -> CoreResult<TaskView> {
        let d = self.store.dataset(key).await?;
        let mut errors = attribute_problems("attributes", &req.attributes);
        if let Some(p) = name_problem(&req.name) {
            errors.insert(0, FieldError::new("name", p));
        }
        if !errors.is_empty() {
            return Err(CoreError::Invalid(errors));
        }
        let kept = request.map(|k| k.kept(201));
        let view: TaskView = self
            .store
            .create_task(&d.id, &req.name, &req.attributes, kept.as_ref())
            .await?
            .into();
        answered(&self.store, request, &view).await;
        Ok(view)
    }

    /// The tasks of a dataset with their row counts.
    pub async fn tasks(&self, key: &str) -> CoreResult<Vec<TaskView>> {
        let d = self.store.dataset(key).await?;
        Ok(self
            .store
            .tasks(&d.id)
            .await?
            .into_iter()
            .map(Into::into)
            .collect())
    }

    /// Stores the rows of `upload` (JSON `{"observations": […]}` or CSV with header
    /// `task,<columns>`) in dataset `key`, all or nothing; unknown tasks are created when
    /// `create_tasks`. Returns the number of rows stored.
    #[tracing::instrument(skip_all, fields(dataset = key))]
    pub async fn upload(
        &self,
        key: &str,
        upload: Upload<'_>,
        create_tasks: bool,
        request: Option<&RequestKey>,
    ) -> CoreResult<usize> {
        let d = self.store.dataset(key).await?;
        let rows = if upload.media_type == "text/csv" {
            parse_csv(upload.bytes, &d.columns)?
        } else if is_json(upload.media_type) {
            let parsed: ObservationsUpload = crate::json::parse(upload.bytes)?;
            parse_json_rows(&parsed.observations, &d.columns)?
        } else {
            return Err(CoreError::UnsupportedMediaType(
                upload.media_type.to_owned(),
            ));
        };
        self.limits.check_rows("observations", rows.len())?;
        let inserted = self.insert(&d, rows, create_tasks, request).await?;
        answered(&self.store, request, &Inserted { inserted }).await;
        Ok(inserted)
    }

    async fn insert(
        &self,
        d: &Dataset,
        rows: Vec<NewObservation>,
        create_tasks: bool,
        request: Option<&RequestKey>,
    ) -> CoreResult<usize> {
        if rows.is_empty() {
            return Err(CoreError::invalid("observations", "must not be empty"));
        }
        let known: HashSet<String> = self
            .store
            .tasks(&d.id)
            .await?
            .into_iter()
            .map(|t| t.name)
            .collect();
        // New tasks are created in the order they first appear in the upload.
        let mut unknown: Vec<&str> = Vec::new();
        for r in &rows {
            if !known.contains(&r.task) && !unknown.contains(&r.task.as_str()) {
                unknown.push(&r.task);
            }
        }
        let mut new_tasks = Vec::new();
        if !unknown.is_empty() {
            if !create_tasks {
                return Err(CoreError::Invalid(
                    unknown
                        .iter()
                        .take(MAX_ERRORS)
                        .map(|t| {
                            FieldError::new(
                                "task",
                                format!(
                                    "unknown task {t:?} (pass ?create_tasks=true to create it)"
                                ),
                            )
                        })
                        .collect(),
                ));
            }
            let mut errors = Vec::new();
            for t in &unknown {
                match name_problem(t) {
                    Some(p) => errors.push(FieldError::new("task", format!("{t:?}: {p}"))),
                    None => new_tasks.push(NewTaskRow {
                        name: (*t).to_owned(),
                        attributes: Map::new(),
                    }),
                }
            }
            if !errors.is_empty() {
                return Err(CoreError::Invalid(errors));
            }
        }
        let kept = request.map(|k| k.kept(201));
        Ok(self
            .store
            .insert_observations(&d.id, &new_tasks, &rows, kept.as_ref())
            .await?)
    }

    /// A page of a dataset's rows.
    pub async fn observations(
        &self,
        key: &str,
        q: ObservationQuery,
    ) -> CoreResult<ObservationPage> {
        let limit = q.limit.unwrap_or(100);
        if !(1..=MAX_PAGE).contains(&limit) {
            return Err(CoreError::invalid("limit", "must be between 1 and 1000"));
        }
        let after = match &q.cursor {
            None => 0,
            Some(c) => c
                .parse::<i64>()
                .map_err(|_| CoreError::invalid("cursor", "not a cursor this API returned"))?,
        };
        let d = self.store.dataset(key).await?;
        let rows = self
            .store
            .observations_page(&d.id, q.task.as_deref(), after, limit + 1)
            .await?;
        // An unknown task is a 422 as everywhere else (docs/design.md §2), not an empty page;
        // looked up only when the page is empty, so paging a known task costs nothing more.
        if let Some(task) = q.task.as_deref().filter(|_| rows.is_empty())
            && !self
                .store
                .tasks(&d.id)
                .await?
                .iter()
                .any(|t| t.name == task)
        {
            return Err(CoreError::invalid(
                "task",
                format!("the dataset has no task {task:?}"),
            ));
        }
        let more = rows.len() as i64 > limit;
        let observations: Vec<ObservationView> = rows
            .into_iter()
            .take(limit as usize)
            .map(|r| ObservationView {
                id: r.id,
                task: r.task,
                // A column the row has no value of (an adapted row may leave out outputs) is
                // left out.
                values: d
                    .columns
                    .iter()
                    .cloned()
                    .zip(r.values)
                    .filter_map(|(c, v)| v.map(|v| (c, v)))
                    .collect::<BTreeMap<_, _>>(),
            })
            .collect();
        let next_cursor = if more {
            observations.last().map(|o| o.id.to_string())
        } else {
            None
        };
        Ok(ObservationPage {
            observations,
            next_cursor,
        })
    }
}
