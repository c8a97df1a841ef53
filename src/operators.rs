//! MPS particle operators of METHOD.md, as per-particle sums over a neighbour list.
//! Differences always use the ordering j − i (r_ij = r_j − r_i, φ_ij = φ_j − φ_i).

use crate::kernel::{weight, LatticeConstants};
use crate::neighbours::NeighbourList;
use crate::particles::Vec2;
use crate::scene::GradientForm;
use nalgebra::Matrix2;

/// The Laplacian model of the PPE and of the viscous term.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Laplacian {
    /// SL, eq. 1: (2d/(λ n0)) Σ φ_ij w_ij.
    Standard(LatticeConstants),
    /// HL, eq. 15 (2D): (1/n0) Σ 3 r_e φ_ij / r³.
    Higher(LatticeConstants),
}

impl Laplacian {
    /// Pair coefficient c(r): ⟨∇²φ⟩_i = Σ c(r_ij) φ_ij.
    #[inline(always)]
    pub fn coeff(&self, r: f64) -> f64 {
        match self {
            Laplacian::Standard(c) => c.sl_coeff(r),
            Laplacian::Higher(c) => c.hl_coeff(r),
        }
    }
    pub fn re(&self) -> f64 {
        match self {
            Laplacian::Standard(c) | Laplacian::Higher(c) => c.re,
        }
    }
}

/// Number density n_i = Σ_{j≠i} w(r_ij) (the sum of [`density_sums`], alone for the tests).
#[cfg(test)]
pub fn number_density(i: usize, pos: &[Vec2], nl: &NeighbourList, re: f64) -> f64 {
    let pi = pos[i];
    nl.of(i)
        .iter()
        .map(|&j| weight((pos[j as usize] - pi).norm(), re))
        .sum()
}

/// Offset of the weighted centroid of the neighbourhood, |Σ w_ij r_ij| / Σ w_ij with the
/// linear weight w = 1 − r/r_e: 0 for a symmetric neighbourhood (however thin), about a third
/// of a spacing for a particle on a free surface. The MPS weight r_e/r − 1 is not used here:
/// it lets one close partner outweigh the whole one-sided neighbourhood, which hid clumped
/// surface pairs (0.29 l0 against 0.48 with the linear weight). Infinite with no neighbour.
#[inline]
#[cfg(test)]
pub fn centroid_offset(i: usize, pos: &[Vec2], nl: &NeighbourList, re: f64) -> f64 {
    let (sum, wsum) = weighted_offset_sum(i, pos, nl, re);
    if wsum > 0.0 {
        sum.norm() / wsum
    } else {
        f64::INFINITY
    }
}

/// (Σ w_ij r_ij, Σ w_ij) with the linear weight w = 1 − r/r_e: the centroid test's sums and
/// the surface normal's direction.
#[inline]
fn weighted_offset_sum(i: usize, pos: &[Vec2], nl: &NeighbourList, re: f64) -> (Vec2, f64) {
    let pi = pos[i];
    let (mut sum, mut wsum) = (Vec2::zeros(), 0.0);
    for &j in nl.of(i) {
        let rij = pos[j as usize] - pi;
        let w = 1.0 - rij.norm() / re;
        if w > 0.0 {
            sum += w * rij;
            wsum += w;
        }
    }
    (sum, wsum)
}

/// Number of neighbours within r_e: unlike n_i it is not inflated by a close pair, so it also
/// finds free-surface particles that have clumped.
#[inline]
pub fn neighbour_count(i: usize, pos: &[Vec2], nl: &NeighbourList, re: f64) -> usize {
    let pi = pos[i];
    nl.of(i)
        .iter()
        .filter(|&&j| (pos[j as usize] - pi).norm_squared() < re * re)
        .count()
}

/// Laplacian of a scalar field at particle i over the neighbours j < `upto` (the operator the
/// PPE assembles row by row; kept as a function for the lattice tests).
#[cfg(test)]
pub fn laplacian_scalar(
    i: usize,
    pos: &[Vec2],
    phi: &[f64],
    nl: &NeighbourList,
    lap: &Laplacian,
    upto: usize,
) -> f64 {
    let pi = pos[i];
    let mut s = 0.0;
    for &j in nl.of(i) {
        let j = j as usize;
        if j < upto {
            s += lap.coeff((pos[j] - pi).norm()) * (phi[j] - phi[i]);
        }
    }
    s
}

