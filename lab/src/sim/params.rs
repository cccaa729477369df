//! The simulator's physical parameters: every number the model uses, named, with its unit.
//! The formulas they enter are in the [`crate::sim`] module doc.

use super::SimError;

/// Standard gravity `g`, m/s².
pub const GRAVITY: f64 = 9.81;

/// Largest chamber pressure the valves deliver, bar.
pub const MAX_PRESSURE_BAR: f64 = 1.5;

/// Parameters of one section (three bellows at 0°, 120°, 240° around the backbone).
#[derive(Debug, Clone, PartialEq)]
pub struct SectionParams {
    /// `b`: radius of the bellows' axes from the backbone, m.
    pub radius_m: f64,
    /// `l0`: bellows length at zero pressure and no external force, m.
    pub rest_length_m: f64,
    /// `Δl`: extra free length at saturation, m (`l_free(∞) = l0 + Δl`).
    pub extension_m: f64,
    /// `p_c`: pressure scale of the saturation, bar.
    pub saturation_pressure_bar: f64,
    /// `k0`: axial stiffness of one bellows at zero pressure, N/m.
    pub stiffness_n_per_m: f64,
    /// `k1`: stiffness added per bar of chamber pressure, N/(m·bar).
    pub stiffness_per_bar: f64,
    /// `m_s`: mass of the section (bellows, plates, valves), kg, lumped at the midpoint of its arc.
    pub mass_kg: f64,
}

/// All parameters of the simulated trunk. `Default` is the compact Bionic Handling Assistant as
/// described in the module doc; every field may be changed and is checked by [`SimParams::validate`].
#[derive(Debug, Clone, PartialEq)]
pub struct SimParams {
    /// The proximal (index 0, chambers 1–3, cables 1–3) and distal (index 1, chambers 4–6) sections.
    pub sections: [SectionParams; 2],
    /// `α`: angle between the trunk's base axis and the upward vertical, rad (π/2 = horizontal).
    /// Bellows 1 of each section lies on the upper side of the base plane.
    pub base_pitch_rad: f64,
    /// `m_g`: mass of the gripper at the tip, kg (the load hangs from it).
    pub gripper_mass_kg: f64,
    /// `[l_min, l_max]`: mechanical stops of every bellows, m; `l_min < l0` and `l0 + Δl < l_max`.
    pub length_limits_m: (f64, f64),
    /// `σ0`: standard deviation of the Gaussian noise on every cable reading, m.
    pub noise_sd_m: f64,
    /// `γ`: growth of that standard deviation with the load, m/kg (`σ = σ0 + γ·m`).
    pub noise_sd_per_kg: f64,
    /// `w`: width of the play operator on every chamber pressure, bar (0 = no hysteresis).
    pub play_width_bar: f64,
    /// `ω`: relaxation factor of the fixed-point iteration, in (0, 1].
    pub relaxation: f64,
    /// Stop the fixed-point iteration when no bellows length moves by more than this, m.
    pub tolerance_m: f64,
    /// Give up (an error) after this many fixed-point iterations.
    pub max_iterations: usize,
}

impl Default for SimParams {
    fn default() -> Self {
        let section = |radius_m: f64, mass_kg: f64, stiffness_n_per_m: f64| SectionParams {
            radius_m,
            rest_length_m: 0.11,
            extension_m: 0.12,
            saturation_pressure_bar: 0.6,
            stiffness_n_per_m,
            stiffness_per_bar: 800.0,
            mass_kg,
        };
        Self {
            sections: [section(0.100, 0.25, 700.0), section(0.093, 0.15, 300.0)],
            base_pitch_rad: 60f64.to_radians(),
            gripper_mass_kg: 0.10,
            length_limits_m: (0.10, 0.30),
            noise_sd_m: 0.0005,
            noise_sd_per_kg: 0.0,
            play_width_bar: 0.0,
            relaxation: 0.6,
            tolerance_m: 1e-11,
            max_iterations: 500,
        }
    }
}

impl SimParams {
    /// The same parameters without measurement noise (for properties of the noise-free map).
    pub fn noise_free(mut self) -> Self {
        self.noise_sd_m = 0.0;
        self.noise_sd_per_kg = 0.0;
        self
    }

    /// Range checks: positive lengths, stiffnesses and pressure scales, a sensible length window,
    /// non-negative masses, noise and play, relaxation in (0, 1].
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |field: &str, message: &str| {
            Err(SimError::InvalidParameter {
                field: field.into(),
                message: message.into(),
            })
        };
        for (s, section) in self.sections.iter().enumerate() {
            let positive = [
                ("radius_m", section.radius_m),
                ("rest_length_m", section.rest_length_m),
                ("extension_m", section.extension_m),
                ("saturation_pressure_bar", section.saturation_pressure_bar),
                ("stiffness_n_per_m", section.stiffness_n_per_m),
            ];
            for (name, value) in positive {
                if !(value.is_finite() && value > 0.0) {
                    return bad(&format!("sections[{s}].{name}"), "must be positive");
                }
            }
            for (name, value) in [
                ("stiffness_per_bar", section.stiffness_per_bar),
                ("mass_kg", section.mass_kg),
            ] {
                if !(value.is_finite() && value >= 0.0) {
                    return bad(&format!("sections[{s}].{name}"), "must be non-negative");
                }
            }
        }
        let (lo, hi) = self.length_limits_m;
        for (s, section) in self.sections.iter().enumerate() {
            let free_range = (
                section.rest_length_m,
                section.rest_length_m + section.extension_m,
            );
            if !(lo.is_finite() && hi.is_finite() && lo < free_range.0 && free_range.1 < hi) {
                return bad(
                    "length_limits_m",
                    &format!(
                        "must enclose the free lengths of section {s}: min < l0, l0 + Δl < max"
                    ),
                );
            }
        }
        for (name, value) in [
            ("gripper_mass_kg", self.gripper_mass_kg),
            ("noise_sd_m", self.noise_sd_m),
            ("noise_sd_per_kg", self.noise_sd_per_kg),
            ("play_width_bar", self.play_width_bar),
            ("tolerance_m", self.tolerance_m),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return bad(name, "must be non-negative");
            }
        }
        if !self.base_pitch_rad.is_finite() {
            return bad("base_pitch_rad", "must be finite");
        }
        if !(self.relaxation > 0.0 && self.relaxation <= 1.0) {
            return bad("relaxation", "must lie in (0, 1]");
        }
        if self.max_iterations == 0 {
            return bad("max_iterations", "must be at least 1");
        }
        Ok(())
    }
}
