//! The `small` and `big` data sets of the thesis (§3 "Dataset") and a `trajectory` set without a
//! shared grid, one task per load.

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use super::SimError;
use super::params::{MAX_PRESSURE_BAR, SimParams};
use super::trunk::{Cables, Pressures, Trunk};
use crate::UnknownName;

/// The thesis's loads, g.
pub const DEFAULT_LOADS: [u32; 6] = [0, 78, 200, 300, 430, 600];
/// The heaviest load the gripper holds, g.
pub const MAX_LOAD_G: u32 = 600;

/// Which pressures are swept.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    /// Chamber 1 from 0 to 1.5 bar in steps of 0.03 (51 rows per load), chambers 2–3 at 1.5, 4–6 at 0.
    Small,
    /// Chambers 1–3 each from 0 to 1.5 bar in steps of 0.3 (216 rows per load), 4–6 at 0.
    Big,
    /// Chambers 1–3 along a seeded smooth random path within [0, 1.5] bar, as a recording of the
    /// robot driven freely (216 rows per load, each load its own path), 4–6 at 0.
    Trajectory,
}

impl Preset {
    /// Every preset, in the order the command line lists them.
    pub const ALL: [Preset; 3] = [Preset::Small, Preset::Big, Preset::Trajectory];

    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Small => "small",
            Preset::Big => "big",
            Preset::Trajectory => "trajectory",
        }
    }

    /// What it sweeps, in one line (the command line's help for the name).
    pub fn about(self) -> &'static str {
        match self {
            Preset::Small => {
                "Chamber 1 from 0 to 1.5 bar in steps of 0.03 (51 rows per load), chambers 2–3 at 1.5, 4–6 at 0"
            }
            Preset::Big => {
                "Chambers 1–3 each from 0 to 1.5 bar in steps of 0.3 (216 rows per load), 4–6 at 0"
            }
            Preset::Trajectory => {
                "Chambers 1–3 along a seeded smooth random path within 0..1.5 bar, each load its own (216 rows per load), 4–6 at 0"
            }
        }
    }

    /// How many chambers it moves: 1 (`small`, input p1) or 3 (inputs p1..p3).
    pub fn chambers(self) -> usize {
        match self {
            Preset::Small => 1,
            Preset::Big | Preset::Trajectory => 3,
        }
    }

    /// The pressure trajectory of the task of `load_g` with `seed`, in the order the robot is driven
    /// through it (the sweeps: chamber 1 fastest), which is what the play operator sees. Only
    /// `trajectory` depends on the seed and the load.
    pub fn trajectory(self, seed: u64, load_g: u32) -> Vec<Pressures> {
        match self {
            // i·3/100 rather than i·0.03 so the grid values are the doubles nearest 0.03·i.
            Preset::Small => (0..=50)
                .map(|i| [f64::from(i * 3) / 100.0, 1.5, 1.5, 0.0, 0.0, 0.0])
                .collect(),
            Preset::Big => {
                let level = |i: u32| f64::from(i * 3) / 10.0;
                let mut out = Vec::with_capacity(216);
                for k in 0..=5 {
                    for j in 0..=5 {
                        for i in 0..=5 {
                            out.push([level(i), level(j), level(k), 0.0, 0.0, 0.0]);
                        }
                    }
                }
                out
            }
            Preset::Trajectory => {
                // Its own stream, apart from the task's noise stream.
                let mut rng = StdRng::seed_from_u64(task_seed(seed, load_g) ^ 0x7a1e_c702);
                random_path(&mut rng, self.rows_per_task())
            }
        }
    }

    /// Rows per task.
    pub fn rows_per_task(self) -> usize {
        match self {
            Preset::Small => 51,
            Preset::Big | Preset::Trajectory => 216,
        }
    }
}

impl std::fmt::Display for Preset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Preset {
    type Err = UnknownName;

    /// The preset of that [`Preset::name`].
    fn from_str(name: &str) -> Result<Self, Self::Err> {
        crate::by_name("preset", &Preset::ALL, Preset::name, name)
    }
}