/// Laplacian of the velocity at particle i over all neighbours (walls carry their own velocity: no slip).
#[inline]
pub fn laplacian_vector(
    i: usize,
    pos: &[Vec2],
    vel: &[Vec2],
    nl: &NeighbourList,
    lap: &Laplacian,
) -> Vec2 {
    let pi = pos[i];
    let ui = vel[i];
    let mut s = Vec2::zeros();
    for &j in nl.of(i) {
        let j = j as usize;
        s += lap.coeff((pos[j] - pi).norm()) * (vel[j] - ui);
    }
    s
}

/// The HS sum Σ (r_e/r³)(r_ij·u_ij) = −Dn_i/Dt alone, as first written: the lattice tests'
/// reference for [`density_sums`].
#[cfg(test)]
pub fn hs_sum(
    i: usize,
    pos: &[Vec2],
    vel: &[Vec2],
    nl: &NeighbourList,
    re: f64,
    r_floor: f64,
) -> f64 {
    let (pi, ui) = (pos[i], vel[i]);
    let mut s = 0.0;
    for &j in nl.of(i) {
        let rij = pos[j as usize] - pi;
        let r2 = rij.norm_squared();
        if r2 < re * re && r2 > 0.0 {
            let r = r2.sqrt();
            let rf = r.max(r_floor);
            s += re / (rf * rf * r) * rij.dot(&(vel[j as usize] - ui));
        }
    }
    s
}

/// The three sums of [`density_sums`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DensitySums {
    pub number_density: f64,
    pub hs: f64,
    pub centroid_offset: f64,
}

/// What the density stage needs of particle i, from one pass over its neighbours instead of
/// one per sum: the number density n_i (radius `re`); the HS sum Σ (r_e/r³)(r_ij·u_ij) =
/// −Dn_i/Dt (METHOD.md, reconstructed eqs. 5–6; negative for approaching particles; radius
/// `re`) when `HS`; and the centroid offset of the surface test (radius `re_surface`) when
/// `CENTROID`; 0 for a sum not asked for. Each sum takes its terms in the same order as the
/// lattice tests' `number_density` and `centroid_offset`, so the values have the same bits;
/// the distance is computed once per pair, not once per sum.
#[inline]
pub fn density_sums<const HS: bool, const CENTROID: bool>(
    i: usize,
    pos: &[Vec2],
    vel: &[Vec2],
    nl: &NeighbourList,
    re: f64,
    r_floor: f64,
    re_surface: f64,
) -> DensitySums {
    let pi = pos[i];
    let ui = vel[i];
    // −0.0 is where `Iterator::sum` of f64 starts (the sum of no weights is −0.0), 0.0 where
    // the HS loop did.
    let (mut n, mut hs) = (-0.0, 0.0);
    let (mut offset, mut wsum) = (Vec2::zeros(), 0.0);
    for &j in nl.of(i) {
        let j = j as usize;
        let rij = pos[j] - pi;
        let r2 = rij.norm_squared();
        let r = r2.sqrt();
        n += weight(r, re);
        if HS && r2 < re * re && r2 > 0.0 {
            // r_ij·u_ij/r³ = (e_ij·u_ij)/r²: the distance floor applies to the 1/r² factor.
            let rf = r.max(r_floor);
            hs += re / (rf * rf * r) * rij.dot(&(vel[j] - ui));
        }
        let w = 1.0 - r / re_surface;
        if CENTROID && w > 0.0 {
            offset += w * rij;
            wsum += w;
        }
    }
    DensitySums {
        number_density: n,
        hs,
        centroid_offset: if !CENTROID {
            0.0
        } else if wsum > 0.0 {
            offset.norm() / wsum
        } else {
            f64::INFINITY
        },
    }
}

/// p̂_i: the minimum pressure over i and its pressure-carrying neighbours within r_e.
#[inline]
pub fn min_pressure(
    i: usize,
    pos: &[Vec2],
    p: &[f64],
    nl: &NeighbourList,
    re: f64,
    upto: usize,
) -> f64 {
    let pi = pos[i];
    let mut m = p[i];
    for &j in nl.of(i) {
        let j = j as usize;
        if j < upto && (pos[j] - pi).norm_squared() < re * re {
            m = m.min(p[j]);
        }
    }
    m
}

/// Pressure gradient at particle i: (d/n0) Σ B_ij r_ij w_ij / r², d = 2, with the bracket B_ij of
/// the chosen form (METHOD.md "CMPS pressure gradient"). `p_min` holds p̂ for every
/// pressure-carrying particle (needed by the forms that use it).
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn pressure_gradient(
    i: usize,
    pos: &[Vec2],
    p: &[f64],
    p_min: &[f64],
    nl: &NeighbourList,
    c: &LatticeConstants,
    form: GradientForm,
    upto: usize,
) -> Vec2 {
    gradient_sums::<false>(i, pos, p, own_min(p_min, i, form), p_min, nl, c, form, upto).0
}

