//! Seeded synthetic multi-task problems: smooth related outputs of each task on uniformly drawn
//! inputs, plus a little uniform noise; the task similarities, kernels, noise models and objectives
//! of the kernel battery; and the specs and hyperparameters the model tests build at.

use std::ops::Range;

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use crate::hyperparameters::Hyperparameters;
use crate::spec::{
    DataKernel, FitOptions, FreeFormParametrization, ModelKind, ModelSpec, NoiseModel, Objective,
    TaskSimilarity,
};
use crate::training_data::TrainingData;

/// A source of uniform draws.
pub trait Uniform {
    /// A draw from `range`.
    fn uniform(&mut self, range: Range<f64>) -> f64;
}

impl Uniform for StdRng {
    fn uniform(&mut self, range: Range<f64>) -> f64 {
        self.random_range(range)
    }
}

/// A small deterministic linear congruential generator, of which the benchmarks need no
/// statistical quality.
pub struct Lcg(pub u64);

impl Lcg {
    /// The next draw in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

impl Uniform for Lcg {
    fn uniform(&mut self, range: Range<f64>) -> f64 {
        range.start + (range.end - range.start) * self.unit()
    }
}

/// Rows of a synthetic problem.
pub struct Rows {
    /// Row-major inputs.
    pub inputs: Vec<f64>,
    /// Task per row.
    pub tasks: Vec<usize>,
    /// Output per row.
    pub outputs: Vec<f64>,
    /// The input dimension.
    pub dim: usize,
}

impl Rows {
    /// The training data of these rows.
    pub fn data(self, names: Vec<String>, attributes: Vec<Vec<f64>>) -> TrainingData {
        TrainingData::new(
            self.inputs,
            self.dim,
            self.tasks,
            self.outputs,
            names,
            attributes,
        )
        .expect("valid data")
    }
}

/// `tasks × rows` rows, task after task: each row's `dim` inputs drawn uniformly from `inputs`,
/// then its output `output(inputs, task) + noise(rng)`.
pub fn draw_rows<R: Uniform>(
    rng: &mut R,
    (tasks, rows, dim): (usize, usize, usize),
    inputs: Range<f64>,
    output: impl Fn(&[f64], usize) -> f64,
    noise: impl Fn(&mut R) -> f64,
) -> Rows {
    let n = tasks * rows;
    let (mut x, mut t, mut y) = (
        Vec::with_capacity(n * dim),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    for task in 0..tasks {
        for _ in 0..rows {
            let p: Vec<f64> = (0..dim).map(|_| rng.uniform(inputs.clone())).collect();
            let v = output(&p, task) + noise(rng);
            x.extend(p);
            t.push(task);
            y.push(v);
        }
    }
    Rows {
        inputs: x,
        tasks: t,
        outputs: y,
        dim,
    }
}

/// `0.05 · u`, `u` uniform on `[−1, 1)`.
fn small_noise(rng: &mut StdRng) -> f64 {
    0.05 * rng.uniform(-1.0..1.0)
}

/// Names `{prefix}0`, `{prefix}1`, ...
fn names(prefix: &str, tasks: usize) -> Vec<String> {
    (0..tasks).map(|i| format!("{prefix}{i}")).collect()
}

/// One attribute per task, `100·i + offset` (for `descriptors`).
fn attributes(tasks: usize, offset: f64) -> Vec<Vec<f64>> {
    (0..tasks)
        .map(|i| vec![100.0 * i as f64 + offset])
        .collect()
}

/// The battery's problems: `tasks` tasks with `rows` rows each in `dim` inputs on [0, 2], smooth
/// related outputs with a little noise, and one attribute per task.
pub fn problem(tasks: usize, rows: usize, dim: usize, seed: u64) -> TrainingData {
    let rows = draw_rows(
        &mut StdRng::seed_from_u64(seed),
        (tasks, rows, dim),
        0.0..2.0,
        |p, task| {
            let shift = 0.3 * task as f64;
            (1.5 * p[0] + shift).sin() + 0.3 * p.iter().sum::<f64>()
        },
        small_noise,
    );
    rows.data(names("task", tasks), attributes(tasks, 20.0))
}

/// Rows on one grid: `points` input vectors drawn in `dim` inputs on [0, 2] and shared by `tasks`
/// tasks (see [`rows_on_grid`] for the rows off it).
pub fn grid_problem(
    (tasks, points, dim): (usize, usize, usize),
    extra: usize,
    missing: usize,
    seed: u64,
) -> TrainingData {
    let mut rng = StdRng::seed_from_u64(seed);
    let grid: Vec<Vec<f64>> = (0..points)
        .map(|_| (0..dim).map(|_| rng.uniform(0.0..2.0)).collect())
        .collect();
    rows_on_grid(&grid, tasks, extra, missing, &mut rng)
}

/// Rows on a full factorial grid: `levels` equally spaced values on [0, 2] in each of `dim`
/// inputs (`levels^dim` vectors, the first input fastest, as the simulator's `big`), shared by
/// `tasks` tasks (see [`rows_on_grid`] for the rows off it).
pub fn factorial_problem(
    (tasks, levels, dim): (usize, usize, usize),
    extra: usize,
    missing: usize,
    seed: u64,
) -> TrainingData {
    let count = levels.pow(dim as u32);
    let grid: Vec<Vec<f64>> = (0..count)
        .map(|mut c| {
            (0..dim)
                .map(|_| {
                    let level = c % levels;
                    c /= levels;
                    2.0 * level as f64 / (levels - 1).max(1) as f64
                })
                .collect()
        })
        .collect();
    rows_on_grid(
        &grid,
        tasks,
        extra,
        missing,
        &mut StdRng::seed_from_u64(seed),
    )
}

/// Every task a row at every vector of `grid`, task after task, the outputs of [`problem`]; then,
/// off the grid: `extra` rows of task 0 at fresh inputs and one repeat of its first row, and the
/// last task's rows at its first `len − missing` vectors only.
pub fn rows_on_grid(
    grid: &[Vec<f64>],
    tasks: usize,
    extra: usize,
    missing: usize,
    rng: &mut StdRng,
) -> TrainingData {
    let dim = grid[0].len();
    let output = |p: &[f64], task: usize| {
        (1.5 * p[0] + 0.3 * task as f64).sin() + 0.3 * p.iter().sum::<f64>()
    };
    let (mut x, mut t, mut y) = (Vec::new(), Vec::new(), Vec::new());
    let mut push = |p: &[f64], task: usize, rng: &mut StdRng| {
        x.extend_from_slice(p);
        t.push(task);
        y.push(output(p, task) + small_noise(rng));
    };
    for task in 0..tasks {
        let count = if task + 1 == tasks {
            grid.len() - missing
        } else {
            grid.len()
        };
        for p in &grid[..count] {
            push(p, task, rng);
        }
    }
    for _ in 0..extra {
        let p: Vec<f64> = (0..dim).map(|_| rng.uniform(0.0..2.0)).collect();
        push(&p, 0, rng);
    }
    if extra > 0 {
        push(&grid[0], 0, rng);
    }
    Rows {
        inputs: x,
        tasks: t,
        outputs: y,
        dim,
    }
    .data(names("task", tasks), attributes(tasks, 20.0))
}

/// The model tests' data: `tasks × rows` rows in `dim` inputs on [0, 3]; related sine-shaped
/// tasks with a little noise, offset from zero so normalization matters, and one attribute per
/// task.
pub fn data(tasks: usize, rows: usize, dim: usize, seed: u64) -> TrainingData {
    let rows = draw_rows(
        &mut StdRng::seed_from_u64(seed),
        (tasks, rows, dim),
        0.0..3.0,
        |p, task| {
            5.0 + 2.0 * (1.3 * p[0] + 0.4 * task as f64).sin() + 0.5 * p.iter().skip(1).sum::<f64>()
        },
        small_noise,
    );
    rows.data(names("load", tasks), attributes(tasks, 0.0))
}

/// Phase-shifted, scaled sines `(1 + l)·sin(1.4x + l)` of the loads `l = task / tasks` in `dim`
/// inputs on [0, 3] (the others add `0.3·x_d`), with a little noise from `rng`.
pub fn loads<R: Uniform>(
    rng: &mut R,
    (tasks, rows, dim): (usize, usize, usize),
    noise: impl Fn(&mut R) -> f64,
) -> Rows {
    draw_rows(
        rng,
        (tasks, rows, dim),
        0.0..3.0,
        |p, task| {
            let load = task as f64 / tasks as f64;
            (1.4 * p[0] + load).sin() * (1.0 + load) + 0.3 * p.iter().skip(1).sum::<f64>()
        },
        noise,
    )
}

/// The benchmarks' hyperparameters: unit signal, length scale 0.8, noise 1e-3, task features
/// spread along a line.
pub fn bench_hyperparameters(tasks: usize, dim: usize) -> Hyperparameters {
    Hyperparameters {
        signal_variance: 1.0,
        lengthscales: vec![0.8; dim],
        noise_variance: 1e-3,
        task_features: Some(
            (0..tasks)
                .map(|p| vec![0.4 * p as f64, 0.1 * p as f64])
                .collect(),
        ),
        ..Hyperparameters::default()
    }
}

/// The benchmarks' data: [`loads`] from a fixed [`Lcg`], noise `0.05·(u − ½)`.
pub fn bench_data(tasks: usize, rows: usize, dim: usize) -> TrainingData {
    let rows = loads(&mut Lcg(7), (tasks, rows, dim), |rng| {
        0.05 * rng.uniform(-0.5..0.5)
    });
    rows.data(names("load", tasks), Vec::new())
}

/// The objective benchmark's data: six tasks of `rows` rows in `dim` inputs on [−1.5, 1.5], named
/// by their loads (`0g`, `100g`, ...) and with the load as attribute.
pub fn objective_bench_data(rows: usize, dim: usize) -> TrainingData {
    const TASKS: usize = 6;
    let rows = draw_rows(
        &mut StdRng::seed_from_u64(7),
        (TASKS, rows, dim),
        -1.5..1.5,
        |p, task| (2.0 * p[0] + 0.4 * task as f64).sin() + 0.2 * p.iter().sum::<f64>(),
        small_noise,
    );
    let names = (0..TASKS).map(|i| format!("{}g", 100 * i)).collect();
    rows.data(names, attributes(TASKS, 0.0))
}

/// Every task similarity of the battery, named, with `fixed` as the frozen features of
/// `fixed_features` (one per task).
pub fn similarities_with(fixed: Vec<Vec<f64>>) -> Vec<(&'static str, ModelKind, TaskSimilarity)> {
    let free_form = |parametrization| TaskSimilarity::FreeForm { parametrization };
    vec![
        (
            "features",
            ModelKind::Multitask,
            TaskSimilarity::Features { dim: 2 },
        ),
        (
            "cholesky_full",
            ModelKind::Multitask,
            free_form(FreeFormParametrization::Cholesky { rank: None }),
        ),
        (
            "cholesky_rank1",
            ModelKind::Multitask,
            free_form(FreeFormParametrization::Cholesky { rank: Some(1) }),
        ),
        (
            "nearest_spd",
            ModelKind::Multitask,
            free_form(FreeFormParametrization::NearestSpd),
        ),
        (
            "descriptors",
            ModelKind::Multitask,
            TaskSimilarity::Descriptors { extra_features: 0 },
        ),
        (
            "descriptors_extra",
            ModelKind::Multitask,
            TaskSimilarity::Descriptors { extra_features: 1 },
        ),
        (
            "fixed_features",
            ModelKind::Multitask,
            TaskSimilarity::FixedFeatures { features: fixed },
        ),
        (
            "pooled",
            ModelKind::Pooled,
            TaskSimilarity::Features { dim: 2 },
        ),
    ]
}

/// Every task similarity of the battery for `m` tasks.
pub fn similarities(m: usize) -> Vec<(&'static str, ModelKind, TaskSimilarity)> {
    similarities_with(
        (0..m)
            .map(|p| vec![0.4 * p as f64, -0.2 * p as f64])
            .collect(),
    )
}

/// Every data kernel.
pub const KERNELS: [DataKernel; 3] = [DataKernel::Se, DataKernel::SeArd, DataKernel::Matern52];
/// Every noise model.
pub const NOISES: [NoiseModel; 2] = [NoiseModel::Shared, NoiseModel::PerTask];
/// Both objectives (three folds).
pub const OBJECTIVES: [Objective; 2] = [
    Objective::MarginalLikelihood,
    Objective::CrossValidation { folds: 3 },
];

/// A battery case's spec, the other settings the defaults.
pub fn battery_spec(
    kind: ModelKind,
    kernel: DataKernel,
    similarity: TaskSimilarity,
    noise: NoiseModel,
    objective: Objective,
) -> ModelSpec {
    ModelSpec {
        kind,
        kernel,
        task_similarity: similarity,
        noise,
        objective,
        ..ModelSpec::default()
    }
}

/// A marginal-likelihood spec of `kind` with `features` (dim 2), shared noise, two restarts of at
/// most 60 iterations.
pub fn model_spec(kind: ModelKind, normalize: bool) -> ModelSpec {
    ModelSpec {
        kind,
        kernel: DataKernel::SeArd,
        task_similarity: TaskSimilarity::Features { dim: 2 },
        noise: NoiseModel::Shared,
        objective: Objective::MarginalLikelihood,
        options: FitOptions {
            restarts: 2,
            seed: 3,
            max_iterations: 60,
            normalize,
            ..FitOptions::default()
        },
    }
}

/// The benchmarks' spec: `multitask`, `se_ard`, features of dimension 2, shared noise, the
/// default fit options.
pub fn bench_spec(objective: Objective) -> ModelSpec {
    ModelSpec {
        kind: ModelKind::Multitask,
        kernel: DataKernel::SeArd,
        task_similarity: TaskSimilarity::Features { dim: 2 },
        noise: NoiseModel::Shared,
        objective,
        options: FitOptions::default(),
    }
}

/// Hyperparameters in original units for `m` tasks in `dim` inputs.
pub fn hyper(m: usize, dim: usize) -> Hyperparameters {
    Hyperparameters {
        signal_variance: 1.7,
        lengthscales: (0..dim).map(|d| 0.8 + 0.3 * d as f64).collect(),
        noise_variance: 0.02,
        task_features: Some(
            (0..m)
                .map(|p| vec![0.5 * p as f64, 0.3 * (p as f64).sin()])
                .collect(),
        ),
        ..Hyperparameters::default()
    }
}
