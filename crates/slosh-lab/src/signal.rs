//! Time-series measures shared by the accuracy study and the physics tests: moving average,
//! oscillation period (spectral peak, zero crossings).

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
}
