//! The thesis's protocol (§3 "Dataset", Fig. 3.2): the new task 430 g, 25 % of its rows held out,
//! a share of the rest for training, the previously seen tasks with all their rows.

use rand::SeedableRng;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;

use mtgp_gp::{
    DataKernel, FitOptions, FreeFormParametrization, ModelKind, ModelSpec, NoiseModel, Objective,
    TaskSimilarity, TrainingData,
};

use crate::UnknownName;
use crate::sim::{self, Preset, Row, SimParams};

/// The new task, g.
pub const NEW_TASK_G: u32 = 430;
/// The previously seen tasks in the order they are added, g: the extremes first, then ascending.
pub const PREVIOUS_ORDER_G: [u32; 5] = [0, 600, 78, 200, 300];
/// Shares of the new task's non-validation rows used for training, %.
pub const AMOUNTS_PCT: [u32; 5] = [5, 10, 20, 70, 90];
/// Share of the new task's rows held out for validation.
pub const VALIDATION_FRACTION: f64 = 0.25;

/// Which map is learned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// Cable 4 from the pressures (p1 for `small`, p1..p3 for `big`).
    Forward,
    /// Pressure p1 from cable 4 (`small`) or from the proximal cables c1..c3 (`big`).
    Inverse,
}

impl Direction {
    /// Both directions, in the order the command line lists them.
    pub const ALL: [Direction; 2] = [Direction::Forward, Direction::Inverse];

    /// Its name in `results.csv` and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Direction::Forward => "forward",
            Direction::Inverse => "inverse",
        }
    }

    /// What is learned from what, in one line (the command line's help for the name).
    pub fn about(self) -> &'static str {
        match self {
            Direction::Forward => "Cable 4 from the pressures (p1 for `small`, p1..p3 for `big`)",
            Direction::Inverse => {
                "Pressure p1 from cable 4 (`small`) or from the proximal cables c1..c3 (`big`)"
            }
        }
    }
}

impl std::fmt::Display for Direction {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Direction {
    type Err = UnknownName;

    /// The direction of that [`Direction::name`].
    fn from_str(name: &str) -> Result<Self, Self::Err> {
        crate::by_name("direction", &Direction::ALL, Direction::name, name)
    }
}

/// A way of fitting the new task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Method {
    /// MTGP, learned 2-D task features, cross-validation objective (the default).
    FeaturesCv,
    /// MTGP, learned task features, marginal likelihood.
    FeaturesMll,
    /// MTGP, free-form task covariance projected to the nearest SPD matrix, cross-validation.
    NearestSpdCv,
    /// MTGP, free-form task covariance `W Wᵀ + diag κ` (full rank), cross-validation.
    CholeskyCv,
    /// One GP on the new task alone (the thesis's "0 previously seen tasks").
    Independent,
    /// One GP on all rows, the task ignored.
    Pooled,
    /// Inverse direction: the MTGP (features, CV) fitted on the inverted data.
    InvInv,
    /// Inverse direction: task features of the forward fit frozen, the rest re-fitted inverted.
    FwdInv,
}

impl Method {
    /// Its name in `results.csv`.
    pub fn name(self) -> &'static str {
        match self {
            Method::FeaturesCv => "mtgp-features-cv",
            Method::FeaturesMll => "mtgp-features-mll",
            Method::NearestSpdCv => "mtgp-nearest-spd-cv",
            Method::CholeskyCv => "mtgp-cholesky-cv",
            Method::Independent => "independent",
            Method::Pooled => "pooled",
            Method::InvInv => "inv-inv",
            Method::FwdInv => "fwd-inv",
        }
    }

    /// The methods of a direction (`independent` is the baseline of both).
    pub fn all(direction: Direction) -> Vec<Method> {
        match direction {
            Direction::Forward => vec![
                Method::FeaturesCv,
                Method::FeaturesMll,
                Method::NearestSpdCv,
                Method::CholeskyCv,
                Method::Independent,
                Method::Pooled,
            ],
            Direction::Inverse => vec![Method::InvInv, Method::FwdInv, Method::Independent],
        }
    }

    /// The method of `direction` called `name` in `results.csv`.
    pub fn from_name(direction: Direction, name: &str) -> Option<Method> {
        Method::all(direction)
            .into_iter()
            .find(|m| m.name() == name)
    }

    /// Whether its result depends on the previously seen tasks (`independent` does not: it is
    /// fitted once per amount and reported under 0 previously seen tasks).
    pub fn uses_previous_tasks(self) -> bool {
        self != Method::Independent
    }

    /// The model spec (for [`Method::FwdInv`], the inverse fit given the forward features).
    pub fn spec(self, restarts: usize, seed: u64, fixed: Option<Vec<Vec<f64>>>) -> ModelSpec {
        let cv = Objective::CrossValidation { folds: 4 };
        let (kind, task_similarity, objective) = match self {
            Method::FeaturesCv | Method::InvInv => (
                ModelKind::Multitask,
                TaskSimilarity::Features { dim: 2 },
                cv,
            ),
            Method::FeaturesMll => (
                ModelKind::Multitask,
                TaskSimilarity::Features { dim: 2 },
                Objective::MarginalLikelihood,
            ),
            Method::NearestSpdCv => (
                ModelKind::Multitask,
                TaskSimilarity::FreeForm {
                    parametrization: FreeFormParametrization::NearestSpd,
                },
                cv,
            ),
            Method::CholeskyCv => (
                ModelKind::Multitask,
                TaskSimilarity::FreeForm {
                    parametrization: FreeFormParametrization::Cholesky { rank: None },
                },
                cv,
            ),
            Method::Independent => (
                ModelKind::Independent,
                TaskSimilarity::Features { dim: 2 },
                cv,
            ),
            Method::Pooled => (ModelKind::Pooled, TaskSimilarity::Features { dim: 2 }, cv),
            Method::FwdInv => (
                ModelKind::Multitask,
                TaskSimilarity::FixedFeatures {
                    features: fixed.unwrap_or_default(),
                },
                cv,
            ),
        };
        ModelSpec {
            kind,
            kernel: DataKernel::SeArd,
            task_similarity,
            noise: NoiseModel::Shared,
            objective,
            options: FitOptions {
                restarts,
                seed,
                ..FitOptions::default()
            },
        }
    }
}

