//! The MPS weight function and the lattice constants n0 and λ (METHOD.md "Operators").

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