/// One measured row.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Task name, e.g. `430g`.
    pub task: String,
    /// Pressures `p1..p6`, bar.
    pub pressures: Pressures,
    /// Cable lengths `c1..c6`, m.
    pub cables: Cables,
}

/// The task name of a load: `430g`.
pub fn task_name(load_g: u32) -> String {
    format!("{load_g}g")
}

/// The data set of `preset` for `loads` with the default parameters.
pub fn dataset(preset: Preset, seed: u64, loads: &[u32]) -> Result<Vec<Row>, SimError> {
    dataset_with(&SimParams::default(), preset, seed, loads)
}

/// The data set of `preset` for `loads` (each at most [`MAX_LOAD_G`], no repeats), tasks in the
/// given order. Each task's noise comes from its own stream, seeded by `seed` and the load, so a
/// task's numbers do not depend on which other loads are asked for.
pub fn dataset_with(
    params: &SimParams,
    preset: Preset,
    seed: u64,
    loads: &[u32],
) -> Result<Vec<Row>, SimError> {
    if loads.is_empty() {
        return Err(SimError::NoLoads);
    }
    for (k, &load) in loads.iter().enumerate() {
        if load > MAX_LOAD_G {
            return Err(SimError::LoadOutOfRange { load_g: load });
        }
        if loads[..k].contains(&load) {
            return Err(SimError::DuplicateLoad { load_g: load });
        }
    }
    let trunk = Trunk::new(params.clone())?;
    let mut rows = Vec::with_capacity(loads.len() * preset.rows_per_task());
    for &load in loads {
        let trajectory = preset.trajectory(seed, load);
        let mut rng = StdRng::seed_from_u64(task_seed(seed, load));
        let cables = trunk.measure_trajectory(&trajectory, f64::from(load) / 1000.0, &mut rng)?;
        let task = task_name(load);
        rows.extend(trajectory.iter().zip(cables).map(|(p, c)| Row {
            task: task.clone(),
            pressures: *p,
            cables: c,
        }));
    }
    Ok(rows)
}

/// Components of each chamber's path.
const PATH_COMPONENTS: usize = 3;
/// The fastest component's cycles over the whole path: with amplitudes summing to 0.75 bar, a
/// step between rows is at most `0.75 · 2π · 4 / 216` ≈ 0.09 bar.
const PATH_MAX_CYCLES: f64 = 4.0;

/// `n` pressures of chambers 1–3, each `0.75 + Σ_k a_k sin(2π f_k t/n + φ_k)` bar with random
/// amplitudes `a_k` summing to 0.75, frequencies `f_k` in [0.5, 4] cycles over the path and
/// phases `φ_k`: smooth, within [0, 1.5] bar, and a path of its own for every draw.
fn random_path(rng: &mut StdRng, n: usize) -> Vec<Pressures> {
    let chambers: [Vec<(f64, f64, f64)>; 3] = [0, 1, 2].map(|_| {
        let weights: Vec<f64> = (0..PATH_COMPONENTS)
            .map(|_| rng.random_range(0.2..1.0))
            .collect();
        let total: f64 = weights.iter().sum();
        weights
            .into_iter()
            .map(|w| {
                let cycles = rng.random_range(0.5..=PATH_MAX_CYCLES);
                let phase = rng.random_range(0.0..std::f64::consts::TAU);
                (0.75 * w / total, cycles, phase)
            })
            .collect()
    });
    (0..n)
        .map(|t| {
            let at = |parts: &Vec<(f64, f64, f64)>| {
                let wave: f64 = parts
                    .iter()
                    .map(|&(a, f, phi)| {
                        a * (std::f64::consts::TAU * f * t as f64 / n as f64 + phi).sin()
                    })
                    .sum();
                (0.75 + wave).clamp(0.0, MAX_PRESSURE_BAR)
            };
            [
                at(&chambers[0]),
                at(&chambers[1]),
                at(&chambers[2]),
                0.0,
                0.0,
                0.0,
            ]
        })
        .collect()
}

/// SplitMix64 of `seed` and the load: a well-spread, reproducible seed per task.
fn task_seed(seed: u64, load_g: u32) -> u64 {
    let mut z = seed ^ (u64::from(load_g) << 32 | 0x5eed);
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}
