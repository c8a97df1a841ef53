//! Time-series measures shared by the accuracy study and the physics tests: moving average,
//! oscillation period (spectral peak, zero crossings), damped-sine fit (period and decay rate).

use std::f64::consts::PI;

/// Arithmetic mean; 0 for an empty slice.
pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// Moving average over `w` samples (centred, shortened at the ends).
pub fn smooth(v: &[f64], w: usize) -> Vec<f64> {
    (0..v.len())
        .map(|i| {
            let lo = i.saturating_sub(w / 2);
            let hi = (i + w / 2 + 1).min(v.len());
            mean(&v[lo..hi])
        })
        .collect()
}

/// Period of the dominant oscillation of `y(t)` after `after`: the peak of
/// |Σ (y − ȳ) e^{−iωt}| over 4001 values of ω in [ω_lo, ω_hi]. Unlike zero-crossing counts, a
/// missed or doubled crossing (particle-scale jitter, a beat with higher modes) does not bias
/// it. `None` with fewer than two samples after `after` or an empty band.
pub fn dominant_period(
    t: &[f64],
    y: &[f64],
    after: f64,
    omega_lo: f64,
    omega_hi: f64,
) -> Option<f64> {
    let idx: Vec<usize> = (0..t.len().min(y.len()))
        .filter(|&k| t[k] >= after)
        .collect();
    if idx.len() < 2 || !(omega_lo > 0.0 && omega_hi > omega_lo) {
        return None;
    }
    let m = mean(&idx.iter().map(|&k| y[k]).collect::<Vec<_>>());
    let power = |w: f64| {
        let (mut c, mut s) = (0.0, 0.0);
        for &k in &idx {
            c += (y[k] - m) * (w * t[k]).cos();
            s += (y[k] - m) * (w * t[k]).sin();
        }
        c * c + s * s
    };
    let n = 4000;
    let best = (0..=n)
        .map(|k| omega_lo + (omega_hi - omega_lo) * k as f64 / n as f64)
        .max_by(|a, b| power(*a).total_cmp(&power(*b)))?;
    Some(2.0 * PI / best)
}

/// Period from the mean spacing of upward zero crossings (about the mean) after `after`,
/// linearly interpolated; with the number of crossings. `None` with fewer than two crossings.
pub fn period_from_crossings(t: &[f64], y: &[f64], after: f64) -> Option<(f64, usize)> {
    let idx: Vec<usize> = (0..t.len().min(y.len()))
        .filter(|&k| t[k] >= after)
        .collect();
    let m = mean(&idx.iter().map(|&k| y[k]).collect::<Vec<_>>());
    let mut c = Vec::new();
    for w in idx.windows(2) {
        let (a, b) = (y[w[0]] - m, y[w[1]] - m);
        if a < 0.0 && b >= 0.0 {
            c.push(t[w[0]] + (t[w[1]] - t[w[0]]) * (-a) / (b - a));
        }
    }
    let n = c.len();
    (n >= 2).then(|| ((c[n - 1] - c[0]) / (n - 1) as f64, n))
}

/// A damped sine fitted to a record: y(t) ≈ c + A e^{−σ t'} cos(ω t' − φ), t' = t − t0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DampedSine {
    /// 2π/ω [s].
    pub period: f64,
    /// Angular frequency ω [rad/s].
    pub omega: f64,
    /// Decay rate σ of the amplitude [1/s] (negative: growing).
    pub decay: f64,
    /// Amplitude A at t0.
    pub amplitude: f64,
    /// Phase φ [rad] at t0, in (−π, π].
    pub phase: f64,
    /// Offset c.
    pub offset: f64,
    /// Time of the first sample fitted [s].
    pub t0: f64,
    /// Periods the fitted record covers, (t_last − t0)/period.
    pub periods: f64,
    /// RMS of the residual over the amplitude A.
    pub rms_rel: f64,
    /// Samples fitted.
    pub samples: usize,
}

