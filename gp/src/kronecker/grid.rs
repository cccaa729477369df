//! Finding the grid in a GP's rows (docs/design.md §1.10): tasks that share input vectors bit for
//! bit. The grid is a set of tasks `T` and of input vectors `X` such that every task of `T` has a
//! row at every vector of `X`; its rows (one per task and vector) are ordered task-major, and every
//! other row (a task outside `T`, a task's rows off `X`, a repeated row) is *off the grid*.
//!
//! Of all such grids the one with the most rows `|T|·|X|` is sought greedily: start from every
//! task with rows and the vectors they all share, and drop the task whose removal grows the grid
//! most until none does. The structure pays only when the grid holds most rows; [`Grid::pays`]
//! weighs its cost against the dense path's.

use std::collections::HashMap;

use crate::spec::DataKernel;
use crate::training_data::TrainingData;

/// The grid of a GP's rows.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Grid {
    /// The grid's tasks, ascending.
    pub tasks: Vec<usize>,
    /// The number of input vectors `n_x`.
    pub points: usize,
    /// Row indices: the grid's rows task-major (`order[a·n_x + i]` is task `tasks[a]` at vector
    /// `i`), then the rows off the grid in their original order.
    pub order: Vec<usize>,
    /// When the vectors are every combination of a few levels per input (a full factorial
    /// design): those levels.
    pub levels: Option<Levels>,
}

/// The levels of a full factorial grid: `n_x = Π_d L_d` vectors, one per combination.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Levels {
    /// Per input, per level: a grid vector at that level.
    pub representative: Vec<Vec<usize>>,
    /// The level of every grid vector in every input, row-major `n_x × D`.
    pub index: Vec<usize>,
}

/// The levels of the grid vectors `points` (row indices of `data`), when they form a full
/// factorial design.
fn levels(data: &TrainingData, points: &[usize]) -> Option<Levels> {
    let dim = data.dim();
    let mut representative = vec![Vec::new(); dim];
    let mut index = vec![0; points.len() * dim];
    for d in 0..dim {
        let mut seen: HashMap<u64, usize> = HashMap::new();
        for (i, &row) in points.iter().enumerate() {
            let next = representative[d].len();
            let level = *seen.entry(data.input(row)[d].to_bits()).or_insert(next);
            if level == next {
                representative[d].push(i);
            }
            index[i * dim + d] = level;
        }
    }
    // The vectors are distinct: as many as the combinations means every combination once.
    let combinations = representative
        .iter()
        .try_fold(1_usize, |p, r| p.checked_mul(r.len()))?;
    (combinations == points.len() && dim > 1).then_some(Levels {
        representative,
        index,
    })
}

impl Grid {
    /// Rows on the grid, `|T|·n_x`.
    pub fn grid_rows(&self) -> usize {
        self.tasks.len() * self.points
    }

    /// Rows off the grid.
    pub fn off_rows(&self) -> usize {
        self.order.len() - self.grid_rows()
    }

    /// Whether the structure is worth it under `kernel`: its cost (the eigendecompositions and
    /// the `n_x³` product of the gradient, the off-grid rows' Schur complement and their blocks of
    /// the gradient) against about `n³` for the dense factor, inverse and gradient. The constants
    /// are measured (docs/performance.md): an evaluation costs about `10 n_x³` flops' time on a
    /// full factorial grid under a product kernel, `25 n_x³` with an `n_x³` eigendecomposition.
    pub fn pays(&self, kernel: DataKernel) -> bool {
        let (nx, m, o) = (
            self.points as f64,
            self.tasks.len() as f64,
            self.off_rows() as f64,
        );
        let n = self.order.len() as f64;
        let product = self.levels.is_some() && matches!(kernel, DataKernel::Se | DataKernel::SeArd);
        let eigen = if product { 10.0 } else { 25.0 };
        let structured = eigen * nx.powi(3) + 8.0 * o * nx * nx * m + o.powi(3) + 6.0 * o * n;
        structured < 0.5 * n.powi(3)
    }
}

