//! Deterministic cross-validation folds from a seed, stratified by task (docs/design.md §1.4).

use rand::SeedableRng;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;

/// Fold index per row in `0..folds`: within each task the rows are shuffled by `seed` and dealt
/// round-robin, so every fold gets a share of every task. The dealing continues where the
/// previous task stopped, so tasks with fewer rows than folds do not all land in fold 0 and the
/// folds' sizes differ by at most one.
#[track_caller]
pub fn assign(tasks: &[usize], task_count: usize, folds: usize, seed: u64) -> Vec<usize> {
    assert!(folds >= 1, "at least one fold");
    let mut by_task: Vec<Vec<usize>> = vec![Vec::new(); task_count];
    for (i, &t) in tasks.iter().enumerate() {
        assert!(t < task_count, "task index out of range");
        by_task[t].push(i);
    }
    let mut rng = StdRng::seed_from_u64(seed);
    let mut out = vec![0; tasks.len()];
    let mut next = 0;
    for rows in &mut by_task {
        rows.shuffle(&mut rng);
        for &i in rows.iter() {
            out[i] = next % folds;
            next += 1;
        }
    }
    out
}