/// p̂_i from `p_min` where the form reads it (the symmetric form passes no p̂ at all).
#[inline(always)]
fn own_min(p_min: &[f64], i: usize, form: GradientForm) -> f64 {
    match form {
        GradientForm::Symmetric => 0.0,
        _ => p_min[i],
    }
}

/// Whether the form's bracket reads p̂ of the particle alone (not of its neighbours): then
/// p̂_i can be found in the same visit of the neighbourhood as the gradient
/// ([`gradient_with_own_min`]) instead of in a sweep over every particle first.
pub fn reads_only_own_min(form: GradientForm) -> bool {
    matches!(
        form,
        GradientForm::Koshizuka | GradientForm::SymmetricMinusMin
    )
}

/// The pressure gradient at i (with GC when `corrected`) for a form that reads p̂_i alone
/// ([`reads_only_own_min`]): p̂_i by [`min_pressure`] over the same neighbourhood, then the
/// gradient; the same bits as a p̂ sweep followed by [`pressure_gradient`] or
/// [`corrected_pressure_gradient`].
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn gradient_with_own_min(
    i: usize,
    pos: &[Vec2],
    p: &[f64],
    nl: &NeighbourList,
    c: &LatticeConstants,
    form: GradientForm,
    upto: usize,
    corrected: bool,
) -> Vec2 {
    assert!(
        reads_only_own_min(form),
        "gradient_with_own_min: the {form:?} form reads more than p̂ of the particle"
    );
    let p_hat = min_pressure(i, pos, p, nl, c.re, upto);
    if corrected {
        let (g, m) = gradient_sums::<true>(i, pos, p, p_hat, &[], nl, c, form, upto);
        corrected_gradient(&m, g)
    } else {
        gradient_sums::<false>(i, pos, p, p_hat, &[], nl, c, form, upto).0
    }
}

/// The pressure gradient with GC (Khayyer & Gotoh 2011): [`pressure_gradient`] and its moment
/// matrix from one pass over the neighbours, then [`corrected_gradient`].
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn corrected_pressure_gradient(
    i: usize,
    pos: &[Vec2],
    p: &[f64],
    p_min: &[f64],
    nl: &NeighbourList,
    c: &LatticeConstants,
    form: GradientForm,
    upto: usize,
) -> Vec2 {
    let (g, m) =
        gradient_sums::<true>(i, pos, p, own_min(p_min, i, form), p_min, nl, c, form, upto);
    corrected_gradient(&m, g)
}

/// One pass over the pressure-carrying neighbours j < `upto`: the gradient (2/n0) Σ B_ij w r_ij
/// / r² and, when `MOMENT`, its moment matrix M_i = (2/n0) Σ w_ij r_ij⊗r_ij / r² (the
/// identity for a full lattice neighbourhood; zero otherwise). `p_hat_i` is p̂_i; `p_min`
/// holds p̂_j for the CMPS form, the only one that reads the neighbours'.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn gradient_sums<const MOMENT: bool>(
    i: usize,
    pos: &[Vec2],
    p: &[f64],
    p_hat_i: f64,
    p_min: &[f64],
    nl: &NeighbourList,
    c: &LatticeConstants,
    form: GradientForm,
    upto: usize,
) -> (Vec2, Matrix2<f64>) {
    let pi = pos[i];
    let mut g = Vec2::zeros();
    let mut m = Matrix2::zeros();
    for &j in nl.of(i) {
        let j = j as usize;
        if j >= upto {
            continue;
        }
        let rij = pos[j] - pi;
        let r2 = rij.norm_squared();
        let w = weight(r2.sqrt(), c.re);
        if w == 0.0 {
            continue;
        }
        let b = match form {
            GradientForm::Symmetric => p[i] + p[j],
            GradientForm::Koshizuka => p[j] - p_hat_i,
            GradientForm::SymmetricMinusMin => p[i] + p[j] - 2.0 * p_hat_i,
            GradientForm::Cmps => p[i] + p[j] - p_hat_i - p_min[j],
        };
        g += (b * w / r2) * rij;
        if MOMENT {
            m += (w / r2) * rij * rij.transpose();
        }
    }
    (g * (2.0 / c.n0), m * (2.0 / c.n0))
}

/// The moment matrix M_i alone (the lattice tests).
#[cfg(test)]
fn gradient_moment(
    i: usize,
    pos: &[Vec2],
    nl: &NeighbourList,
    c: &LatticeConstants,
    upto: usize,
) -> Matrix2<f64> {
    let zeros = vec![0.0; upto];
    gradient_sums::<true>(
        i,
        pos,
        &zeros,
        0.0,
        &[],
        nl,
        c,
        GradientForm::Symmetric,
        upto,
    )
    .1
}