/// The grid of `data`'s rows, if one has at least two tasks and two input vectors.
pub(crate) fn find(data: &TrainingData) -> Option<Grid> {
    let m = data.task_count();
    // Every distinct input vector, in order of first appearance, with its first row per task.
    let mut index: HashMap<Vec<u64>, usize> = HashMap::new();
    let mut first_row: Vec<Vec<Option<usize>>> = Vec::new();
    for (row, &task) in data.tasks().iter().enumerate() {
        let key: Vec<u64> = data.input(row).iter().map(|x| x.to_bits()).collect();
        let next = first_row.len();
        let v = *index.entry(key).or_insert(next);
        if v == next {
            first_row.push(vec![None; m]);
        }
        first_row[v][task].get_or_insert(row);
    }
    let shared = |tasks: &[usize]| -> Vec<usize> {
        (0..first_row.len())
            .filter(|&v| tasks.iter().all(|&t| first_row[v][t].is_some()))
            .collect()
    };
    let mut tasks: Vec<usize> = (0..m).filter(|&t| data.tasks().contains(&t)).collect();
    let mut points = shared(&tasks);
    loop {
        let size = tasks.len() * points.len();
        let best = (0..tasks.len())
            .map(|drop| {
                let rest: Vec<usize> = tasks
                    .iter()
                    .enumerate()
                    .filter(|&(i, _)| i != drop)
                    .map(|(_, &t)| t)
                    .collect();
                let p = shared(&rest);
                (rest.len() * p.len(), rest, p)
            })
            .max_by_key(|(s, _, _)| *s);
        match best {
            Some((s, rest, p)) if s > size => (tasks, points) = (rest, p),
            _ => break,
        }
    }
    if tasks.len() < 2 || points.len() < 2 {
        return None;
    }
    let mut on_grid = vec![false; data.len()];
    let mut order = Vec::with_capacity(data.len());
    for &t in &tasks {
        for &v in &points {
            let row = first_row[v][t].expect("a grid task has every grid vector");
            on_grid[row] = true;
            order.push(row);
        }
    }
    let levels = levels(data, &order[..points.len()]);
    order.extend((0..data.len()).filter(|&r| !on_grid[r]));
    Some(Grid {
        tasks,
        points: points.len(),
        order,
        levels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows `(task, x)` in 1-D.
    fn rows(rows: &[(usize, f64)], tasks: usize) -> TrainingData {
        TrainingData::new(
            rows.iter().map(|r| r.1).collect(),
            1,
            rows.iter().map(|r| r.0).collect(),
            vec![0.0; rows.len()],
            (0..tasks).map(|t| format!("t{t}")).collect(),
            vec![],
        )
        .unwrap()
    }

    #[test]
    fn a_full_grid_is_found_in_any_row_order() {
        let d = rows(
            &[(1, 0.5), (0, 0.0), (0, 0.5), (1, 0.0), (0, 1.0), (1, 1.0)],
            2,
        );
        let g = find(&d).unwrap();
        assert_eq!(
            (g.tasks.clone(), g.points, g.off_rows()),
            (vec![0, 1], 3, 0)
        );
        // Task-major, the vectors in order of first appearance: 0.5, 0.0, 1.0.
        assert_eq!(g.order, vec![2, 1, 4, 0, 3, 5]);
    }

    #[test]
    fn missing_points_repeats_and_other_tasks_are_off_the_grid() {
        // Tasks 0 and 1 share 0, 1, 2; task 1 repeats 1 and has 3; task 2 has only 0.
        let d = rows(
            &[
                (0, 0.0),
                (0, 1.0),
                (0, 2.0),
                (1, 0.0),
                (1, 1.0),
                (1, 1.0),
                (1, 2.0),
                (1, 3.0),
                (2, 0.0),
            ],
            3,
        );
        let g = find(&d).unwrap();
        assert_eq!((g.tasks.clone(), g.points), (vec![0, 1], 3));
        assert_eq!(g.order, vec![0, 1, 2, 3, 4, 6, 5, 7, 8]);
    }

    #[test]
    fn near_identical_inputs_are_not_shared() {
        let near = 0.1_f64.next_up();
        let d = rows(
            &[(0, 0.1), (0, 0.2), (0, 0.3), (1, near), (1, 0.2), (1, 0.3)],
            2,
        );
        let g = find(&d).unwrap();
        assert_eq!((g.points, g.off_rows()), (2, 2));
        assert_eq!(&g.order[4..], &[0, 3]);
    }

    #[test]
    fn a_single_task_or_a_single_point_is_no_grid() {
        assert!(find(&rows(&[(0, 0.0), (0, 1.0), (0, 2.0)], 1)).is_none());
        assert!(find(&rows(&[(0, 0.0), (1, 0.0), (2, 0.0)], 3)).is_none());
    }

    #[test]
    fn a_task_that_shrinks_the_grid_is_left_out() {
        // Tasks 0, 1 share 4 vectors; task 2 has only 2 of them: {0,1} × 4 = 8 beats 3 × 2 = 6.
        let mut r = Vec::new();
        for x in 0..4 {
            r.push((0, f64::from(x)));
            r.push((1, f64::from(x)));
        }
        r.push((2, 0.0));
        r.push((2, 1.0));
        let g = find(&rows(&r, 3)).unwrap();
        assert_eq!(
            (g.tasks.clone(), g.points, g.off_rows()),
            (vec![0, 1], 4, 2)
        );
    }

    #[test]
    fn a_full_factorial_grid_has_levels() {
        // 3 × 2 levels in 2-D, shared by two tasks; then one combination missing.
        let rows = |skip: usize| {
            let mut inputs = Vec::new();
            let mut tasks = Vec::new();
            for t in 0..2 {
                for (c, (a, b)) in [0.0, 0.5, 1.0]
                    .iter()
                    .flat_map(|a| [2.0, 3.0].map(|b| (*a, b)))
                    .enumerate()
                {
                    if c != skip {
                        inputs.extend([a, b]);
                        tasks.push(t);
                    }
                }
            }
            let n = tasks.len();
            TrainingData::new(
                inputs,
                2,
                tasks,
                vec![0.0; n],
                vec!["a".into(), "b".into()],
                vec![],
            )
            .unwrap()
        };
        let g = find(&rows(usize::MAX)).unwrap();
        let levels = g.levels.unwrap();
        assert_eq!(levels.representative, vec![vec![0, 2, 4], vec![0, 1]]);
        assert_eq!(levels.index, vec![0, 0, 0, 1, 1, 0, 1, 1, 2, 0, 2, 1]);
        assert!(find(&rows(3)).unwrap().levels.is_none());
        // One input: the grid is its own levels, nothing to gain.
        assert!(
            find(&super::tests::rows(
                &[(0, 0.0), (0, 1.0), (1, 0.0), (1, 1.0)],
                2
            ))
            .unwrap()
            .levels
            .is_none()
        );
    }

    #[test]
    fn the_structure_pays_when_the_grid_holds_most_rows() {
        let grid = |tasks: usize, points: usize, off: usize, factorial: bool| Grid {
            tasks: (0..tasks).collect(),
            points,
            order: (0..tasks * points + off).collect(),
            levels: factorial.then(|| Levels {
                representative: vec![],
                index: vec![],
            }),
        };
        let se = DataKernel::SeArd;
        assert!(grid(6, 216, 0, false).pays(se));
        assert!(grid(6, 216, 8, true).pays(se));
        // Three tasks: only a factorial grid under a product kernel.
        assert!(grid(3, 216, 0, true).pays(se));
        assert!(!grid(3, 216, 0, true).pays(DataKernel::Matern52));
        assert!(!grid(3, 216, 0, false).pays(se));
        assert!(!grid(2, 200, 600, false).pays(se));
        assert!(!grid(2, 3, 0, false).pays(se));
    }
}
