//! The MPS weight function and the lattice constants n0 and λ (METHOD.md "Operators").

use crate::particles::Vec2;
use nalgebra::Matrix2;

/// Weight w(r) = r_e/r − 1 for r < r_e, else 0.
#[inline(always)]
pub fn weight(r: f64, re: f64) -> f64 {
    if r < re && r > 0.0 {
        re / r - 1.0
    } else {
        0.0
    }
}

/// Constants of one influence radius, computed once on a perfect square lattice of spacing l0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatticeConstants {
    /// Influence radius [m].
    pub re: f64,
    /// n0 = Σ_{j≠i} w(r_ij) of a full interior lattice particle.
    pub n0: f64,
    /// λ = Σ r² w / Σ w (METHOD.md, reconstructed eq. 2).
    pub lambda: f64,
    /// Numerator of the HL pair coefficient: 3 as printed (eq. 15, 2D), 2 when made consistent.
    pub hl_factor: f64,
    /// Smallest distance the singular kernels (HL, HS) see: [`R_FLOOR`] × l0.
    pub r_floor: f64,
    /// Number of neighbours of a full interior lattice particle.
    pub count: usize,
    /// Stiffness of the shifting gradient ∇C = (2/n0) Σ w r_ij/r² [1/m²]: the largest
    /// eigenvalue, over the lattice's displacement waves, of its linearisation in the
    /// displacements. One shift δr = −D ∇C multiplies that wave by 1 − D × this, so any
    /// D above its inverse makes the stiffest wave overshoot (see [`shift_stiffness`]).
    pub shift_stiffness: f64,
}

/// The largest eigenvalue of the linearised shifting gradient on a square lattice of spacing
/// l0 (n0 its number density). A displacement wave u_j = û cos(k·x_j) changes ∇C_i by
/// M(k) û, M(k) = (2/n0) Σ_j J(r_j) (cos(k·r_j) − 1), where J(r) is the Jacobian of
/// w(|r|) r/|r|²; M is real since J is even in r, and symmetric since each J is. Scanned
/// over the quarter of the Brillouin zone (the others repeat it by symmetry). At r_e =
/// 2.1 l0 the largest is 4.82/l0², in the wave whose columns alternate along x (k = (π/l0,
/// 0)). The same k polarised along y has −0.44/l0²: a shift amplifies that transverse wave
/// whatever D.
pub fn shift_stiffness(l0: f64, re: f64, n0: f64) -> f64 {
    const WAVES: usize = 32;
    let pairs = lattice_jacobians(l0, re);
    let step = std::f64::consts::PI / (WAVES as f64 * l0);
    let mut largest = 0.0_f64;
    for a in 0..=WAVES {
        for b in 0..=WAVES {
            let k = Vec2::new(a as f64, b as f64) * step;
            let mat = shift_wave_matrix(&pairs, n0, k);
            largest = largest.max(mat.symmetric_eigenvalues().max());
        }
    }
    largest
}

/// The lattice's neighbour offsets r_j and the Jacobians J(r_j) of w(|r|) r/|r|².
fn lattice_jacobians(l0: f64, re: f64) -> Vec<(Vec2, Matrix2<f64>)> {
    let m = (re / l0).ceil() as i64 + 1;
    let mut pairs = Vec::new();
    for i in -m..=m {
        for j in -m..=m {
            let r = Vec2::new(i as f64, j as f64) * l0;
            let x = r.norm();
            if x > 0.0 && x < re {
                // f(r) = g(x) r with g = w/x²: J = g I + x g' e eᵀ, and g + x g' = −(2 r_e/x − 1)/x².
                let g = weight(x, re) / (x * x);
                let along = -(2.0 * re / x - 1.0) / (x * x);
                let e = r / x;
                pairs.push((r, Matrix2::identity() * g + e * e.transpose() * (along - g)));
            }
        }
    }
    pairs
}

/// M(k) of [`shift_stiffness`].
fn shift_wave_matrix(pairs: &[(Vec2, Matrix2<f64>)], n0: f64, k: Vec2) -> Matrix2<f64> {
    pairs
        .iter()
        .map(|(r, jac)| jac * (2.0 / n0 * (k.dot(r).cos() - 1.0)))
        .sum()
}

/// Distance floor of the 1/r³ kernels, in l0. Regular configurations (spacing ≈ l0) never reach it.
pub const R_FLOOR: f64 = 0.5;

impl LatticeConstants {
    pub fn new(l0: f64, re: f64) -> Self {
        let m = (re / l0).ceil() as i64 + 1;
        let (mut n0, mut r2w, mut count) = (0.0, 0.0, 0);
        for i in -m..=m {
            for j in -m..=m {
                if i == 0 && j == 0 {
                    continue;
                }
                let r = l0 * ((i * i + j * j) as f64).sqrt();
                let w = weight(r, re);
                if w > 0.0 {
                    n0 += w;
                    r2w += r * r * w;
                    count += 1;
                }
            }
        }
        LatticeConstants {
            re,
            n0,
            lambda: r2w / n0,
            hl_factor: 3.0,
            r_floor: R_FLOOR * l0,
            count,
            shift_stiffness: shift_stiffness(l0, re, n0),
        }
    }