/// Smallest eigenvalue of M_i below which the gradient correction falls back to the plain
/// gradient: a flat top row measures 0.5, a single-row sheet or a lone pair 0.
pub const GC_MIN_EIGENVALUE: f64 = 0.2;

/// GC (Khayyer & Gotoh 2011): M_i⁻¹ g, or `g` itself where M_i is ill-conditioned.
#[inline]
pub fn corrected_gradient(m: &Matrix2<f64>, g: Vec2) -> Vec2 {
    // M is symmetric: its smallest eigenvalue in closed form.
    let (a, b, d) = (m[(0, 0)], m[(0, 1)], m[(1, 1)]);
    let half_trace = 0.5 * (a + d);
    let det = a * d - b * b;
    let lambda_min = half_trace - (half_trace * half_trace - det).max(0.0).sqrt();
    if lambda_min < GC_MIN_EIGENVALUE {
        return g;
    }
    Vec2::new(d * g.x - b * g.y, a * g.y - b * g.x) / det
}

/// Outward unit normal at a free-surface particle: minus the direction of Σ w_ij r_ij (the
/// neighbourhood lies inward) with the linear weight of the centroid test; zero with no
/// neighbour or a symmetric neighbourhood.
#[inline]
pub fn surface_normal(i: usize, pos: &[Vec2], nl: &NeighbourList, re: f64) -> Vec2 {
    let (sum, _) = weighted_offset_sum(i, pos, nl, re);
    let n = sum.norm();
    if n > 0.0 {
        -sum / n
    } else {
        Vec2::zeros()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbours;

    const L0: f64 = 0.01;

    /// A (2m+1)² lattice; the centre particle has a full neighbourhood.
    fn lattice(m: i64) -> (Vec<Vec2>, usize) {
        let mut pos = Vec::new();
        let mut centre = 0;
        for j in -m..=m {
            for i in -m..=m {
                if i == 0 && j == 0 {
                    centre = pos.len();
                }
                pos.push(Vec2::new(i as f64 * L0, j as f64 * L0));
            }
        }
        (pos, centre)
    }

    fn bulk(pos: &[Vec2], re: f64) -> Vec<usize> {
        // Particles whose full neighbourhood lies inside the lattice.
        let edge = pos.iter().map(|p| p.x.abs()).fold(0.0, f64::max);
        (0..pos.len())
            .filter(|&k| pos[k].x.abs() + re < edge + 1e-12 && pos[k].y.abs() + re < edge + 1e-12)
            .collect()
    }

    #[test]
    fn number_density_equals_n0_in_the_bulk() {
        for re_l in [2.1, 3.1, 4.0] {
            let re = re_l * L0;
            let c = LatticeConstants::new(L0, re);
            let (pos, centre) = lattice(6);
            let nl = neighbours::build(&pos, pos.len(), re).unwrap();
            let n = number_density(centre, &pos, &nl, re);
            assert!(
                (n - c.n0).abs() < 1e-12 * c.n0,
                "re {re_l}: {n} vs {}",
                c.n0
            );
        }
    }

    #[test]
    fn standard_laplacian_is_exact_for_x_squared() {
        for re_l in [2.1, 3.1, 4.0] {
            let re = re_l * L0;
            let c = LatticeConstants::new(L0, re);
            let (pos, _) = lattice(7);
            let phi: Vec<f64> = pos.iter().map(|p| p.x * p.x).collect();
            let nl = neighbours::build(&pos, pos.len(), re).unwrap();
            for i in bulk(&pos, re) {
                let v = laplacian_scalar(i, &pos, &phi, &nl, &Laplacian::Standard(c), pos.len());
                assert!((v - 2.0).abs() < 1e-9, "re {re_l}: SL(x²) = {v}");
            }
        }
    }

    #[test]
    fn higher_laplacian_matches_the_lattice_values_of_method_md() {
        // METHOD.md: HL applied to x² on a perfect lattice gives 4.25, 3.71, 3.35 (not 2).
        // r_e = 4 l0 exactly puts lattice points on the cut-off, where HL's kernel 3r_e/r³ jumps
        // and round-off decides inclusion (3.35 excluded, 3.52 included): test just below it.
        for (re_l, want) in [(2.1, 4.25), (3.1, 3.71), (3.999, 3.35)] {
            let re = re_l * L0;
            let c = LatticeConstants::new(L0, re);
            let (pos, _) = lattice(7);
            let phi: Vec<f64> = pos.iter().map(|p| p.x * p.x + 3.0 * p.y).collect();
            let nl = neighbours::build(&pos, pos.len(), re).unwrap();
            for i in bulk(&pos, re) {
                let v = laplacian_scalar(i, &pos, &phi, &nl, &Laplacian::Higher(c), pos.len());
                // The table quotes two decimals.
                assert!(
                    (v - want).abs() < 0.006,
                    "re {re_l}: HL(x²) = {v}, METHOD.md {want}"
                );
            }
        }
    }

    #[test]
    fn gradient_is_exact_for_linear_fields_in_the_bulk() {
        let (a, b) = (3.0, -7.5);
        // Radii off the lattice distances (see the HL test): 4.0 would be decided by round-off.
        for re_l in [2.1, 3.1, 3.9] {
            let re = re_l * L0;
            let c = LatticeConstants::new(L0, re);
            let (pos, _) = lattice(10);
            let n = pos.len();
            let p: Vec<f64> = pos.iter().map(|q| 100.0 + a * q.x + b * q.y).collect();
            let nl = neighbours::build(&pos, n, re).unwrap();
            let pmin: Vec<f64> = (0..n)
                .map(|i| min_pressure(i, &pos, &p, &nl, re, n))
                .collect();
            // p̂ of a bulk particle needs its neighbours' p̂ to be bulk values too (CMPS form).
            for i in bulk(&pos, 2.0 * re) {
                for form in [
                    GradientForm::Symmetric,
                    GradientForm::Koshizuka,
                    GradientForm::SymmetricMinusMin,
                ] {
                    let g = pressure_gradient(i, &pos, &p, &pmin, &nl, &c, form, n);
                    assert!(
                        (g.x - a).abs() < 1e-8 && (g.y - b).abs() < 1e-8,
                        "{form:?} re {re_l}: {g:?}"
                    );
                }
                // METHOD.md's caution: the printed CMPS form vanishes for linear p in the bulk.
                let g = pressure_gradient(i, &pos, &p, &pmin, &nl, &c, GradientForm::Cmps, n);
                assert!(
                    g.norm() < 1e-8,
                    "CMPS as printed, re {re_l}, particle {i} at {:?}: {g:?}",
                    pos[i]
                );
            }
        }
    }

    #[test]
    fn corrected_gradient_is_exact_for_linear_fields_on_jittered_and_one_sided_neighbourhoods() {
        // Jittered block cut at y = 0 (a free top): the plain gradient is off at the top rows
        // and under jitter, GC is exact for linear p wherever it applies.
        let (a, b) = (3.0, -7.5);
        let re = 2.1 * L0;
        let c = LatticeConstants::new(L0, re);
        let (mut pos, _) = lattice(8);
        pos.retain(|q| q.y <= 1e-12);
        let mut s = 11u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for q in pos.iter_mut() {
            *q += Vec2::new(rnd(), rnd()) * 0.3 * L0;
        }
        let n = pos.len();
        let p: Vec<f64> = pos.iter().map(|q| 100.0 + a * q.x + b * q.y).collect();
        let nl = neighbours::build(&pos, n, re).unwrap();
        let (mut worst_plain, mut worst_gc, mut corrected_top) = (0.0f64, 0.0f64, 0);
        for i in 0..n {
            if pos[i].x.abs() > 5.0 * L0 {
                continue; // keep the side edges out
            }
            // The bracket p_j − p_i (the symmetric form of p − p_i, which is 0 at i).
            let pi: Vec<f64> = p.iter().map(|v| v - p[i]).collect();
            let g = pressure_gradient(i, &pos, &pi, &[], &nl, &c, GradientForm::Symmetric, n);
            let m = gradient_moment(i, &pos, &nl, &c, n);
            let gc = corrected_gradient(&m, g);
            let err = |v: Vec2| ((v.x - a).powi(2) + (v.y - b).powi(2)).sqrt();
            worst_plain = worst_plain.max(err(g));
            if gc != g {
                worst_gc = worst_gc.max(err(gc));
                if pos[i].y > -0.5 * L0 {
                    corrected_top += 1;
                }
            }
        }
        assert!(
            corrected_top >= 5,
            "GC applied to {corrected_top} top-row particles"
        );
        assert!(worst_gc < 1e-9, "GC error {worst_gc}");
        assert!(
            worst_plain > 0.3 * b.abs(),
            "plain error only {worst_plain}"
        );
    }

    #[test]
    fn gradient_correction_falls_back_on_a_single_row() {
        let re = 2.1 * L0;
        let c = LatticeConstants::new(L0, re);
        let pos: Vec<Vec2> = (0..7).map(|k| Vec2::new(k as f64 * L0, 0.0)).collect();
        let nl = neighbours::build(&pos, pos.len(), re).unwrap();
        let m = gradient_moment(3, &pos, &nl, &c, pos.len());
        let g = Vec2::new(1.0, 2.0);
        assert_eq!(corrected_gradient(&m, g), g);
        // On a full lattice M is the identity.
        let (pos, centre) = lattice(4);
        let nl = neighbours::build(&pos, pos.len(), re).unwrap();
        let m = gradient_moment(centre, &pos, &nl, &c, pos.len());
        assert!((m - Matrix2::identity()).norm() < 1e-12, "{m}");
    }

    #[test]
    fn hs_source_vanishes_for_rigid_motion_and_is_negative_under_compression() {
        let re = 2.1 * L0;
        let (pos, centre) = lattice(5);
        let nl = neighbours::build(&pos, pos.len(), re).unwrap();
        let translate: Vec<Vec2> = pos.iter().map(|_| Vec2::new(0.7, -0.3)).collect();
        // Rigid rotation about an arbitrary point: u = ω × (r − c).
        let (w, cen) = (2.5, Vec2::new(0.013, -0.021));
        let rotate: Vec<Vec2> = pos
            .iter()
            .map(|p| w * Vec2::new(-(p.y - cen.y), p.x - cen.x))
            .collect();
        for i in 0..pos.len() {
            assert!(hs_sum(i, &pos, &translate, &nl, re, 0.5 * L0).abs() < 1e-9);
            assert!(hs_sum(i, &pos, &rotate, &nl, re, 0.5 * L0).abs() < 1e-9);
        }
        // Uniform compression u = −ε r: approaching pairs, Dn/Dt > 0, HS sum < 0.
        let squeeze: Vec<Vec2> = pos.iter().map(|p| -0.1 * p).collect();
        let s = hs_sum(centre, &pos, &squeeze, &nl, re, 0.5 * L0);
        assert!(s < 0.0, "compression gives {s}");
        // And it equals −Dn/Dt by finite differences of n along the flow.
        let h = 1e-7;
        let moved: Vec<Vec2> = pos.iter().zip(&squeeze).map(|(p, u)| p + h * u).collect();
        let dn =
            (number_density(centre, &moved, &nl, re) - number_density(centre, &pos, &nl, re)) / h;
        assert!((s + dn).abs() < 1e-4 * dn.abs(), "HS {s} vs −Dn/Dt {}", -dn);
    }

    /// The fused pass of the density stage gives the bits of the three sums computed alone
    /// (the tests' references), on a jittered lattice with moving particles, at equal and at
    /// different radii, whichever sums it is asked for, and on a lone particle.
    #[test]
    fn the_fused_density_sums_are_the_separate_ones() {
        let (mut pos, _) = lattice(6);
        let mut state = 12345u64;
        let mut jitter = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.3 * L0
        };
        for p in pos.iter_mut() {
            *p += Vec2::new(jitter(), jitter());
        }
        let vel: Vec<Vec2> = pos
            .iter()
            .map(|_| Vec2::new(jitter(), jitter()) / L0)
            .collect();
        for (re_l, re_s_l) in [(2.1, 2.1), (2.1, 3.1), (3.1, 2.1)] {
            let (re, re_s) = (re_l * L0, re_s_l * L0);
            let nl = neighbours::build(&pos, pos.len(), re.max(re_s) + 0.3 * L0).unwrap();
            for i in 0..pos.len() {
                let fused = density_sums::<true, true>(i, &pos, &vel, &nl, re, 0.5 * L0, re_s);
                let alone = density_sums::<false, false>(i, &pos, &vel, &nl, re, 0.5 * L0, re_s);
                assert_eq!(
                    alone.number_density.to_bits(),
                    fused.number_density.to_bits()
                );
                assert_eq!((alone.hs, alone.centroid_offset), (0.0, 0.0));
                let n = number_density(i, &pos, &nl, re);
                let offset = centroid_offset(i, &pos, &nl, re_s);
                assert_eq!(fused.number_density.to_bits(), n.to_bits());
                assert_eq!(fused.centroid_offset.to_bits(), offset.to_bits());
                let hs = hs_sum(i, &pos, &vel, &nl, re, 0.5 * L0);
                assert_eq!(fused.hs.to_bits(), hs.to_bits());
                let hs_only = density_sums::<true, false>(i, &pos, &vel, &nl, re, 0.5 * L0, re_s);
                assert_eq!(hs_only.hs.to_bits(), hs.to_bits());
            }
        }
        // A lone particle (a spray droplet): no neighbours, the same −0.0 density as the
        // separate sum, an infinite centroid offset, no HS term.
        let mut spray = pos.clone();
        spray.push(Vec2::new(1.0, 1.0));
        let lone = spray.len() - 1;
        let vel: Vec<Vec2> = spray.iter().map(|_| Vec2::new(0.1, 0.0)).collect();
        let nl = neighbours::build(&spray, spray.len(), 2.4 * L0).unwrap();
        assert!(nl.of(lone).is_empty());
        let fused =
            density_sums::<true, true>(lone, &spray, &vel, &nl, 2.1 * L0, 0.5 * L0, 2.1 * L0);
        let n = number_density(lone, &spray, &nl, 2.1 * L0);
        assert_eq!(fused.number_density.to_bits(), n.to_bits());
        assert_eq!(
            fused.hs.to_bits(),
            hs_sum(lone, &spray, &vel, &nl, 2.1 * L0, 0.5 * L0).to_bits()
        );
        assert_eq!(fused.centroid_offset, f64::INFINITY);
    }

    /// The 13 × 13 lattice jittered by up to ±0.15 l0 and random pressures in [0, 1000) Pa,
    /// from a fixed seed.
    fn jittered_with_pressures(seed: u64) -> (Vec<Vec2>, Vec<f64>) {
        let (mut pos, _) = lattice(6);
        let mut s = seed;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for p in pos.iter_mut() {
            *p += Vec2::new(rnd() - 0.5, rnd() - 0.5) * 0.3 * L0;
        }
        let p = (0..pos.len()).map(|_| 1000.0 * rnd()).collect();
        (pos, p)
    }

    #[test]
    fn symmetric_pressure_forces_conserve_momentum() {
        // Jittered particles, random pressures: Σ_i ∇p_i (unit volumes) vanishes to round-off
        // for the antisymmetric pair forces (symmetric and CMPS forms), not for Koshizuka's.
        let re = 2.1 * L0;
        let c = LatticeConstants::new(L0, re);
        let (pos, p) = jittered_with_pressures(7);
        let n = pos.len();
        let nl = neighbours::build(&pos, n, re).unwrap();
        let pmin: Vec<f64> = (0..n)
            .map(|i| min_pressure(i, &pos, &p, &nl, re, n))
            .collect();
        let total = |form| {
            (0..n)
                .map(|i| pressure_gradient(i, &pos, &p, &pmin, &nl, &c, form, n))
                .fold(Vec2::zeros(), |a, b| a + b)
        };
        let scale = (0..n)
            .map(|i| {
                pressure_gradient(i, &pos, &p, &pmin, &nl, &c, GradientForm::Symmetric, n).norm()
            })
            .sum::<f64>();
        for form in [GradientForm::Symmetric, GradientForm::Cmps] {
            let t = total(form);
            assert!(
                t.norm() < 1e-12 * scale,
                "{form:?}: Σ∇p = {t:?} (scale {scale})"
            );
        }
        let t = total(GradientForm::Koshizuka);
        assert!(
            t.norm() > 1e-6 * scale,
            "Koshizuka's form is not expected to conserve: {t:?}"
        );
    }

    #[test]
    fn the_gradient_with_its_own_min_has_the_bits_of_the_sweep_first() {
        // Jittered particles, random pressures, the first 100 carrying pressure (the rest
        // stand for dummies): for both forms that read p̂_i alone, with and without GC, the
        // corrector's one-visit gradient equals the p̂ sweep followed by the gradient, bit for
        // bit, and the gradients are not trivially zero.
        let re = 2.1 * L0;
        let c = LatticeConstants::new(L0, re);
        let (pos, p) = jittered_with_pressures(11);
        let n = pos.len();
        let np = 100;
        let nl = neighbours::build(&pos, n, re + 0.3 * L0).unwrap();
        let pmin: Vec<f64> = (0..np)
            .map(|i| min_pressure(i, &pos, &p, &nl, re, np))
            .collect();
        for form in [GradientForm::Koshizuka, GradientForm::SymmetricMinusMin] {
            assert!(reads_only_own_min(form));
            for corrected in [false, true] {
                let mut nonzero = 0;
                for i in 0..np {
                    let swept = if corrected {
                        corrected_pressure_gradient(i, &pos, &p, &pmin, &nl, &c, form, np)
                    } else {
                        pressure_gradient(i, &pos, &p, &pmin, &nl, &c, form, np)
                    };
                    let one = gradient_with_own_min(i, &pos, &p, &nl, &c, form, np, corrected);
                    assert_eq!(
                        (one.x.to_bits(), one.y.to_bits()),
                        (swept.x.to_bits(), swept.y.to_bits()),
                        "{form:?}, GC {corrected}, particle {i}"
                    );
                    nonzero += (swept.norm() > 0.0) as usize;
                }
                assert!(nonzero > np / 2, "{form:?}: {nonzero} nonzero gradients");
            }
        }
        assert!(!reads_only_own_min(GradientForm::Cmps));
        assert!(!reads_only_own_min(GradientForm::Symmetric));
    }
}

