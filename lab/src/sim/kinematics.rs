//! Constant-curvature kinematics of one three-bellows section (Webster & Jones, IJRR 2010, §3).

/// A point or direction in 3-D, m.
pub type Vec3 = [f64; 3];
/// A rotation matrix, row-major: `R[i][j]`.
pub type Mat3 = [[f64; 3]; 3];

/// The bellows' angular positions `ψ_i` around the backbone, rad: 0°, 120°, 240°.
pub const BELLOWS_ANGLES: [f64; 3] = [
    0.0,
    2.0 * std::f64::consts::PI / 3.0,
    4.0 * std::f64::consts::PI / 3.0,
];

/// The arc shape of one section, from its three bellows lengths.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arc {
    /// Mean arc length `l̂ = (l1 + l2 + l3)/3`, m.
    pub length: f64,
    /// Bending angle `θ = 2g / (3b)`, rad, with `g = sqrt(l1² + l2² + l3² − l1l2 − l1l3 − l2l3)`.
    pub theta: f64,
    /// Direction the section bends towards in its base plane, `φ`, rad.
    pub phi: f64,
}

impl Arc {
    /// The arc of bellows lengths `l` at radius `radius` (Webster & Jones eq. 7–9). The bellows on
    /// the inside of the bend are the shortest: `l_i = l̂ − bθ cos(ψ_i − φ)`.
    pub fn from_lengths(l: [f64; 3], radius: f64) -> Self {
        let [l1, l2, l3] = l;
        // g² = l1² + l2² + l3² − l1l2 − l1l3 − l2l3, written without cancellation so that equal
        // lengths give exactly θ = 0.
        let g = (((l1 - l2).powi(2) + (l2 - l3).powi(2) + (l1 - l3).powi(2)) / 2.0).sqrt();
        Self {
            length: (l1 + l2 + l3) / 3.0,
            theta: 2.0 * g / (3.0 * radius),
            phi: (3f64.sqrt() * (l3 - l2)).atan2(l2 + l3 - 2.0 * l1),
        }
    }

    /// Position of the point at arc fraction `s ∈ [0, 1]` in the section's base frame:
    /// `(r(1 − cos sθ) cos φ, r(1 − cos sθ) sin φ, r sin sθ)` with `r = l̂/θ`, continuous at θ → 0.
    pub fn point(&self, s: f64) -> Vec3 {
        let angle = s * self.theta;
        let arc = s * self.length;
        // (1 − cos x)/x and sin x / x, by series near 0 so a straight section is exact.
        let (versine_over, sine_over) = if angle.abs() < 1e-4 {
            let x2 = angle * angle;
            (angle / 2.0 * (1.0 - x2 / 12.0), 1.0 - x2 / 6.0)
        } else {
            ((1.0 - angle.cos()) / angle, angle.sin() / angle)
        };
        let radial = arc * versine_over;
        [
            radial * self.phi.cos(),
            radial * self.phi.sin(),
            arc * sine_over,
        ]
    }

    /// Orientation of the section's tip frame in its base frame: `Rz(φ) Ry(θ) Rz(−φ)`, so the tip
    /// frame is not twisted and bellows `i` of the next section sits above bellows `i` of this one.
    pub fn rotation(&self) -> Mat3 {
        mat_mul(
            &mat_mul(&rot_z(self.phi), &rot_y(self.theta)),
            &rot_z(-self.phi),
        )
    }
}

/// Rotation about z by `a` rad.
pub fn rot_z(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

/// Rotation about y by `a` rad.
pub fn rot_y(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}

/// `A B`.
pub fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, cell) in row.iter_mut().enumerate() {
            *cell = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    out
}

/// `A v`.
pub fn mat_vec(a: &Mat3, v: &Vec3) -> Vec3 {
    [0, 1, 2].map(|i| (0..3).map(|k| a[i][k] * v[k]).sum())
}

/// `Aᵀ v` (the inverse rotation).
pub fn mat_t_vec(a: &Mat3, v: &Vec3) -> Vec3 {
    [0, 1, 2].map(|i| (0..3).map(|k| a[k][i] * v[k]).sum())
}

/// `a + b`.
pub fn add(a: &Vec3, b: &Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// `a − b`.
pub fn sub(a: &Vec3, b: &Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `a × b`.
pub fn cross(a: &Vec3, b: &Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arc_reproduces_the_bellows_lengths_it_came_from() {
        // l_i = l̂ − bθ cos(ψ_i − φ) must hold for the recovered (l̂, θ, φ).
        let b = 0.1;
        let l = [0.13, 0.21, 0.18];
        let arc = Arc::from_lengths(l, b);
        for (i, psi) in BELLOWS_ANGLES.iter().enumerate() {
            let back = arc.length - b * arc.theta * (psi - arc.phi).cos();
            assert!((back - l[i]).abs() < 1e-12, "{back} vs {}", l[i]);
        }
    }

    #[test]
    fn tip_lies_on_a_circle_of_radius_length_over_theta() {
        let arc = Arc::from_lengths([0.12, 0.2, 0.2], 0.1);
        let r = arc.length / arc.theta;
        let tip = arc.point(1.0);
        // The circle's centre is at r along the bend direction in the base plane.
        let centre = [r * arc.phi.cos(), r * arc.phi.sin(), 0.0];
        let d = sub(&tip, &centre);
        let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        assert!((dist - r).abs() < 1e-12);
        // And the tip frame's axis is the circle's tangent there: perpendicular to (tip − centre).
        let axis = mat_vec(&arc.rotation(), &[0.0, 0.0, 1.0]);
        let dot: f64 = (0..3).map(|i| axis[i] * d[i]).sum();
        assert!(dot.abs() < 1e-12);
    }

    #[test]
    fn straight_section_is_continuous_with_the_bent_formula() {
        let straight = Arc::from_lengths([0.2, 0.2, 0.2], 0.1).point(1.0);
        assert!((straight[2] - 0.2).abs() < 1e-15 && straight[0].abs() < 1e-15);
        let nearly = Arc::from_lengths([0.2, 0.2 + 1e-7, 0.2], 0.1).point(1.0);
        assert!((nearly[2] - 0.2).abs() < 1e-7);
    }
}
