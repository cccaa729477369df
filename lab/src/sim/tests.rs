//! Properties of the simulated trunk.

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use super::*;

fn noise_free() -> Trunk {
    Trunk::new(SimParams::default().noise_free()).unwrap()
}

fn random_pressures(rng: &mut StdRng) -> Pressures {
    [0; 6].map(|_| rng.random_range(0.0..=1.5))
}

#[test]
fn lengths_stay_strictly_inside_the_mechanical_stops() {
    // Strictly inside: the clamp to [l_min, l_max] never shapes the data of the default trunk.
    let trunk = noise_free();
    let (lo, hi) = trunk.params().length_limits_m;
    let mut rng = StdRng::seed_from_u64(1);
    let corners = [[0.0; 6], [1.5; 6], [1.5, 0.0, 0.0, 0.0, 1.5, 1.5]];
    let samples = (0..300).map(|_| random_pressures(&mut rng)).chain(corners);
    for pressures in samples {
        for load_g in [0.0, 300.0, 600.0] {
            let eq = trunk.equilibrium(&pressures, load_g / 1000.0).unwrap();
            for &l in eq.bellows.iter().flatten() {
                assert!(lo < l && l < hi, "{l} at {pressures:?}, {load_g} g");
            }
            // A distal cable spans both sections: between two and two times the stops.
            for (k, &c) in eq.cables.iter().enumerate() {
                let (min, max) = if k < 3 {
                    (lo, hi)
                } else {
                    (2.0 * lo, 2.0 * hi)
                };
                assert!(min < c && c < max, "c{} = {c}", k + 1);
            }
        }
    }
}

#[test]
fn without_gravity_the_bellows_take_their_free_length_and_straight_cables_add_up() {
    // Closed form: no masses → no forces → l = l0 + Δl (1 − e^{−p/p_c}); equal pressures in a
    // section → straight, so c_{3+i} = l_{1,i} + l_{2,i}.
    let mut params = SimParams::default().noise_free();
    params.gripper_mass_kg = 0.0;
    params.sections[0].mass_kg = 0.0;
    params.sections[1].mass_kg = 0.0;
    let trunk = Trunk::new(params).unwrap();
    let pressures = [0.4, 0.4, 0.4, 1.1, 1.1, 1.1];
    let eq = trunk.equilibrium(&pressures, 0.0).unwrap();
    let free = |p: f64| 0.11 + 0.12 * (1.0 - (-p / 0.6f64).exp());
    for i in 0..3 {
        assert!((eq.cables[i] - free(0.4)).abs() < 1e-12);
        assert!((eq.cables[3 + i] - free(0.4) - free(1.1)).abs() < 1e-12);
    }
    // A straight trunk at pitch α: the tip lies along (−sin α, 0, cos α) at the summed length.
    let alpha = trunk.params().base_pitch_rad;
    let reach = free(0.4) + free(1.1);
    assert!((eq.tip[0] + reach * alpha.sin()).abs() < 1e-12);
    assert!((eq.tip[2] - reach * alpha.cos()).abs() < 1e-12);
}

#[test]
fn each_cable_grows_with_its_own_chamber_pressure() {
    // Cable i (1–6) runs over bellows i; with noise off it must rise strictly with p_i wherever
    // the other chambers are and whatever the load.
    let trunk = noise_free();
    let mut rng = StdRng::seed_from_u64(2);
    for _ in 0..40 {
        let base = random_pressures(&mut rng);
        let load = rng.random_range(0.0..=0.6);
        for chamber in 0..6 {
            let mut previous = f64::NEG_INFINITY;
            for step in 0..=30 {
                let mut p = base;
                p[chamber] = f64::from(step) * 0.05;
                let c = trunk.equilibrium(&p, load).unwrap().cables[chamber];
                assert!(c > previous, "c{} fell at p = {p:?}", chamber + 1);
                previous = c;
            }
        }
    }
}

#[test]
fn a_heavier_load_stretches_cable_4_smoothly_and_monotonically() {
    // On every pressure of both presets, c4 rises strictly with the load on a 10 g grid, and the
    // curve is smooth: second differences are small next to first differences.
    let trunk = noise_free();
    let pressures = Preset::Small
        .trajectory(0, 0)
        .into_iter()
        .chain(Preset::Big.trajectory(0, 0));
    for p in pressures {
        let c4: Vec<f64> = (0..=60)
            .map(|k| trunk.equilibrium(&p, f64::from(k) / 100.0).unwrap().cables[3])
            .collect();
        let first: Vec<f64> = c4.windows(2).map(|w| w[1] - w[0]).collect();
        assert!(
            first.iter().all(|&d| d > 0.0),
            "c4 not rising with load at {p:?}"
        );
        for w in first.windows(2) {
            assert!(
                (w[1] - w[0]).abs() < 0.2 * w[0],
                "c4 not smooth in the load at {p:?}"
            );
        }
    }
}