#[cfg(test)]
mod surface_tests {
    //! The free-surface tests on a jittered fluid block with a free top (30 columns, 16 rows,
    //! positions jittered uniformly by up to ±0.2 l0 with a fixed seed).
    use super::*;
    use crate::neighbours;

    const L0: f64 = 0.01;

    /// Row index (0 = top) and position of each particle.
    fn block(jitter: f64, seed: u64) -> Vec<(i64, Vec2)> {
        let mut s = seed;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0
        };
        let mut out = Vec::new();
        for row in 0..16 {
            for col in 0..30 {
                let p = Vec2::new(
                    (col as f64 + jitter * rnd()) * L0,
                    (-row as f64 + jitter * rnd()) * L0,
                );
                out.push((row, p));
            }
        }
        out
    }

    /// Whether each particle away from the block's sides is flagged, by row.
    fn flagged(
        test: impl Fn(usize, &[Vec2], &NeighbourList) -> bool,
        jitter: f64,
        seed: u64,
    ) -> Vec<(i64, bool)> {
        let b = block(jitter, seed);
        let pos: Vec<Vec2> = b.iter().map(|(_, p)| *p).collect();
        let nl = neighbours::build(&pos, pos.len(), 3.2 * L0).unwrap();
        (0..pos.len())
            .filter(|&i| pos[i].x > 5.0 * L0 && pos[i].x < 24.0 * L0 && b[i].0 < 12)
            .map(|i| (b[i].0, test(i, &pos, &nl)))
            .collect()
    }

    fn centroid_test(i: usize, pos: &[Vec2], nl: &NeighbourList) -> bool {
        centroid_offset(i, pos, nl, 2.1 * L0) > 0.3 * L0
    }

    fn density_test(i: usize, pos: &[Vec2], nl: &NeighbourList) -> bool {
        let c = LatticeConstants::new(L0, 2.1 * L0);
        number_density(i, pos, nl, c.re) < 0.9 * c.n0
            || (neighbour_count(i, pos, nl, c.re) as f64) < 0.8 * c.count as f64
    }

    #[test]
    fn the_centroid_test_flags_the_top_row_and_never_the_second_row_or_the_bulk() {
        for seed in 1..=8 {
            for (row, f) in flagged(centroid_test, 0.2, seed) {
                if row == 0 {
                    assert!(f, "seed {seed}: a top-row particle is not flagged");
                } else {
                    assert!(!f, "seed {seed}: a particle of row {row} is flagged");
                }
            }
        }
    }

    #[test]
    fn the_density_test_makes_holes_in_a_jittered_bulk() {
        // What the centroid test fixes: the n*-based test flags bulk particles of the same
        // jittered block (p = 0 holes several rows deep).
        let holes: usize = (1..=8)
            .map(|seed| {
                flagged(density_test, 0.2, seed)
                    .iter()
                    .filter(|(row, f)| *row >= 3 && *f)
                    .count()
            })
            .sum();
        assert!(holes > 0, "the old test made no hole");
    }

    #[test]
    fn a_clumped_surface_pair_is_flagged() {
        // Two top-row particles pushed to 0.3 l0 apart: their n is inflated by the pair, yet
        // the neighbourhood stays one-sided.
        let mut pos: Vec<Vec2> = block(0.0, 1).into_iter().map(|(_, p)| p).collect();
        let (a, b) = (15, 16); // top row, columns 15 and 16
        pos[a].x = 15.35 * L0;
        pos[b].x = 15.65 * L0;
        let nl = neighbours::build(&pos, pos.len(), 3.2 * L0).unwrap();
        assert!(centroid_test(a, &pos, &nl) && centroid_test(b, &pos, &nl));
        // An isolated particle (no neighbour) is free surface too.
        let lone = vec![Vec2::zeros(), Vec2::new(10.0, 0.0)];
        let nl = neighbours::build(&lone, 2, 2.1 * L0).unwrap();
        assert!(centroid_offset(0, &lone, &nl, 2.1 * L0).is_infinite());
    }
}
