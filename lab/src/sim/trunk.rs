//! The static equilibrium of the loaded trunk (pressures, load → bellows and cable lengths), the
//! play operator for hysteresis, and noisy measurement along a pressure trajectory.

use rand::Rng;
use rand_distr::{Distribution, Normal};

use super::SimError;
use super::kinematics::{
    Arc, BELLOWS_ANGLES, Mat3, Vec3, add, cross, mat_mul, mat_t_vec, mat_vec, rot_y, sub,
};
use super::params::{GRAVITY, MAX_PRESSURE_BAR, SimParams};

/// Six chamber pressures `p1..p6`, bar (1–3 proximal section, 4–6 distal).
pub type Pressures = [f64; 6];
/// Six cable lengths `c1..c6`, m.
pub type Cables = [f64; 6];

/// The solved pose of the trunk.
#[derive(Debug, Clone, PartialEq)]
pub struct Equilibrium {
    /// Bellows lengths `l_{s,i}`, m, per section.
    pub bellows: [[f64; 3]; 2],
    /// Cable lengths `c1..c6`, m.
    pub cables: Cables,
    /// Tip position in the world frame (z up, base at the origin), m.
    pub tip: Vec3,
    /// Fixed-point iterations used.
    pub iterations: usize,
}

/// A validated trunk model.
#[derive(Debug, Clone)]
pub struct Trunk {
    params: SimParams,
}

impl Trunk {
    /// Checks the parameters.
    pub fn new(params: SimParams) -> Result<Self, SimError> {
        params.validate()?;
        Ok(Self { params })
    }

    /// Its parameters.
    pub fn params(&self) -> &SimParams {
        &self.params
    }

    /// Free bellows length `l_free(p) = l0 + Δl (1 − exp(−p / p_c))`, m.
    pub fn free_length(&self, section: usize, pressure: f64) -> f64 {
        let s = &self.params.sections[section];
        s.rest_length_m + s.extension_m * (1.0 - (-pressure / s.saturation_pressure_bar).exp())
    }

    /// Axial stiffness `k(p) = k0 + k1 p`, N/m.
    pub fn stiffness(&self, section: usize, pressure: f64) -> f64 {
        let s = &self.params.sections[section];
        s.stiffness_n_per_m + s.stiffness_per_bar * pressure
    }

    /// Solves the pose under gravity at fixed chamber pressures and a load of `load_kg`, by the
    /// relaxed fixed-point iteration `l ← l + ω (L(pose(l)) − l)` of the module doc.
    pub fn equilibrium(
        &self,
        pressures: &Pressures,
        load_kg: f64,
    ) -> Result<Equilibrium, SimError> {
        for (chamber, &p) in pressures.iter().enumerate() {
            if !(p.is_finite() && (0.0..=MAX_PRESSURE_BAR + 1e-9).contains(&p)) {
                return Err(SimError::PressureOutOfRange {
                    chamber: chamber + 1,
                    value: p,
                });
            }
        }
        if !(load_kg.is_finite() && load_kg >= 0.0) {
            return Err(SimError::InvalidParameter {
                field: "load".into(),
                message: "must be a non-negative mass".into(),
            });
        }
        let mut bellows =
            [0, 1].map(|s| [0, 1, 2].map(|i| self.free_length(s, pressures[3 * s + i])));
        let (lo, hi) = self.params.length_limits_m;
        for iteration in 1..=self.params.max_iterations {
            let pose = self.pose(&bellows);
            let mut largest_step: f64 = 0.0;
            for (s, section) in bellows.iter_mut().enumerate() {
                let forces = self.bellows_forces(&pose, s, load_kg);
                for (i, length) in section.iter_mut().enumerate() {
                    let p = pressures[3 * s + i];
                    let free = self.free_length(s, p);
                    let target = free + deflection(forces[i], self.stiffness(s, p), free, lo, hi);
                    let step = target - *length;
                    largest_step = largest_step.max(step.abs());
                    *length += self.params.relaxation * step;
                }
            }
            if largest_step <= self.params.tolerance_m {
                let pose = self.pose(&bellows);
                return Ok(Equilibrium {
                    bellows,
                    cables: self.cables(&bellows),
                    tip: pose.tip,
                    iterations: iteration,
                });
            }
        }
        Err(SimError::NotConverged {
            iterations: self.params.max_iterations,
        })
    }

    /// Cable lengths from bellows lengths: cable `i` (1–3) runs along bellows `i` of the proximal
    /// section, `c_i = l_{1,i}`; cable `3 + i` runs from the base to the tip at the distal radius
    /// `b2` above bellows `i`, `c_{3+i} = l̂_1 + (b2/b1)(l_{1,i} − l̂_1) + l_{2,i}` (the length of a
    /// constant-curvature arc at radius `r` is linear in `r`).
    pub fn cables(&self, bellows: &[[f64; 3]; 2]) -> Cables {
        let [b1, b2] = [0, 1].map(|s| self.params.sections[s].radius_m);
        let mean1 = bellows[0].iter().sum::<f64>() / 3.0;
        let mut cables = [0.0; 6];
        for i in 0..3 {
            cables[i] = bellows[0][i];
            cables[3 + i] = mean1 + b2 / b1 * (bellows[0][i] - mean1) + bellows[1][i];
        }
        cables
    }