/// The simulated data arranged for the protocol.
#[derive(Debug, Clone)]
pub struct Problem {
    /// The preset.
    pub preset: Preset,
    /// Rows per load, in [`Problem::loads`] order.
    rows: Vec<Vec<Row>>,
    /// Noise-free rows per load (the "true" curves of the figures).
    truth: Vec<Vec<Row>>,
    /// Loads, g: the previously seen ones in order, then the new task.
    loads: Vec<u32>,
    /// Row indices of the new task held out for validation.
    pub validation: Vec<usize>,
    /// The other row indices of the new task, shuffled; a training subset is a prefix of a
    /// repeat's own shuffle of these.
    pub pool: Vec<usize>,
    seed: u64,
}

impl Problem {
    /// Simulates the data with `seed` and draws the validation rows from it.
    pub fn new(preset: Preset, seed: u64) -> Result<Self, sim::SimError> {
        let loads: Vec<u32> = PREVIOUS_ORDER_G
            .iter()
            .copied()
            .chain([NEW_TASK_G])
            .collect();
        let by_load = |params: &SimParams| -> Result<Vec<Vec<Row>>, sim::SimError> {
            let rows = sim::dataset_with(params, preset, seed, &loads)?;
            Ok(rows
                .chunks(preset.rows_per_task())
                .map(<[Row]>::to_vec)
                .collect())
        };
        let rows = by_load(&SimParams::default())?;
        let truth = by_load(&SimParams::default().noise_free())?;
        let n = preset.rows_per_task();
        let mut order: Vec<usize> = (0..n).collect();
        order.shuffle(&mut StdRng::seed_from_u64(seed ^ 0x7a11_da7e));
        let held = (VALIDATION_FRACTION * n as f64).round() as usize;
        let mut validation = order[..held].to_vec();
        validation.sort_unstable();
        Ok(Self {
            preset,
            rows,
            truth,
            loads,
            validation,
            pool: order[held..].to_vec(),
            seed,
        })
    }

