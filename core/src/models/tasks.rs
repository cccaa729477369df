//! The tasks a ready model knows, per output: names, learned features, similarity, rows.

use std::collections::BTreeMap;

use super::views::{ModelTask, ModelTasks, OutputTasks};
use crate::loaded::LoadedModel;

/// Per output: task names, features, similarity matrix, rows per task. Blocking (kernel
/// evaluations).
pub(super) fn of(m: &LoadedModel) -> ModelTasks {
    let mut outputs = BTreeMap::new();
    for (name, p) in m.outputs() {
        let fm = p.model();
        let features = fm.task_features();
        let rows = fm.data().rows_per_task();
        let tasks = fm
            .data()
            .task_names()
            .iter()
            .enumerate()
            .map(|(i, t)| ModelTask {
                name: t.clone(),
                features: features.as_ref().and_then(|f| f.get(i).cloned()),
                rows: rows[i],
            })
            .collect();
        outputs.insert(
            name.clone(),
            OutputTasks {
                tasks,
                similarity: fm.task_similarity(),
            },
        );
    }
    // Shared features are one embedding: the first output's is every output's.
    let shared = m
        .shared_features()
        .then(|| outputs.values().next().cloned())
        .flatten();
    ModelTasks { outputs, shared }
}