#[test]
fn the_load_effect_on_cable_4_is_many_noise_levels_and_grows_with_chamber_1() {
    // The tasks must be related but clearly different: 600 g vs 0 g moves c4 by ≥ 10 σ everywhere
    // on the small sweep, more at full chamber-1 pressure than at none (the curves bend).
    let trunk = noise_free();
    let shift = |p1: f64| {
        let p = [p1, 1.5, 1.5, 0.0, 0.0, 0.0];
        trunk.equilibrium(&p, 0.6).unwrap().cables[3]
            - trunk.equilibrium(&p, 0.0).unwrap().cables[3]
    };
    let sigma = SimParams::default().noise_sd_m;
    for step in 0..=50 {
        assert!(shift(f64::from(step) * 0.03) > 10.0 * sigma);
    }
    assert!(shift(1.5) > 1.5 * shift(0.0));
}

#[test]
fn same_seed_same_numbers_and_tasks_do_not_depend_on_each_other() {
    let a = dataset(Preset::Small, 7, &DEFAULT_LOADS).unwrap();
    let b = dataset(Preset::Small, 7, &DEFAULT_LOADS).unwrap();
    assert_eq!(a, b);
    let other_seed = dataset(Preset::Small, 8, &DEFAULT_LOADS).unwrap();
    assert!(a.iter().zip(&other_seed).all(|(x, y)| x.cables != y.cables));
    let alone = dataset(Preset::Small, 7, &[430]).unwrap();
    let in_set: Vec<_> = a.iter().filter(|r| r.task == "430g").cloned().collect();
    assert_eq!(alone, in_set);
}

