//! Datasets and tasks.

use std::collections::HashSet;

use serde_json::{Map, Value};

use super::types::{CreateDataset, CreateTask, DatasetView, TaskView};
use super::{FieldError, Service, ServiceError, ServiceResult};
use crate::store::datasets::Dataset;
use crate::store::tasks::Task;

/// Longest name accepted.
const MAX_NAME: usize = 100;

/// Why `name` is not a valid dataset, task or column name, if it is not.
pub fn name_problem(name: &str) -> Option<&'static str> {
    if name.is_empty() {
        Some("must not be empty")
    } else if name.len() > MAX_NAME {
        Some("must be at most 100 characters")
    } else if !name
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'))
    {
        Some("may contain only letters, digits, '.', '_' and '-'")
    } else {
        None
    }
}

/// Task attributes must be numbers, strings or booleans (so `descriptors` can use the numbers).
pub fn attribute_problems(field: &str, attributes: &Map<String, Value>) -> Vec<FieldError> {
    attributes
        .iter()
        .filter(|(_, v)| match v {
            Value::Number(n) => n.as_f64().is_none_or(|x| !x.is_finite()),
            Value::String(_) | Value::Bool(_) => false,
            _ => true,
        })
        .map(|(k, _)| {
            FieldError::new(
                format!("{field}.{k}"),
                "must be a number, string or boolean",
            )
        })
        .collect()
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

impl Service {
    /// Creates a dataset.
    #[tracing::instrument(skip_all, fields(name = %req.name))]
    pub async fn create_dataset(&self, req: CreateDataset) -> ServiceResult<DatasetView> {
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
            return Err(ServiceError::Invalid(errors));
        }
        Ok(self
            .store
            .create_dataset(&req.name, &req.columns, req.description.as_deref())
            .await?
            .into())
    }

    /// Every dataset.
    pub async fn datasets(&self) -> ServiceResult<Vec<DatasetView>> {
        Ok(self
            .store
            .datasets()
            .await?
            .into_iter()
            .map(Into::into)
            .collect())
    }

    /// The dataset with id or name `key`.
    pub async fn dataset(&self, key: &str) -> ServiceResult<DatasetView> {
        Ok(self.store.dataset(key).await?.into())
    }

    /// Deletes a dataset (a conflict while one of its models is queued or training).
    pub async fn delete_dataset(&self, key: &str) -> ServiceResult<()> {
        let d = self.store.dataset(key).await?;
        Ok(self.store.delete_dataset(&d.id).await?)
    }

    /// Creates a task.
    #[tracing::instrument(skip_all, fields(dataset = key, task = %req.name))]
    pub async fn create_task(&self, key: &str, req: CreateTask) -> ServiceResult<TaskView> {
        let d = self.store.dataset(key).await?;
        let mut errors = attribute_problems("attributes", &req.attributes);
        if let Some(p) = name_problem(&req.name) {
            errors.insert(0, FieldError::new("name", p));
        }
        if !errors.is_empty() {
            return Err(ServiceError::Invalid(errors));
        }
        Ok(self
            .store
            .create_task(&d.id, &req.name, &req.attributes)
            .await?
            .into())
    }

    /// The tasks of a dataset with their row counts.
    pub async fn tasks(&self, key: &str) -> ServiceResult<Vec<TaskView>> {
        let d = self.store.dataset(key).await?;
        Ok(self
            .store
            .tasks(&d.id)
            .await?
            .into_iter()
            .map(Into::into)
            .collect())
    }
}
