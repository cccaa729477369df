//! The synthetic data and model spec shared by the model and fit-timing benches.

use mtgp_gp::spec::{DataKernel, ModelKind, ModelSpec, NoiseModel, Objective, TaskSimilarity};
use mtgp_gp::{FitOptions, TrainingData};

/// A small deterministic generator (the benches need no statistical quality).
pub struct Lcg(pub u64);
impl Lcg {
    pub fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// `tasks × rows` rows in `dim` inputs, a smooth function per task plus noise.
pub fn synthetic(tasks: usize, rows: usize, dim: usize) -> TrainingData {
    let mut rng = Lcg(7);
    let (mut x, mut t, mut y) = (Vec::new(), Vec::new(), Vec::new());
    for task in 0..tasks {
        for _ in 0..rows {
            let p: Vec<f64> = (0..dim).map(|_| 3.0 * rng.next()).collect();
            let load = task as f64 / tasks as f64;
            y.push(
                (1.4 * p[0] + load).sin() * (1.0 + load)
                    + 0.3 * p.iter().skip(1).sum::<f64>()
                    + 0.05 * (rng.next() - 0.5),
            );
            x.extend(p);
            t.push(task);
        }
    }
    let names = (0..tasks).map(|i| format!("load{i}")).collect();
    TrainingData::new(x, dim, t, y, names, vec![]).unwrap()
}

pub fn spec(objective: Objective) -> ModelSpec {
    ModelSpec {
        kind: ModelKind::Multitask,
        kernel: DataKernel::SeArd,
        task_similarity: TaskSimilarity::Features { dim: 2 },
        noise: NoiseModel::Shared,
        objective,
        options: FitOptions::default(),
    }
}
