//! A seeded simulator of the compliant pneumatic trunk (the compact Bionic Handling Assistant):
//! two constant-curvature sections of three bellows each, six chamber pressures in, six cable
//! lengths out, one task per gripped load.
//!
//! # The model
//!
//! Units: m, bar, kg, N. World frame: z up, the trunk's base at the origin. Every symbol below is a
//! field of [`SimParams`] (defaults in brackets; none of the pressure → length numbers are published,
//! so they are assumptions chosen to give lengths in the robot's range).
//!
//! 1. **Free bellows extension** saturates with pressure:
//!    `l_free(p) = l0 + Δl · (1 − exp(−p / p_c))`
//!    (`l0` = `rest_length_m` [0.11 m], `Δl` = `extension_m` [0.12 m], `p_c` =
//!    `saturation_pressure_bar` [0.6 bar]). Pressures `p ∈ [0, 1.5]` bar.
//! 2. **Stiffness grows with pressure**: `k(p) = k0 + k1 · p` N/m per bellows (`k0` =
//!    `stiffness_n_per_m` [700 proximal, 300 distal], `k1` = `stiffness_per_bar` [800 N/(m·bar)]).
//! 3. **Constant-curvature kinematics** (Webster & Jones, IJRR 2010) of a section with bellows
//!    lengths `l1, l2, l3` at angles `ψ_i` = 0°, 120°, 240° and radius `b` (`radius_m` [0.100,
//!    0.093 m]): `g = sqrt(l1² + l2² + l3² − l1l2 − l1l3 − l2l3)`, bending angle `θ = 2g / (3b)`,
//!    bending direction `φ = atan2(√3 (l3 − l2), l2 + l3 − 2 l1)`, mean length `l̂ = (l1+l2+l3)/3`;
//!    the point at arc fraction `s` is `(r(1−cos sθ) cos φ, r(1−cos sθ) sin φ, r sin sθ)`, `r = l̂/θ`,
//!    and the tip frame is `Rz(φ) Ry(θ) Rz(−φ)`. The base frame is `Ry(−α)` (`α` =
//!    `base_pitch_rad` [60°] from the upward vertical), so bellows 1 is on the upper side; the
//!    distal section starts at the proximal tip frame, bellows aligned.
//! 4. **Gravity sag.** The load `m` and the gripper `m_g` (`gripper_mass_kg` [0.1 kg]) hang at the
//!    tip; each section's mass `m_s` (`mass_kg` [0.25, 0.15 kg]) sits at its arc midpoint. For
//!    section `s`, the weights distal to its base give a moment `M = Σ (r_k − o_s) × (0, 0, −m_k g)`
//!    about the base point `o_s` and a force `F`; in the section's base frame the three bellows
//!    carry the statically determinate axial forces
//!    `f_i = F_z / 3 + 2/(3b) · (M_x sin ψ_i − M_y cos ψ_i)` (tension > 0; `Σf_i = F_z`,
//!    `Σ f_i y_i = M_x`, `−Σ f_i x_i = M_y`), so the upper bellows stretch, the lower ones shorten,
//!    and the section sags axially. Taking the moment at the base (its largest value along the
//!    section) is a simplification.
//! 5. **Equilibrium** lengths `L_i(pose) = l_free(p_i) + δ(f_i(pose))`, where the deflection is
//!    `f/k(p_i)` for small forces and saturates smoothly at the mechanical stops
//!    (`length_limits_m` [0.10, 0.30 m]): `δ = d (1 − exp(−f / (k d)))`, `d = l_max − l_free` in
//!    tension, `d = −(l_free − l_min)` in compression (a bellows stiffens as its folds close). The
//!    lengths are found by the relaxed fixed-point iteration
//!    `l ← l + ω (L(pose(l)) − l)` from the free lengths (`relaxation` ω [0.6], stop when no length
//!    moves more than `tolerance_m` [1e-11 m], at most `max_iterations` [500], else an error).
//! 6. **Cables**: `c_i = l_{1,i}` for i = 1..3 (string potentiometers along the proximal bellows);
//!    cables 4–6 run from the base to the tip above bellows `i` at the distal radius `b2`,
//!    `c_{3+i} = l̂_1 + (b2/b1)(l_{1,i} − l̂_1) + l_{2,i}`. So `c4` sees chamber 1 directly and the
//!    load through both sections' bending.
//! 7. **Noise**: each reading gets independent Gaussian noise of SD `σ = σ0 + γ·m` (`noise_sd_m`
//!    σ0 [0.5 mm], `noise_sd_per_kg` γ [0]).
//! 8. **Hysteresis** (optional, `play_width_bar` w [0 = off]; 0.04 bar is a plausible value): the
//!    commanded pressures pass a play operator along the trajectory (see [`Play`]), so an up-sweep
//!    and a down-sweep differ by `w` in effective pressure.
//!
//! # The presets
//!
//! [`Preset`] says which pressures the robot is driven through, per load: `small` sweeps chamber 1
//! from 0 to 1.5 bar in steps of 0.03 (51 rows) with chambers 2–3 at 1.5; `big` sweeps chambers
//! 1–3 over the grid {0, 0.3, …, 1.5}³ (216 rows) — the thesis's two data sets, on which every
//! load shares the same input vectors. `trajectory` has no shared grid: as a recording of the
//! robot driven freely, chambers 1–3 follow a smooth random path, each chamber
//! `0.75 + Σ_k a_k sin(2π f_k t/216 + φ_k)` bar with three components of random amplitude
//! (`Σ a_k = 0.75`), frequency (0.5–4 cycles over the path) and phase, drawn from the seed and the
//! load (216 rows, steps of at most ≈ 0.09 bar). Each load has its own path, so no two loads share
//! an input vector. Chambers 4–6 stay at 0 in every preset.
//!
//! A heavier load bends both sections further down, which stretches cable 4 (on top) by an amount
//! that grows as chamber 1 straightens the proximal section and lengthens the lever arm: the curves
//! of the loads are shifted and bent versions of each other, ordered by load.
//!
//! Determinism: [`dataset`] draws each task's noise from its own `StdRng` seeded from the seed and
//! the load, so equal seeds give bit-identical data.

