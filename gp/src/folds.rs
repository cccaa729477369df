//! Deterministic cross-validation folds from a seed, stratified by task. (Owner: objective work.)

/// Fold index per row in `0..folds`: within each task the rows are shuffled by `seed` and dealt
/// round-robin, so every fold gets a share of every task.
pub fn assign(_tasks: &[usize], _task_count: usize, _folds: usize, _seed: u64) -> Vec<usize> {
    todo!()
}
