//! The gradient of an evaluation from the lower triangle of `G = ∂L/∂K` (docs/design.md §1.5):
//! one `O(n²)` pass gives `∂L/∂log σ_f² = ⟨G, K_f⟩`, `∂L/∂log l_d = ⟨G, K_f ⊙ w Δ_d²⟩`,
//! `∂L/∂log σ²_t = σ²_t Σ_{t_i=t} G_ii` and the task-level `G_t`, which the task kernel reduces to
//! its own parameters; the result is laid out as `θ`.

use faer::{Mat, Par};

use crate::error::GpError;
use crate::kernel::input::{balanced_split, lengthscale_weight, sq_dist};
use crate::kernel::nearest_spd::{NEAREST_SPD_FLOOR, nearest_spd_gradient};
use crate::kernel::task::{cholesky_gradient, descriptor_gradient, features_gradient};
use crate::layout::{Layout, Role, TaskForm, Values};
use crate::spec::DataKernel;
use crate::training_data::TrainingData;

/// The `O(n²)` contractions of `G` (lower triangle) with the derivatives of `K`.
pub(super) struct Contraction {
    pub signal: f64,
    /// Per scaled input dimension `d`: `⟨G, K_f ⊙ w Δ_d²⟩`.
    pub lengthscale: Vec<f64>,
    /// Per task: `Σ_{t_i = t} G_ii`.
    pub diagonal: Vec<f64>,
    /// `G_t`, symmetric `M × M`.
    pub gt: Mat<f64>,
}

impl Contraction {
    /// Adds the contractions of another block of `G`.
    pub fn add(&mut self, other: &Contraction) {
        self.signal += other.signal;
        self.lengthscale
            .iter_mut()
            .zip(&other.lengthscale)
            .for_each(|(p, q)| *p += q);
        self.diagonal
            .iter_mut()
            .zip(&other.diagonal)
            .for_each(|(p, q)| *p += q);
        self.gt += &other.gt;
    }
}

/// What [`contract`] reads.
pub(super) struct Inputs<'a> {
    pub g: &'a Mat<f64>,
    pub kx: &'a Mat<f64>,
    pub s: &'a [f64],
    pub dim: usize,
    pub tasks: &'a [usize],
    pub kt: &'a Mat<f64>,
    pub signal_variance: f64,
    pub kernel: DataKernel,
}

/// All contractions, on one or two threads (columns split where the lower triangle halves).
pub(super) fn contract(x: &Inputs<'_>, threads: usize) -> Contraction {
    let n = x.tasks.len();
    let mut c = if threads < 2 || n < 64 {
        contract_columns(x, 0..n)
    } else {
        let split = balanced_split(n);
        let (mut a, b) = std::thread::scope(|scope| {
            let left = scope.spawn(|| contract_columns(x, 0..split));
            let right = contract_columns(x, split..n);
            (left.join().expect("contraction thread"), right)
        });
        a.signal += b.signal;
        a.lengthscale
            .iter_mut()
            .zip(&b.lengthscale)
            .for_each(|(p, q)| *p += q);
        a.diagonal
            .iter_mut()
            .zip(&b.diagonal)
            .for_each(|(p, q)| *p += q);
        a.gt += &b.gt;
        a
    };
    // The accumulated `T[t_i, t_j]` (i ≥ j) becomes the symmetric G_t = (T + Tᵀ)/2.
    let m = c.gt.nrows();
    c.gt = Mat::from_fn(m, m, |p, q| 0.5 * (c.gt[(p, q)] + c.gt[(q, p)]));
    c
}

/// The contractions of an off-diagonal block `G_AB` (`g`, `|A| × |B|`) of a symmetric `G`, which
/// stands for `G_BA` too: rows `a` and `b` as `(scaled inputs, tasks)`.
pub(super) fn contract_rectangular(
    g: faer::MatRef<'_, f64>,
    a: (&[f64], &[usize]),
    b: (&[f64], &[usize]),
    dim: usize,
    kt: &Mat<f64>,
    signal_variance: f64,
    kernel: DataKernel,
) -> Contraction {
    let m = kt.nrows();
    let mut t_acc = Mat::<f64>::zeros(m, m);
    let mut signal = 0.0;
    let mut ls = vec![0.0; dim];
    for (j, &tj) in b.1.iter().enumerate() {
        let sj = &b.0[j * dim..(j + 1) * dim];
        for (i, &ti) in a.1.iter().enumerate() {
            let si = &a.0[i * dim..(i + 1) * dim];
            let r2 = sq_dist(si, sj);
            let k = crate::kernel::input::correlation(kernel, r2);
            let gk = 2.0 * g[(i, j)] * signal_variance * k;
            t_acc[(ti, tj)] += gk;
            let ktij = kt[(ti, tj)];
            signal += gk * ktij;
            let w = match kernel {
                DataKernel::Matern52 => lengthscale_weight(kernel, r2, k),
                _ => k,
            };
            let gw = 2.0 * g[(i, j)] * signal_variance * ktij * w;
            for d in 0..dim {
                let delta = si[d] - sj[d];
                ls[d] += gw * delta * delta;
            }
        }
    }
    Contraction {
        signal,
        lengthscale: ls,
        diagonal: vec![0.0; m],
        gt: Mat::from_fn(m, m, |p, q| 0.5 * (t_acc[(p, q)] + t_acc[(q, p)])),
    }
}