pub mod csv;
pub mod dataset;
pub mod kinematics;
pub mod params;
mod simulate;
pub mod trunk;

#[cfg(test)]
mod tests;

pub use dataset::{DEFAULT_LOADS, MAX_LOAD_G, Preset, Row, dataset, dataset_with, task_name};
pub use params::{SectionParams, SimParams};
pub use simulate::{Settings, write_csv};
pub use trunk::{Cables, Equilibrium, Play, Pressures, Trunk};

/// What can go wrong in the simulator.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A parameter is out of its range.
    #[error("invalid simulator parameter {field}: {message}")]
    InvalidParameter {
        /// The field.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A chamber pressure is outside `[0, 1.5]` bar.
    #[error("pressure of chamber {chamber} is {value} bar, outside [0, 1.5]")]
    PressureOutOfRange {
        /// Chamber number, 1-based.
        chamber: usize,
        /// The pressure given.
        value: f64,
    },
    /// The fixed-point iteration did not settle.
    #[error("the pose did not converge within {iterations} iterations")]
    NotConverged {
        /// Iterations tried.
        iterations: usize,
    },
    /// A load heavier than the gripper holds.
    #[error("load {load_g} g is outside 0..={max} g", max = MAX_LOAD_G)]
    LoadOutOfRange {
        /// The load, g.
        load_g: u32,
    },
    /// The same load twice.
    #[error("load {load_g} g is listed twice")]
    DuplicateLoad {
        /// The load, g.
        load_g: u32,
    },
    /// No loads given.
    #[error("at least one load is needed")]
    NoLoads,
    /// Reading or writing CSV failed.
    #[error("CSV: {0}")]
    Csv(#[from] ::csv::Error),
    /// A CSV file is not a simulator table.
    #[error("CSV line {line}: {message}")]
    BadCsv {
        /// 1-based line.
        line: u64,
        /// What is wrong.
        message: String,
    },
}
