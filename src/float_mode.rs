//! The process computes with subnormal numbers flushed to zero (flush-to-zero and
//! denormals-are-zero on x86, flush-to-zero on aarch64).
//!
//! Why: a fit that drives a length scale far below the spacing of its inputs produces kernel
//! values, factor entries and gradient products between 1e-308 and 1e-324, and x86 cores compute
//! each of those through a microcode assist that costs about a hundred cycles, which made such a
//! fit several times slower (docs/performance.md). Only values below 2.2e-308 in magnitude change,
//! against a noise variance that is at least 1e-10 of the outputs' variance (its lower bound,
//! docs/design.md §1.6).
//!
//! The mode is a property of each thread, and a new thread starts in its creator's: `main` sets
//! it before any thread exists, so every thread of the process (the async runtime's, the training
//! workers, rayon's pool, the prediction helper) computes the same way and results stay
//! deterministic. In-process tests run in IEEE mode; the mode changes only numbers below
//! 2.2e-308, which `tests::gp_numbers_flushed_equal_the_ieee_ones` bounds.

/// Runs `main` with subnormals flushed on this thread and every thread it starts; the previous
/// mode is restored on return. A no-op on targets without such a mode.
pub fn with_subnormals_flushed<T>(main: impl FnOnce() -> T) -> T {
    #[cfg(any(target_arch = "x86", target_arch = "x86_64", target_arch = "aarch64"))]
    {
        // SAFETY: the flags change only how values below 2.2e-308 in magnitude round (to zero);
        // no code here depends on subnormal results, and constant folding, which keeps IEEE
        // semantics, differs from run-time arithmetic only in that range.
        unsafe { no_denormals::no_denormals(main) }
    }
    #[cfg(not(any(target_arch = "x86", target_arch = "x86_64", target_arch = "aarch64")))]
    {
        main()
    }
}

#[cfg(test)]
mod tests {
    use std::hint::black_box;

    use mtgp_gp::TrainingData;
    use mtgp_gp::spec::{DataKernel, ModelKind, ModelSpec, Objective, TaskSimilarity};
    use mtgp_gp::testkit::{Layout, objective::evaluate};
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};

    use super::with_subnormals_flushed;

    /// The product of two normal numbers whose exact value is subnormal (about 1e-310).
    fn tiny_product() -> f64 {
        black_box(1e-300) * black_box(1e-10)
    }

    #[cfg(any(target_arch = "x86", target_arch = "x86_64", target_arch = "aarch64"))]
    #[test]
    fn threads_started_inside_flush_and_the_caller_gets_its_mode_back() {
        assert!(tiny_product() > 0.0, "a test thread starts in IEEE mode");
        let seen = with_subnormals_flushed(|| {
            let here = tiny_product();
            let child = std::thread::spawn(tiny_product).join().unwrap();
            let grandchild = std::thread::spawn(|| std::thread::spawn(tiny_product).join())
                .join()
                .unwrap()
                .unwrap();
            let runtime = tokio::runtime::Builder::new_multi_thread()
                .worker_threads(2)
                .build()
                .unwrap();
            let blocking = runtime
                .block_on(async { tokio::task::spawn_blocking(tiny_product).await })
                .unwrap();
            let worker = runtime
                .block_on(async { tokio::spawn(async { tiny_product() }).await })
                .unwrap();
            [here, child, grandchild, blocking, worker]
        });
        assert_eq!(seen, [0.0; 5]);
        assert!(tiny_product() > 0.0, "the caller's mode is restored");
    }

    /// Three tasks of 60 rows on [0, 2], to be evaluated at a length scale of 0.02: pairs of rows
    /// 0.76 apart have kernel values of about 1e-314, so the evaluation computes with subnormals.
    fn short_lengthscale_problem() -> (TrainingData, Vec<(f64, f64)>) {
        let mut rng = StdRng::seed_from_u64(11);
        let (tasks, rows) = (3, 60);
        let x: Vec<f64> = (0..tasks * rows)
            .map(|_| rng.random_range(0.0..2.0))
            .collect();
        let t: Vec<usize> = (0..tasks * rows).map(|i| i / rows).collect();
        let y: Vec<f64> = x
            .iter()
            .zip(&t)
            .map(|(x, &t)| (9.0 * x + t as f64).sin() + 0.1 * rng.random_range(-1.0..1.0))
            .collect();
        let pairs = x
            .iter()
            .flat_map(|a| x.iter().map(move |b| (*a, *b)))
            .collect();
        let names = (0..tasks).map(|i| format!("t{i}")).collect();
        let data = TrainingData::new(x, 1, t, y, names, vec![vec![]; tasks]).unwrap();
        (data, pairs)
    }

    #[test]
    fn gp_numbers_flushed_equal_the_ieee_ones() {
        const LENGTHSCALE: f64 = 0.02;
        let (data, pairs) = short_lengthscale_problem();
        let subnormal_kernel_values = pairs
            .iter()
            .map(|(a, b)| (-0.5 * ((a - b) / LENGTHSCALE).powi(2)).exp())
            .filter(|k| k.is_subnormal())
            .count();
        assert!(
            subnormal_kernel_values > 100,
            "the problem must reach subnormals: {subnormal_kernel_values}"
        );
        for objective in [
            Objective::MarginalLikelihood,
            Objective::CrossValidation { folds: 4 },
        ] {
            let spec = ModelSpec {
                kind: ModelKind::Multitask,
                kernel: DataKernel::SeArd,
                task_similarity: TaskSimilarity::Features { dim: 2 },
                objective,
                ..ModelSpec::default()
            };
            let layout = Layout::new(&spec, &data).unwrap();
            let mut theta = layout.to_theta(&layout.default_hyperparameters()).unwrap();
            for (value, name) in theta.iter_mut().zip(layout.names()) {
                if name.contains("lengthscale") {
                    *value = LENGTHSCALE.ln();
                }
            }
            let run = || evaluate(&spec, &layout, &data, None, &theta, true).unwrap();
            // Fresh threads, so neither evaluation inherits the other's mode.
            let ieee = std::thread::scope(|s| s.spawn(run).join().unwrap());
            let flushed = std::thread::scope(|s| {
                s.spawn(|| with_subnormals_flushed(|| (tiny_product(), run())))
                    .join()
                    .unwrap()
            });
            #[cfg(any(target_arch = "x86", target_arch = "x86_64", target_arch = "aarch64"))]
            assert_eq!(flushed.0, 0.0, "the flushed evaluation ran flushed");
            let flushed = flushed.1;
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1e-300);
            assert!(
                close(ieee.value, flushed.value),
                "{objective:?}: {} vs {}",
                ieee.value,
                flushed.value
            );
            assert_eq!(ieee.gradient.len(), flushed.gradient.len());
            for (i, (a, b)) in ieee.gradient.iter().zip(&flushed.gradient).enumerate() {
                assert!(close(*a, *b), "{objective:?} ∂/∂θ{i}: {a} vs {b}");
            }
        }
    }
}