    /// Pair coefficient of the standard Laplacian (eq. 1): (2d/(λ n0)) w(r), d = 2.
    #[inline(always)]
    pub fn sl_coeff(&self, r: f64) -> f64 {
        4.0 / (self.lambda * self.n0) * weight(r, self.re)
    }

    /// Pair coefficient of the higher-order Laplacian (eq. 15, 2D): (1/n0) 3 r_e / r³.
    /// r is floored at [`R_FLOOR`] l0: the 1/r³ singularity must not turn a close pair (which
    /// the collision step separates) into an unbounded coefficient.
    #[inline(always)]
    pub fn hl_coeff(&self, r: f64) -> f64 {
        if r < self.re && r > 0.0 {
            let r = r.max(self.r_floor);
            self.hl_factor * self.re / (self.n0 * r * r * r)
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∇C_i = (2/n0) Σ w r_ij/r² at the origin of a lattice of spacing l0 displaced by
    /// eps û cos(k·x_j), computed from the weights directly (not from J).
    fn grad_c_of_wave(c: &LatticeConstants, l0: f64, k: Vec2, u: Vec2, eps: f64) -> Vec2 {
        let mut grad = Vec2::zeros();
        for i in -4..=4_i64 {
            for j in -4..=4_i64 {
                if i == 0 && j == 0 {
                    continue;
                }
                let x = Vec2::new(i as f64, j as f64) * l0;
                let rij = x + u * (eps * k.dot(&x).cos()) - u * eps;
                let r = rij.norm();
                grad += weight(r, c.re) / (r * r) * rij;
            }
        }
        grad * (2.0 / c.n0)
    }

    #[test]
    fn the_shift_stiffness_is_the_alternating_columns_wave_measured_by_finite_differences() {
        let l0 = 0.01;
        let c = LatticeConstants::new(l0, 2.1 * l0);
        // The wave displaces the origin by +eps and its x-neighbours by −eps; ∇C then points
        // toward +x by μ eps (central difference: the linearisation, round-off aside).
        let eps = 1e-6 * l0;
        let columns = Vec2::new(std::f64::consts::PI / l0, 0.0);
        let g = |e: f64| grad_c_of_wave(&c, l0, columns, Vec2::x(), e).x;
        let measured = (g(eps) - g(-eps)) / (2.0 * eps);
        assert!(
            (c.shift_stiffness - measured).abs() < 1e-6 * measured,
            "scan {} against finite differences {measured}",
            c.shift_stiffness
        );
        assert!((c.shift_stiffness * l0 * l0 - 4.8228).abs() < 1e-4, "{c:?}");
        // It scales as 1/l0² at a fixed r_e/l0.
        let fine = LatticeConstants::new(l0 / 4.0, 2.1 * l0 / 4.0);
        assert!((fine.shift_stiffness / c.shift_stiffness - 16.0).abs() < 1e-9);
    }

    #[test]
    fn the_wave_matrix_is_the_finite_difference_of_the_shifting_gradient_for_any_wave() {
        // Every entry of M(k), off-diagonal ones included, against ∇C at the origin of a
        // lattice displaced by eps û cos(k·x_j), for waves and polarisations that exercise
        // the along and across parts of J. Also the transverse wave's negative stiffness.
        let l0 = 0.01;
        let c = LatticeConstants::new(l0, 2.1 * l0);
        let pairs = lattice_jacobians(l0, c.re);
        let pi = std::f64::consts::PI / l0;
        let waves = [
            Vec2::new(pi, 0.0),
            Vec2::new(pi, pi),
            Vec2::new(0.5 * pi, 0.3 * pi),
        ];
        let polarisations = [
            Vec2::new(1.0, 0.0),
            Vec2::new(0.0, 1.0),
            Vec2::new(1.0, 1.0).normalize(),
        ];
        let eps = 1e-6 * l0;
        for k in waves {
            let m = shift_wave_matrix(&pairs, c.n0, k);
            for u in polarisations {
                let measured = (grad_c_of_wave(&c, l0, k, u, eps)
                    - grad_c_of_wave(&c, l0, k, u, -eps))
                    / (2.0 * eps);
                let predicted = m * u;
                assert!(
                    (measured - predicted).norm() < 1e-6 * c.shift_stiffness,
                    "k {k:?}, û {u:?}: finite differences {measured:?}, M û {predicted:?}"
                );
            }
        }
        // The alternating columns polarised along y: negative, so a shift amplifies it.
        let across = shift_wave_matrix(&pairs, c.n0, waves[0])[(1, 1)] * l0 * l0;
        assert!((across + 0.437).abs() < 1e-3, "{across}");
    }
}