    /// Frames and mass points of the pose given by `bellows`.
    fn pose(&self, bellows: &[[f64; 3]; 2]) -> Pose {
        let base_rotation = rot_y(-self.params.base_pitch_rad);
        let arcs = [0, 1].map(|s| Arc::from_lengths(bellows[s], self.params.sections[s].radius_m));
        let mut origins = [[0.0; 3]; 2];
        let mut rotations = [base_rotation; 2];
        let mut midpoints = [[0.0; 3]; 2];
        let mut origin = [0.0; 3];
        let mut rotation = base_rotation;
        for (s, arc) in arcs.iter().enumerate() {
            origins[s] = origin;
            rotations[s] = rotation;
            midpoints[s] = add(&origin, &mat_vec(&rotation, &arc.point(0.5)));
            origin = add(&origin, &mat_vec(&rotation, &arc.point(1.0)));
            rotation = mat_mul(&rotation, &arc.rotation());
        }
        Pose {
            origins,
            rotations,
            midpoints,
            tip: origin,
        }
    }

    /// Axial forces (tension > 0), N, in the three bellows of section `s` that balance the weight of
    /// everything distal to its base: `f_i = F_a/3 + 2/(3b) (M_x sin ψ_i − M_y cos ψ_i)`, with the
    /// moment `M` about the base point and the axial force `F_a` in the section's base frame.
    fn bellows_forces(&self, pose: &Pose, s: usize, load_kg: f64) -> [f64; 3] {
        let p = &self.params;
        let mut masses: Vec<(f64, Vec3)> = vec![(p.gripper_mass_kg + load_kg, pose.tip)];
        for distal in s..2 {
            masses.push((p.sections[distal].mass_kg, pose.midpoints[distal]));
        }
        let origin = pose.origins[s];
        let mut moment = [0.0; 3];
        let mut force = [0.0; 3];
        for (mass, at) in masses {
            let weight = [0.0, 0.0, -mass * GRAVITY];
            moment = add(&moment, &cross(&sub(&at, &origin), &weight));
            force = add(&force, &weight);
        }
        let rotation: &Mat3 = &pose.rotations[s];
        let [mx, my, _] = mat_t_vec(rotation, &moment);
        let axial = mat_t_vec(rotation, &force)[2];
        let b = p.sections[s].radius_m;
        BELLOWS_ANGLES.map(|psi| axial / 3.0 + 2.0 / (3.0 * b) * (mx * psi.sin() - my * psi.cos()))
    }

    /// Measures the cables along a pressure trajectory: the commanded pressures pass the play
    /// operator (if `play_width_bar > 0`), the pose is solved, and Gaussian noise of
    /// `σ = σ0 + γ·m` is added to every cable. Deterministic given the state of `rng`.
    pub fn measure_trajectory<R: Rng + ?Sized>(
        &self,
        trajectory: &[Pressures],
        load_kg: f64,
        rng: &mut R,
    ) -> Result<Vec<Cables>, SimError> {
        let sd = self.params.noise_sd_m + self.params.noise_sd_per_kg * load_kg;
        let noise = Normal::new(0.0, sd).map_err(|_| SimError::InvalidParameter {
            field: "noise_sd_m".into(),
            message: "must give a finite, non-negative standard deviation".into(),
        })?;
        let mut play = Play::new(self.params.play_width_bar);
        trajectory
            .iter()
            .map(|commanded| {
                let effective = play.apply(commanded);
                let mut cables = self.equilibrium(&effective, load_kg)?.cables;
                if sd > 0.0 {
                    for c in &mut cables {
                        *c += noise.sample(rng);
                    }
                }
                Ok(cables)
            })
            .collect()
    }
}

/// Axial deflection, m, of a bellows of stiffness `k` and free length `l_free` under the force `f`
/// (tension > 0): `f/k` for small forces, saturating smoothly at the mechanical stops,
/// `δ = d (1 − exp(−f / (k d)))` with `d = l_max − l_free` in tension and `d = −(l_free − l_min)`
/// in compression. Continuous with a continuous slope `1/k` at `f = 0`; the length never
/// reaches a stop.
pub fn deflection(f: f64, k: f64, l_free: f64, l_min: f64, l_max: f64) -> f64 {
    let travel = if f >= 0.0 {
        l_max - l_free
    } else {
        -(l_free - l_min)
    };
    travel * (1.0 - (-f / (k * travel)).exp())
}

/// The play (backlash) operator per chamber: the effective pressure follows the commanded one only
/// once it is more than `w/2` away, `y_t = clamp(y_{t−1}, x_t − w/2, x_t + w/2)`, `y_0 = x_0`
/// (Visintin, *Differential Models of Hysteresis*, 1994, §III.2), then clipped to `[0, 1.5]` bar.
/// An up-sweep lags by `w/2` and a down-sweep leads by `w/2`: the loops are `w` apart.
#[derive(Debug, Clone)]
pub struct Play {
    half_width: f64,
    state: Option<Pressures>,
}

impl Play {
    /// A play operator of width `width` bar, not yet started.
    pub fn new(width: f64) -> Self {
        Self {
            half_width: width / 2.0,
            state: None,
        }
    }

    /// The effective pressures after commanding `x`.
    pub fn apply(&mut self, x: &Pressures) -> Pressures {
        let y = match self.state {
            None => *x,
            Some(prev) => [0, 1, 2, 3, 4, 5]
                .map(|i| prev[i].clamp(x[i] - self.half_width, x[i] + self.half_width)),
        };
        self.state = Some(y);
        y.map(|v| v.clamp(0.0, MAX_PRESSURE_BAR))
    }
}

struct Pose {
    origins: [Vec3; 2],
    rotations: [Mat3; 2],
    midpoints: [Vec3; 2],
    tip: Vec3,
}