#[test]
fn measurement_noise_has_the_configured_spread() {
    // Empirical SD of (noisy − noise-free) over 6 tasks × 216 rows × 6 cables vs σ0 = 0.5 mm.
    let noisy = dataset(Preset::Big, 3, &DEFAULT_LOADS).unwrap();
    let clean = dataset_with(
        &SimParams::default().noise_free(),
        Preset::Big,
        3,
        &DEFAULT_LOADS,
    )
    .unwrap();
    let residuals: Vec<f64> = noisy
        .iter()
        .zip(&clean)
        .flat_map(|(n, c)| (0..6).map(move |k| n.cables[k] - c.cables[k]))
        .collect();
    let n = residuals.len() as f64;
    let mean = residuals.iter().sum::<f64>() / n;
    let sd = (residuals.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    assert!(mean.abs() < 3.0 * 0.0005 / n.sqrt(), "mean {mean}");
    assert!((sd / 0.0005 - 1.0).abs() < 0.05, "sd {sd}");
}

#[test]
fn hysteresis_separates_up_and_down_sweeps_by_the_play_width() {
    let width = 0.04;
    let params = SimParams {
        play_width_bar: width,
        ..SimParams::default().noise_free()
    };
    let trunk = Trunk::new(params).unwrap();
    let clean = noise_free();
    let at = |p1: f64| [p1, 1.5, 1.5, 0.0, 0.0, 0.0];
    let up: Vec<Pressures> = (0..=50).map(|i| at(f64::from(i) * 0.03)).collect();
    let down: Vec<Pressures> = up.iter().rev().copied().collect();
    let sweep: Vec<Pressures> = up.iter().chain(&down).copied().collect();
    let cables = trunk
        .measure_trajectory(&sweep, 0.2, &mut StdRng::seed_from_u64(0))
        .unwrap();
    let (rising, falling) = cables.split_at(51);
    // Away from the ends of the range, the effective pressure is p − w/2 going up and p + w/2
    // coming down, so the loops differ by exactly the noise-free lengths at those pressures...
    for i in 5..46 {
        let p1 = f64::from(i as u32) * 0.03;
        let gap = falling[50 - i][0] - rising[i][0];
        let expected = clean
            .equilibrium(&at(p1 + width / 2.0), 0.2)
            .unwrap()
            .cables[0]
            - clean
                .equilibrium(&at(p1 - width / 2.0), 0.2)
                .unwrap()
                .cables[0];
        assert!(
            (gap - expected).abs() < 1e-9,
            "p1 = {p1}: {gap} vs {expected}"
        );
        // ...which is the play width times the slope (central difference, ±5 %).
        let h = 1e-4;
        let slope = (clean.equilibrium(&at(p1 + h), 0.2).unwrap().cables[0]
            - clean.equilibrium(&at(p1 - h), 0.2).unwrap().cables[0])
            / (2.0 * h);
        assert!((gap / (slope * width) - 1.0).abs() < 0.05);
    }
    // Without play, the two sweeps coincide.
    let none = clean
        .measure_trajectory(&sweep, 0.2, &mut StdRng::seed_from_u64(0))
        .unwrap();
    for i in 0..51 {
        assert_eq!(none[i], none[101 - i]);
    }
}

#[test]
fn play_operator_tracks_the_commanded_pressure_within_half_the_width() {
    let mut play = Play::new(0.1);
    let mut rng = StdRng::seed_from_u64(5);
    for _ in 0..500 {
        let x = random_pressures(&mut rng);
        let y = play.apply(&x);
        for k in 0..6 {
            assert!((y[k] - x[k]).abs() <= 0.05 + 1e-15);
        }
    }
}

#[test]
fn bad_inputs_are_errors() {
    let trunk = noise_free();
    assert!(matches!(
        trunk.equilibrium(&[0.0, 1.6, 0.0, 0.0, 0.0, 0.0], 0.0),
        Err(SimError::PressureOutOfRange { chamber: 2, .. })
    ));
    assert!(trunk.equilibrium(&[0.0; 6], f64::NAN).is_err());
    assert!(matches!(
        dataset(Preset::Small, 0, &[0, 700]),
        Err(SimError::LoadOutOfRange { load_g: 700 })
    ));
    assert!(matches!(
        dataset(Preset::Small, 0, &[78, 78]),
        Err(SimError::DuplicateLoad { load_g: 78 })
    ));
    assert!(matches!(
        dataset(Preset::Small, 0, &[]),
        Err(SimError::NoLoads)
    ));
    let bad = SimParams {
        relaxation: 0.0,
        ..SimParams::default()
    };
    assert!(Trunk::new(bad).is_err());
}

#[test]
fn deflection_is_hookean_near_zero_and_never_reaches_the_stops() {
    use super::trunk::deflection;
    let (k, free, lo, hi) = (500.0, 0.15, 0.10, 0.30);
    // Slope 1/k on both sides of f = 0 (one-sided differences), value 0 at 0.
    let h = 1e-6;
    assert_eq!(deflection(0.0, k, free, lo, hi), 0.0);
    for side in [h, -h] {
        let slope = deflection(side, k, free, lo, hi) / side;
        assert!((slope * k - 1.0).abs() < 1e-6, "{slope}");
    }
    for f in [10.0, 100.0, 300.0] {
        let up = free + deflection(f, k, free, lo, hi);
        let down = free + deflection(-f, k, free, lo, hi);
        assert!(free < up && up < hi && lo < down && down < free);
    }
    // Strictly increasing in f.
    let values: Vec<f64> = (-100..=100)
        .map(|i| deflection(f64::from(i), k, free, lo, hi))
        .collect();
    assert!(values.windows(2).all(|w| w[1] > w[0]));
}

#[test]
fn the_trajectory_preset_is_a_smooth_path_in_bounds_of_its_own_per_load_and_seed() {
    let rows = dataset(Preset::Trajectory, 5, &DEFAULT_LOADS).unwrap();
    assert_eq!(rows.len(), 6 * 216);
    let per_load: Vec<&[Row]> = rows.chunks(216).collect();
    for (block, load) in per_load.iter().zip(DEFAULT_LOADS) {
        assert!(block.iter().all(|r| r.task == task_name(load)));
        for r in block.iter() {
            assert!(r.pressures[..3].iter().all(|p| (0.0..=1.5).contains(p)));
            assert_eq!(r.pressures[3..], [0.0; 3]);
        }
        // Smooth: a bounded step between consecutive rows.
        for w in block.windows(2) {
            for k in 0..3 {
                let step = (w[1].pressures[k] - w[0].pressures[k]).abs();
                assert!(step <= 0.1, "{load} g: step {step} bar in p{}", k + 1);
            }
        }
        // It moves: each chamber spans a good part of its range.
        for k in 0..3 {
            let (lo, hi) = block.iter().fold((f64::MAX, f64::MIN), |(lo, hi), r| {
                (lo.min(r.pressures[k]), hi.max(r.pressures[k]))
            });
            assert!(hi - lo > 0.3, "{load} g: p{} spans {lo}..{hi}", k + 1);
        }
    }
    // No input vector of one load is that of another, bit for bit.
    let bits = |r: &Row| r.pressures.map(f64::to_bits);
    let mut seen = std::collections::HashMap::new();
    for r in &rows {
        if let Some(other) = seen.insert(bits(r), r.task.clone()) {
            assert_eq!(
                other, r.task,
                "{:?} is shared by {other} and {}",
                r.pressures, r.task
            );
        }
    }
    // Deterministic for a seed, another path for another seed, a load's path independent of the
    // other loads asked for.
    assert_eq!(
        dataset(Preset::Trajectory, 5, &DEFAULT_LOADS).unwrap(),
        rows
    );
    let other = dataset(Preset::Trajectory, 6, &DEFAULT_LOADS).unwrap();
    assert_ne!(other[0].pressures, rows[0].pressures);
    let alone = dataset(Preset::Trajectory, 5, &[430]).unwrap();
    assert_eq!(alone[..], rows[4 * 216..5 * 216]);
}