/// The contractions over columns `cols` of the lower triangle.
fn contract_columns(x: &Inputs<'_>, cols: std::ops::Range<usize>) -> Contraction {
    crate::kernel::input::clear_upper_registers();
    let (n, m, dim) = (x.tasks.len(), x.kt.nrows(), x.dim);
    let sf2 = x.signal_variance;
    let mut t_acc = Mat::<f64>::zeros(m, m);
    let mut signal = 0.0;
    let mut ls = vec![0.0; dim];
    let mut diagonal = vec![0.0; m];
    for j in cols {
        let (gcol, kcol) = (x.g.col_as_slice(j), x.kx.col_as_slice(j));
        let sj = &x.s[j * dim..(j + 1) * dim];
        let tj = x.tasks[j];
        diagonal[tj] += gcol[j];
        let ktcol = x.kt.col_as_slice(tj);
        for i in j..n {
            // Off-diagonal entries stand for both (i,j) and (j,i).
            let gij = if i == j { gcol[i] } else { 2.0 * gcol[i] };
            let ti = x.tasks[i];
            let gk = gij * sf2 * kcol[i];
            t_acc[(ti, tj)] += gk;
            let ktij = ktcol[ti];
            signal += gk * ktij;
            if i != j {
                let si = &x.s[i * dim..(i + 1) * dim];
                let w = match x.kernel {
                    DataKernel::Matern52 => lengthscale_weight(x.kernel, sq_dist(si, sj), kcol[i]),
                    _ => kcol[i],
                };
                let gw = gij * sf2 * ktij * w;
                for d in 0..dim {
                    let delta = si[d] - sj[d];
                    ls[d] += gw * delta * delta;
                }
            }
        }
    }
    Contraction {
        signal,
        lengthscale: ls,
        diagonal,
        gt: t_acc,
    }
}

/// `∂L/∂θ` for every free entry.
pub(super) fn full_gradient(
    layout: &Layout,
    values: &Values,
    data: &TrainingData,
    kt: &Mat<f64>,
    c: &Contraction,
) -> Result<Vec<f64>, GpError> {
    let task_part = task_gradient(layout, values, data.task_attributes(), kt, &c.gt)?;
    let borrowed: f64 = (0..layout.task_count)
        .filter(|&t| layout.borrows_shared_noise[t])
        .map(|t| c.diagonal[t])
        .sum();
    Ok(layout
        .entries
        .iter()
        .zip(task_part)
        .filter(|(e, _)| e.free)
        .map(|(e, tp)| match e.role {
            Role::Signal => c.signal,
            Role::Lengthscale(d) => match layout.kernel {
                DataKernel::Se => c.lengthscale.iter().sum(),
                _ => c.lengthscale[d],
            },
            Role::Noise => values.noise_variance * borrowed,
            Role::TaskNoise(t) => values.task_noise[t] * c.diagonal[t],
            _ => tp,
        })
        .collect())
}

/// Threads for the `O(n²)` passes: as many as faer gets for the `n³` ones.
pub(super) fn threads(par: Par) -> usize {
    match par {
        Par::Seq => 1,
        Par::Rayon(t) => t.get(),
    }
}

/// The task-kernel part of `∂L/∂θ`: one value per layout entry (0 for non-task entries), given
/// the symmetric `G_t`, `K_t` and the decoded values.
fn task_gradient(
    layout: &Layout,
    values: &Values,
    attributes: &[Vec<f64>],
    kt: &Mat<f64>,
    gt: &Mat<f64>,
) -> Result<Vec<f64>, GpError> {
    let mut d_features = None;
    let mut d_factor = None;
    let mut d_raw = None;
    let mut d_descriptor = None;
    match layout.task {
        TaskForm::Ones => {}
        TaskForm::Features { .. } => {
            d_features = values
                .features
                .as_ref()
                .map(|f| features_gradient(f, kt, gt));
        }
        TaskForm::Cholesky { .. } => {
            let (w, kappa) = values.factor.as_ref().expect("cholesky values");
            d_factor = Some(cholesky_gradient(w, kappa, gt));
        }
        TaskForm::NearestSpd => {
            let s = values.raw.as_ref().expect("nearest_spd values");
            d_raw = Some(nearest_spd_gradient(
                s.as_ref(),
                NEAREST_SPD_FLOOR,
                gt.as_ref(),
            )?);
        }
        TaskForm::Descriptors { .. } => {
            let rho = values
                .descriptor_lengthscales
                .as_ref()
                .expect("descriptor values");
            d_descriptor = Some(descriptor_gradient(attributes, rho, kt, gt));
            d_features = values
                .features
                .as_ref()
                .map(|f| features_gradient(f, kt, gt));
        }
    }
    Ok(layout
        .entries
        .iter()
        .map(|e| match e.role {
            Role::Feature(p, k) => d_features.as_ref().map_or(0.0, |d| d[(p, k)]),
            Role::Factor(p, k) => d_factor.as_ref().map_or(0.0, |d| d.0[(p, k)]),
            Role::Diagonal(p) => d_factor.as_ref().map_or(0.0, |d| d.1[p]),
            // S[p,q] = S[q,p] = s: both entries of the symmetric ∂L/∂S.
            Role::Raw(p, q) => d_raw.as_ref().map_or(0.0, |d| {
                if p == q {
                    d[(p, p)]
                } else {
                    d[(p, q)] + d[(q, p)]
                }
            }),
            Role::Descriptor(a) => d_descriptor.as_ref().map_or(0.0, |d| d[a]),
            _ => 0.0,
        })
        .collect())
}