impl DampedSine {
    /// The fitted curve at time t.
    pub fn eval(&self, t: f64) -> f64 {
        let tp = t - self.t0;
        self.offset
            + self.amplitude * (-self.decay * tp).exp() * (self.omega * tp - self.phase).cos()
    }
}

/// Fewest samples [`fit_damped_sine`] fits (five parameters, and some to spare).
pub const DAMPED_SINE_MIN_SAMPLES: usize = 12;

/// The variable-projection residual of the damped-sine model: for fixed (ω, σ) the model
/// c + e^{−σt'}(a cos ωt' + b sin ωt') is linear in (c, a, b), solved by least squares (3 × 3
/// normal equations); the residual Σ (y − fit)² is summed in a second pass (not as
/// yᵀy − βᵀAᵀy, which cancels to nothing on a clean signal and would stop the refinement
/// near 1e-8 in the parameters).
struct Residual<'a> {
    tp: &'a [f64],
    y: &'a [f64],
    /// Bounds of the search: ω in (ω_lo, ω_hi), |σ| ≤ σ_abs.
    omega_lo: f64,
    omega_hi: f64,
    sigma_abs: f64,
}

impl Residual<'_> {
    /// (c, a, b) and the residual sum of squares; None outside the bounds or when singular.
    fn solve(&self, omega: f64, sigma: f64) -> Option<([f64; 3], f64)> {
        if !(omega > self.omega_lo && omega < self.omega_hi && sigma.abs() <= self.sigma_abs) {
            return None;
        }
        let basis: Vec<(f64, f64)> = self
            .tp
            .iter()
            .map(|&t| {
                let e = (-sigma * t).exp();
                let (s, c) = (omega * t).sin_cos();
                (e * c, e * s)
            })
            .collect();
        let mut ata = nalgebra::Matrix3::<f64>::zeros();
        let mut aty = nalgebra::Vector3::<f64>::zeros();
        for (&(fc, fs), &y) in basis.iter().zip(self.y) {
            let f = nalgebra::Vector3::new(1.0, fc, fs);
            ata += f * f.transpose();
            aty += f * y;
        }
        let beta = ata.cholesky()?.solve(&aty);
        let rss = basis
            .iter()
            .zip(self.y)
            .map(|(&(fc, fs), &y)| (y - beta[0] - beta[1] * fc - beta[2] * fs).powi(2))
            .sum::<f64>();
        rss.is_finite()
            .then_some(([beta[0], beta[1], beta[2]], rss))
    }
    fn rss(&self, p: [f64; 2]) -> f64 {
        self.solve(p[0], p[1]).map_or(f64::INFINITY, |r| r.1)
    }
}