    /// Training rows of the new task for `amount_pct` in repeat `repeat`: the first
    /// `round(amount · |pool|)` (at least 1) of the repeat's shuffle, so amounts are nested.
    pub fn training_rows(&self, amount_pct: u32, repeat: usize) -> Vec<usize> {
        let mut pool = self.pool.clone();
        let stream = self.seed ^ (repeat as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        pool.shuffle(&mut StdRng::seed_from_u64(stream));
        let k = ((f64::from(amount_pct) / 100.0 * pool.len() as f64).round() as usize).max(1);
        pool.truncate(k);
        pool
    }

    /// Number of rows per task.
    pub fn rows_per_task(&self) -> usize {
        self.preset.rows_per_task()
    }

    /// `(inputs, output)` of a row: forward `([p1] or [p1, p2, p3], c4)`, inverse `([c4], p1)`
    /// (`small`) or `([c1, c2, c3], p1)` (`big` and `trajectory`: with three chambers moved, one
    /// cable cannot tell which chamber moved it, while the three proximal cables determine the
    /// pose).
    pub fn encode(&self, row: &Row, direction: Direction) -> (Vec<f64>, f64) {
        let chambers = self.preset.chambers();
        match direction {
            Direction::Forward => (row.pressures[..chambers].to_vec(), row.cables[3]),
            Direction::Inverse if chambers == 1 => (vec![row.cables[3]], row.pressures[0]),
            Direction::Inverse => (row.cables[..3].to_vec(), row.pressures[0]),
        }
    }

    /// Noise-free rows of load index `t` at chamber pressures `(p1, p2, p3, 0, 0, 0)` for each
    /// `p1` in `p1s`: a 1-D slice through a 3-D input space, for figures.
    pub fn slice_truth(
        &self,
        t: usize,
        p1s: &[f64],
        (p2, p3): (f64, f64),
    ) -> Result<Vec<Row>, sim::SimError> {
        let trunk = sim::Trunk::new(SimParams::default().noise_free())?;
        let load_kg = f64::from(self.loads[t]) / 1000.0;
        p1s.iter()
            .map(|&p1| {
                let pressures = [p1, p2, p3, 0.0, 0.0, 0.0];
                Ok(Row {
                    task: sim::task_name(self.loads[t]),
                    pressures,
                    cables: trunk.equilibrium(&pressures, load_kg)?.cables,
                })
            })
            .collect()
    }

    /// Measured row `i` of the new task.
    pub fn new_task_row(&self, i: usize) -> &Row {
        &self.rows[self.new_index()][i]
    }

    /// Input dimension.
    pub fn dim(&self, direction: Direction) -> usize {
        self.encode(&self.rows[0][0], direction).0.len()
    }

    /// Names of the tasks of a training set with `previous` previously seen tasks: those, then
    /// the new task (index `previous`).
    pub fn task_names(&self, previous: usize) -> Vec<String> {
        (0..previous)
            .chain([self.new_index()])
            .map(|t| sim::task_name(self.loads[t]))
            .collect()
    }

    /// The training set: all rows of the first `previous` tasks of [`PREVIOUS_ORDER_G`] and rows
    /// `new_rows` of the new task.
    pub fn training_data(
        &self,
        direction: Direction,
        previous: usize,
        new_rows: &[usize],
    ) -> Result<TrainingData, mtgp_gp::GpError> {
        let mut inputs = Vec::new();
        let mut tasks = Vec::new();
        let mut outputs = Vec::new();
        let mut push = |row: &Row, task: usize| {
            let (x, y) = self.encode(row, direction);
            inputs.extend(x);
            outputs.push(y);
            tasks.push(task);
        };
        for (t, rows) in self.rows.iter().take(previous).enumerate() {
            rows.iter().for_each(|row| push(row, t));
        }
        for &i in new_rows {
            push(&self.rows[self.new_index()][i], previous);
        }
        TrainingData::new(
            inputs,
            self.dim(direction),
            tasks,
            outputs,
            self.task_names(previous),
            Vec::new(),
        )
    }

    /// Rows `indices` of the new task, encoded: row-major inputs and outputs.
    pub fn new_task_rows(&self, direction: Direction, indices: &[usize]) -> (Vec<f64>, Vec<f64>) {
        self.encode_rows(&self.rows[self.new_index()], direction, indices)
    }

    /// Rows `indices` of the new task as `(pressures, cable c)`: the chambers' pressures to cable
    /// `cable` (0-based, c1..c6), for models of every cable.
    pub fn new_task_cable_rows(&self, cable: usize, indices: &[usize]) -> (Vec<f64>, Vec<f64>) {
        self.cable_rows_of(&self.rows[self.new_index()], cable, indices)
    }

    /// All measured rows of load index `t` as `(pressures, cable c)` (see
    /// [`Problem::new_task_cable_rows`]).
    pub fn task_cable_rows(&self, cable: usize, t: usize) -> (Vec<f64>, Vec<f64>) {
        let all: Vec<usize> = (0..self.rows_per_task()).collect();
        self.cable_rows_of(&self.rows[t], cable, &all)
    }

    fn cable_rows_of(&self, rows: &[Row], cable: usize, indices: &[usize]) -> (Vec<f64>, Vec<f64>) {
        let chambers = self.preset.chambers();
        let mut inputs = Vec::new();
        let mut outputs = Vec::new();
        for &i in indices {
            inputs.extend_from_slice(&rows[i].pressures[..chambers]);
            outputs.push(rows[i].cables[cable]);
        }
        (inputs, outputs)
    }

    /// All measured rows of load index `t` ([`Problem::loads`] order), encoded.
    pub fn task_rows(&self, direction: Direction, t: usize) -> (Vec<f64>, Vec<f64>) {
        let all: Vec<usize> = (0..self.rows_per_task()).collect();
        self.encode_rows(&self.rows[t], direction, &all)
    }

    /// The noise-free rows of load index `t` ([`Problem::loads`] order), encoded.
    pub fn true_rows(&self, direction: Direction, t: usize) -> (Vec<f64>, Vec<f64>) {
        let all: Vec<usize> = (0..self.rows_per_task()).collect();
        self.encode_rows(&self.truth[t], direction, &all)
    }

    /// Loads, g: the previously seen ones in order, then the new task.
    pub fn loads(&self) -> &[u32] {
        &self.loads
    }

    /// Index of the new task in [`Problem::loads`].
    pub fn new_index(&self) -> usize {
        self.loads.len() - 1
    }

    fn encode_rows(
        &self,
        rows: &[Row],
        direction: Direction,
        indices: &[usize],
    ) -> (Vec<f64>, Vec<f64>) {
        let mut inputs = Vec::new();
        let mut outputs = Vec::new();
        for &i in indices {
            let (x, y) = self.encode(&rows[i], direction);
            inputs.extend(x);
            outputs.push(y);
        }
        (inputs, outputs)
    }
}
