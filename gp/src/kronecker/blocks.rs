//! The covariance of rows that hold a grid, factored block by block (docs/design.md §1.10): the
//! grid block `K_gg = F Fᵀ` in its eigenbasis ([`GridFactor`]), and the rows off the grid joined
//! by block elimination, `B = F⁻¹ K_go` and `S = K_oo − BᵀB = L_S L_Sᵀ`. So
//! `K = [F 0; Bᵀ L_S] [F 0; Bᵀ L_S]ᵀ`: the objective's value and gradient and the posterior's
//! factor all start here.

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, Par, Side};

use super::factor::{GridFactor, InputCorrelation};
use super::grid::Grid;
use crate::kernel::input::{correlation, cross, gram_lower};
use crate::spec::DataKernel;

/// The rows of a GP in grid order, and what the covariance is made of.
pub(crate) struct Rows<'a> {
    pub grid: &'a Grid,
    /// Scaled inputs, row-major, grid order.
    pub s: &'a [f64],
    pub dim: usize,
    pub tasks: &'a [usize],
    pub row_noise: &'a [f64],
    /// `K_t`, `M × M` over all the GP's tasks.
    pub kt: &'a Mat<f64>,
    pub signal_variance: f64,
    pub kernel: DataKernel,
}

/// The factored blocks.
pub(crate) struct Blocks {
    /// `K_x` of the grid's vectors (unit signal; the lower triangle at least).
    pub kx: Mat<f64>,
    /// `K_t` of the grid's tasks.
    pub kt_grid: Mat<f64>,
    pub f: GridFactor,
    /// `B = F⁻¹ K_go`, `n_g × n_o`.
    pub b: Mat<f64>,
    /// `L_S`, `n_o × n_o` lower.
    pub ls: Mat<f64>,
}

impl Rows<'_> {
    /// Rows on the grid, off it.
    pub fn counts(&self) -> (usize, usize) {
        let ng = self.grid.grid_rows();
        (ng, self.tasks.len() - ng)
    }

    /// The blocks; `None` when the structure does not hold at these values (an
    /// eigendecomposition that does not converge, a Schur complement that is not positive
    /// definite), for the dense path to take over.
    pub fn factor(&self, par: Par) -> Option<Blocks> {
        crate::kernel::input::clear_upper_registers();
        let Rows {
            grid,
            s,
            dim,
            tasks,
            row_noise,
            kt,
            signal_variance: sf2,
            kernel,
        } = *self;
        let (nx, mg) = (grid.points, grid.tasks.len());
        let (ng, no) = self.counts();
        let s_grid = &s[..nx * dim];
        let kt_grid = Mat::from_fn(mg, mg, |a, b| kt[(grid.tasks[a], grid.tasks[b])]);
        let noise_grid: Vec<f64> = (0..mg).map(|a| row_noise[a * nx]).collect();
        let separable = matches!(kernel, DataKernel::Se | DataKernel::SeArd);
        let (kx, f) = match &grid.levels {
            Some(levels) if separable => {
                // K_d of each input's levels; K_x their product, entry by entry.
                let factors: Vec<Mat<f64>> = (0..dim)
                    .map(|d| {
                        let at = |l: usize| s_grid[levels.representative[d][l] * dim + d];
                        let count = levels.representative[d].len();
                        Mat::from_fn(count, count, |a, b| {
                            correlation(kernel, (at(a) - at(b)).powi(2))
                        })
                    })
                    .collect();
                let coordinates: Vec<Vec<f64>> = (0..dim)
                    .map(|d| {
                        levels.representative[d]
                            .iter()
                            .map(|&r| s_grid[r * dim + d])
                            .collect()
                    })
                    .collect();
                let index = &levels.index;
                let kx = Mat::from_fn(nx, nx, |i, j| {
                    (0..dim)
                        .map(|d| factors[d][(index[i * dim + d], index[j * dim + d])])
                        .product()
                });
                let input = InputCorrelation::Product {
                    factors: &factors,
                    index,
                    levels: &coordinates,
                };
                let f = GridFactor::new(input, kt_grid.as_ref(), sf2, &noise_grid, par).ok()?;
                (kx, f)
            }
            _ => {
                let kx = gram_lower(kernel, s_grid, dim);
                let input = InputCorrelation::Dense(kx.as_ref());
                let f = GridFactor::new(input, kt_grid.as_ref(), sf2, &noise_grid, par).ok()?;
                (kx, f)
            }
        };
        let s_off = &s[ng * dim..];
        let tasks_off = &tasks[ng..];
        let mut b = Mat::<f64>::zeros(ng, no);
        let mut ls = Mat::<f64>::zeros(no, no);
        if no > 0 {
            let kxo = cross(kernel, s_grid, s_off, dim);
            for j in 0..no {
                let tj = tasks_off[j];
                for a in 0..mg {
                    let c = sf2 * kt[(grid.tasks[a], tj)];
                    for i in 0..nx {
                        b[(a * nx + i, j)] = c * kxo[(i, j)];
                    }
                }
            }
            f.solve_lower_in_place(b.as_mut(), par);
            let koo = gram_lower(kernel, s_off, dim);
            let mut sm = Mat::from_fn(no, no, |i, j| {
                let (i, j) = if i >= j { (i, j) } else { (j, i) };
                sf2 * kt[(tasks_off[i], tasks_off[j])] * koo[(i, j)]
                    + if i == j { row_noise[ng + i] } else { 0.0 }
            });
            matmul(
                sm.as_mut(),
                Accum::Add,
                b.transpose(),
                b.as_ref(),
                -1.0,
                par,
            );
            ls = sm.llt(Side::Lower).ok()?.L().to_owned();
            if (0..no).any(|i| !(ls[(i, i)].is_finite() && ls[(i, i)] > 0.0)) {
                return None;
            }
        }
        Some(Blocks {
            kx,
            kt_grid,
            f,
            b,
            ls,
        })
    }
}