/// Nelder–Mead minimisation of `f` over two parameters from `start` with initial steps
/// `step`; stops when the simplex is smaller than `tol` times the initial steps in both
/// parameters (or after `max_iter` iterations).
fn nelder_mead(
    f: impl Fn([f64; 2]) -> f64,
    start: [f64; 2],
    step: [f64; 2],
    tol: f64,
    max_iter: usize,
) -> [f64; 2] {
    let mut simplex = [
        start,
        [start[0] + step[0], start[1]],
        [start[0], start[1] + step[1]],
    ];
    let mut fv = simplex.map(&f);
    let lerp =
        |a: [f64; 2], b: [f64; 2], s: f64| [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])];
    for _ in 0..max_iter {
        // Order best, middle, worst.
        let mut idx = [0, 1, 2];
        idx.sort_by(|&i, &j| fv[i].total_cmp(&fv[j]));
        simplex = idx.map(|i| simplex[i]);
        fv = idx.map(|i| fv[i]);
        let size = (0..2).fold(0.0f64, |m, d| {
            m.max(
                (simplex[1][d] - simplex[0][d])
                    .abs()
                    .max((simplex[2][d] - simplex[0][d]).abs())
                    / step[d].abs(),
            )
        });
        if size < tol {
            break;
        }
        let centroid = lerp(simplex[0], simplex[1], 0.5);
        let reflected = lerp(centroid, simplex[2], -1.0);
        let fr = f(reflected);
        if fr < fv[0] {
            let expanded = lerp(centroid, simplex[2], -2.0);
            let fe = f(expanded);
            (simplex[2], fv[2]) = if fe < fr {
                (expanded, fe)
            } else {
                (reflected, fr)
            };
        } else if fr < fv[1] {
            (simplex[2], fv[2]) = (reflected, fr);
        } else {
            // Contract towards the better of the worst and the reflected point.
            let (towards, ft) = if fr < fv[2] {
                (reflected, fr)
            } else {
                (simplex[2], fv[2])
            };
            let contracted = lerp(centroid, towards, 0.5);
            let fc = f(contracted);
            if fc < ft {
                (simplex[2], fv[2]) = (contracted, fc);
            } else {
                for k in 1..3 {
                    simplex[k] = lerp(simplex[0], simplex[k], 0.5);
                    fv[k] = f(simplex[k]);
                }
            }
        }
    }
    let best = (0..3).min_by(|&i, &j| fv[i].total_cmp(&fv[j])).unwrap_or(0);
    simplex[best]
}

/// Least-squares fit of a damped sine y(t) ≈ c + e^{−σ t'} (a cos ωt' + b sin ωt') to the
/// samples with t ≥ `after` (t' = t − t0, t0 the first such sample's time), near the angular
/// frequency `omega_guess`.
///
/// Method (variable projection): for fixed (ω, σ) the model is linear in (c, a, b), which least
/// squares gives exactly; what is left is the residual as a function of (ω, σ) alone. A coarse
/// grid locates its global minimum — ω from 0.7 to 1.3 ω_guess in steps of
/// min(0.01 ω_guess, 0.25 · 2π/T_rec) (T_rec = t_last − t0: the residual's valley in ω is
/// ≈ 2π/T_rec wide, so the step lands in it), σ from −0.25/T_rec to 0.3 ω_guess (2.5 1/s for
/// the study's mode 1) in steps of 0.25/T_rec + 0.15 σ (the valley in σ is ≈ 1/T_rec wide
/// for a slow decay and ≈ σ for a fast one) — and Nelder–Mead refines it down to 1e-9 of
/// the grid steps. The search is bounded to 0.5–1.5 ω_guess and |σ| ≤ ω_guess.
///
/// `None` with fewer than [`DAMPED_SINE_MIN_SAMPLES`] samples, a record shorter than two
/// periods (of the guess or of the fit), a guess that is not positive and finite, or no
/// oscillation (zero amplitude).
pub fn fit_damped_sine(t: &[f64], y: &[f64], after: f64, omega_guess: f64) -> Option<DampedSine> {
    if !(omega_guess > 0.0 && omega_guess.is_finite()) {
        return None;
    }
    let idx: Vec<usize> = (0..t.len().min(y.len()))
        .filter(|&k| t[k] >= after && t[k].is_finite() && y[k].is_finite())
        .collect();
    if idx.len() < DAMPED_SINE_MIN_SAMPLES {
        return None;
    }
    let t0 = t[idx[0]];
    let tp: Vec<f64> = idx.iter().map(|&k| t[k] - t0).collect();
    let ys: Vec<f64> = idx.iter().map(|&k| y[k]).collect();
    let t_rec = tp.iter().fold(0.0f64, |m, &v| m.max(v));
    if t_rec * omega_guess < 2.0 * 2.0 * PI {
        return None;
    }
    let r = Residual {
        tp: &tp,
        y: &ys,
        omega_lo: 0.5 * omega_guess,
        omega_hi: 1.5 * omega_guess,
        sigma_abs: omega_guess,
    };
    // Coarse grid.
    let d_omega = (0.01 * omega_guess).min(0.25 * 2.0 * PI / t_rec);
    let n_omega = (0.6 * omega_guess / d_omega).ceil() as usize;
    let d_sigma0 = 0.25 / t_rec;
    let mut sigmas = vec![-d_sigma0, 0.0];
    while let Some(&s) = sigmas.last() {
        if s >= 0.3 * omega_guess {
            break;
        }
        sigmas.push(s + d_sigma0 + 0.15 * s);
    }
    let mut best = (f64::INFINITY, [omega_guess, 0.0], d_sigma0);
    for i in 0..=n_omega {
        let w = 0.7 * omega_guess + 0.6 * omega_guess * i as f64 / n_omega as f64;
        for (j, &s) in sigmas.iter().enumerate() {
            let f = r.rss([w, s]);
            if f < best.0 {
                let ds = sigmas.get(j + 1).map_or(d_sigma0, |n| n - s);
                best = (f, [w, s], ds);
            }
        }
    }
    if !best.0.is_finite() {
        return None;
    }
    // Local refinement.
    let p = nelder_mead(
        |p| r.rss(p),
        best.1,
        [0.5 * d_omega, 0.5 * best.2],
        1e-9,
        2000,
    );
    let (beta, rss) = r.solve(p[0], p[1])?;
    let [c, a, b] = beta;
    let amplitude = a.hypot(b);
    let scale = ys.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if amplitude.is_nan() || amplitude <= 1e-12 * scale {
        return None;
    }
    let period = 2.0 * PI / p[0];
    let periods = t_rec / period;
    if periods < 2.0 {
        return None;
    }
    Some(DampedSine {
        period,
        omega: p[0],
        decay: p[1],
        amplitude,
        phase: b.atan2(a),
        offset: c,
        t0,
        periods,
        rms_rel: (rss / tp.len() as f64).sqrt() / amplitude,
        samples: tp.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samples(period: f64, jitter: f64) -> (Vec<f64>, Vec<f64>) {
        let t: Vec<f64> = (0..900).map(|k| k as f64 * 0.005).collect();
        // A mode with a small, fast second harmonic and deterministic jitter on top.
        let y = t
            .iter()
            .enumerate()
            .map(|(k, &t)| {
                (2.0 * PI * t / period).sin()
                    + 0.2 * (6.0 * PI * t / period).sin()
                    + jitter * if k % 2 == 0 { 1.0 } else { -1.0 }
            })
            .collect();
        (t, y)
    }

    #[test]
    fn spectral_peak_finds_the_period_through_jitter_that_breaks_crossings() {
        let (t, y) = samples(0.75, 0.3);
        let w = 2.0 * PI / 0.75;
        let p = dominant_period(&t, &y, 0.5, 0.5 * w, 1.5 * w).unwrap();
        // 4000 bins over ω ∈ [0.5 w, 1.5 w]: the grid step is w/4000; a 4 s record resolves
        // the peak far better than 1 %.
        assert!((p / 0.75 - 1.0).abs() < 0.01, "{p}");
        // The jitter adds crossings near every true one (≈ 5 true, 47 counted): the crossing
        // period is several times too short.
        let (pc, n) = period_from_crossings(&t, &y, 0.5).unwrap();
        assert!(n > 20 && pc < 0.2, "{pc} over {n}");
        let (pc, _) = period_from_crossings(&t, &smooth(&y, 10), 0.5).unwrap();
        assert!((pc / 0.75 - 1.0).abs() < 0.02, "{pc}");
    }

    #[test]
    fn degenerate_inputs_give_none() {
        assert!(dominant_period(&[0.0], &[1.0], 0.0, 1.0, 2.0).is_none());
        assert!(dominant_period(&[0.0, 1.0], &[1.0, 2.0], 0.0, 2.0, 1.0).is_none());
        assert!(period_from_crossings(&[0.0, 1.0], &[1.0, 1.0], 0.0).is_none());
    }

    /// Deterministic uniform noise in [−1, 1) (xorshift64*).
    struct Noise(u64);
    impl Noise {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            let r = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
            (r >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
    }

    /// c + A e^{−σ t'} cos(ω t' − φ) sampled every 5 ms over [0, t_end], t' = t − after,
    /// plus `second` × A e^{−2σ t'} cos(1.8 ω t' + 0.4) and `noise` × A uniform noise.
    #[allow(clippy::too_many_arguments)]
    fn damped(
        period: f64,
        sigma: f64,
        phase: f64,
        after: f64,
        t_end: f64,
        second: f64,
        noise: f64,
        seed: u64,
    ) -> (Vec<f64>, Vec<f64>) {
        let (c, a, w) = (0.013, 0.004, 2.0 * PI / period);
        let mut rng = Noise(seed);
        let n = (t_end / 0.005).round() as usize;
        let t: Vec<f64> = (0..=n).map(|k| k as f64 * 0.005).collect();
        let y = t
            .iter()
            .map(|&t| {
                let tp = t - after;
                c + a * (-sigma * tp).exp() * (w * tp - phase).cos()
                    + second * a * (-2.0 * sigma * tp).exp() * (1.8 * w * tp + 0.4).cos()
                    + noise * a * rng.next()
            })
            .collect();
        (t, y)
    }

    /// Worst errors of the fit over `seeds` noise seeds and mode-1 phases, 8 periods of
    /// T = 0.7474 s after 0.6 s, guess 10 % low: (period rel, σ abs) for the damped signal
    /// and (period rel, |σ|) for the same signal with σ = 0.
    fn worst_errors(sigma: f64, second: f64, noise: f64, seeds: u64) -> [f64; 4] {
        let period = 0.7474;
        let w = 2.0 * PI / period;
        let (after, end) = (0.6, 0.6 + 8.0 * period);
        let mut e = [0.0f64; 4];
        for seed in 1..=seeds {
            let ph = 0.37 * seed as f64;
            for (k, s) in [(0, sigma), (2, 0.0)] {
                let (t, y) = damped(period, s, ph, after, end, second, noise, seed * 7919);
                let f = fit_damped_sine(&t, &y, after, 0.9 * w).unwrap();
                assert!(f.periods >= 7.9 && f.periods <= 8.1, "{f:?}");
                e[k] = e[k].max((f.period / period - 1.0).abs());
                e[k + 1] = e[k + 1].max((f.decay - s).abs());
            }
        }
        e
    }

    #[test]
    fn damped_sine_fit_recovers_a_clean_signal_exactly() {
        let (period, sigma, phase) = (0.7474, 0.35, 2.1);
        let (t, y) = damped(period, sigma, phase, 0.6, 7.0, 0.0, 0.0, 1);
        // Guess 12 % high: the grid has to find the valley.
        let f = fit_damped_sine(&t, &y, 0.6, 1.12 * 2.0 * PI / period).unwrap();
        assert!((f.period / period - 1.0).abs() < 1e-6, "{f:?}");
        assert!((f.decay - sigma).abs() < 1e-4, "{f:?}");
        assert!((f.amplitude / 0.004 - 1.0).abs() < 1e-5, "{f:?}");
        assert!(
            (f.phase - phase).abs() < 1e-5 && (f.offset - 0.013).abs() < 1e-9,
            "{f:?}"
        );
        assert!(
            f.t0 == 0.6 && f.samples == 1281 && f.rms_rel < 1e-6,
            "{f:?}"
        );
        assert!((f.periods - 6.4 / period).abs() < 1e-5, "{f:?}");
        assert!((f.eval(3.3) - y[660]).abs() < 1e-9);
        // An undamped one: no decay found (the grid's σ = 0 row is not a floor).
        let (t, y) = damped(period, 0.0, phase, 0.6, 7.0, 0.0, 0.0, 1);
        let f = fit_damped_sine(&t, &y, 0.6, 0.85 * 2.0 * PI / period).unwrap();
        assert!(
            f.decay.abs() < 1e-3 && (f.period / period - 1.0).abs() < 1e-6,
            "{f:?}"
        );
        // A growing one: negative σ.
        let (t, y) = damped(period, -0.05, phase, 0.6, 7.0, 0.0, 0.0, 1);
        let f = fit_damped_sine(&t, &y, 0.6, 2.0 * PI / period).unwrap();
        assert!((f.decay + 0.05).abs() < 1e-4, "{f:?}");
    }

    /// The error survey behind the next test's bounds (`cargo test -p slosh-lab --lib --
    /// --ignored --nocapture damped_sine_error_survey`).
    #[test]
    #[ignore]
    fn damped_sine_error_survey() {
        for sigma in [0.05, 0.1, 0.2, 0.3, 0.5] {
            for (second, noise) in [(0.3, 0.1), (0.3, 0.0), (0.0, 0.1)] {
                let e = worst_errors(sigma, second, noise, 40);
                eprintln!(
                    "σ {sigma}, second mode {second}, noise {noise}: period {:.2e}, σ {:.2e}; \
                     with σ = 0: period {:.2e}, σ {:.2e}",
                    e[0], e[1], e[2], e[3]
                );
            }
        }
    }

    #[test]
    fn damped_sine_fit_through_noise_and_a_second_mode() {
        // 8 periods, uniform noise of ±10 % of the amplitude and a mode at 1.8 ω of 30 %
        // (decaying at 2σ). Worst over 40 seeds and phases (the survey above): σ = 0.1 1/s:
        // period 0.123 %, σ 0.0115 1/s; σ = 0.3 (the amplitude falls to 17 % over the record):
        // 0.256 %, 0.0208; with σ = 0: 0.079 %, |σ| 0.0069. The second mode is the larger part
        // (alone, σ = 0.3: 0.199 %, 0.0171; the noise alone: 0.142 %, 0.0067), and the errors
        // grow with σ (σ = 0.5: 0.51 %, 0.040) as the late record drowns in the noise. The
        // bounds are 1.3–1.6 × the worst measured; the first 12 of those seeds run here.
        let e = worst_errors(0.1, 0.3, 0.1, 12);
        assert!(e[0] < 2e-3 && e[1] < 0.015, "{e:?}");
        assert!(e[2] < 1.2e-3 && e[3] < 0.01, "{e:?}");
        let e = worst_errors(0.3, 0.3, 0.1, 12);
        assert!(e[0] < 3.5e-3 && e[1] < 0.03, "{e:?}");
    }

    #[test]
    fn damped_sine_fit_refuses_short_or_degenerate_records() {
        let period = 0.7474;
        let w = 2.0 * PI / period;
        let (t, y) = damped(period, 0.1, 0.0, 0.0, 8.0, 0.0, 0.0, 1);
        // 11 samples after 7.95 s: too few.
        assert!(fit_damped_sine(&t, &y, 7.95, w).is_none());
        // 1.9 periods.
        let (t2, y2) = damped(period, 0.1, 0.0, 0.0, 1.9 * period, 0.0, 0.0, 1);
        assert!(fit_damped_sine(&t2, &y2, 0.0, w).is_none());
        // 2.2 periods do.
        let (t2, y2) = damped(period, 0.1, 0.0, 0.0, 2.2 * period, 0.0, 0.0, 1);
        let f = fit_damped_sine(&t2, &y2, 0.0, w).unwrap();
        assert!((f.period / period - 1.0).abs() < 1e-6, "{f:?}");
        // No oscillation, no guess.
        assert!(fit_damped_sine(&t, &vec![0.5; t.len()], 0.0, w).is_none());
        assert!(fit_damped_sine(&t, &y, 0.0, 0.0).is_none());
        assert!(fit_damped_sine(&t, &y, 0.0, f64::NAN).is_none());
    }
}
