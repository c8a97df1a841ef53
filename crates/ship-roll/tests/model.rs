//! The roll model against closed-form solutions, the lagged-inertia loop and bad inputs.
//! Run with `--nocapture` to see the measured figures each test prints.

use slosh_ship_roll::model::{ShipParams, ShipRoll};
use std::f64::consts::PI;

/// A ship section with no tank: I44 + A44 = 1.5e7 kg m², C44 = 6e6 N m/rad,
/// T_n = 2π sqrt(2.5) = 9.9346 s; undamped, no wave, φ0 = 0.1 rad.
fn ship() -> ShipParams {
    ShipParams {
        inertia: 1.2e7,
        added_inertia: 0.3e7,
        damping: 0.0,
        restoring: 6.0e6,
        wave_moment: 0.0,
        wave_period: 0.0,
        ramp: 0.0,
        fluid_mass: 0.0,
        fluid_cg_x: 0.0,
        fluid_cg_y: 0.0,
        fluid_inertia: 0.0,
        g: 9.81,
        rigid_fluid_on_lhs: true,
        phi0: 0.1,
        omega0: 0.0,
    }
}

/// Cubic Hermite interpolant on one step, s ∈ [0, 1]: values y0, y1, slopes d0, d1 (per unit
/// time), step h.
fn hermite(y0: f64, d0: f64, y1: f64, d1: f64, h: f64, s: f64) -> f64 {
    let (s2, s3) = (s * s, s * s * s);
    (2.0 * s3 - 3.0 * s2 + 1.0) * y0
        + (s3 - 2.0 * s2 + s) * h * d0
        + (-2.0 * s3 + 3.0 * s2) * y1
        + (s3 - s2) * h * d1
}

/// The fraction s ∈ [0, 1] of a step where the Hermite interpolant changes sign (bisection;
/// the ends have opposite signs).
fn hermite_root(y0: f64, d0: f64, y1: f64, d1: f64, h: f64) -> f64 {
    let (mut a, mut b) = (0.0, 1.0);
    for _ in 0..100 {
        let m = 0.5 * (a + b);
        if (hermite(y0, d0, y1, d1, h, m) > 0.0) == (y0 > 0.0) {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

/// One sample of the ship's state after a step.
#[derive(Clone, Copy)]
struct Sample {
    t: f64,
    phi: f64,
    omega: f64,
    alpha: f64,
}

fn sample(s: &ShipRoll) -> Sample {
    let m = s.tank_motion();
    Sample {
        t: s.time(),
        phi: m.theta,
        omega: m.omega,
        alpha: m.alpha,
    }
}

/// Runs the ship with no tank (moment 0) for `n` steps of h; the samples include t = 0.
fn run_free(p: ShipParams, h: f64, n: usize) -> Vec<Sample> {
    let mut s = ShipRoll::new(p).unwrap();
    let mut out = vec![sample(&s)];
    for _ in 0..n {
        s.step(h, 0.0).unwrap();
        out.push(sample(&s));
    }
    out
}

/// Times of the upward zero crossings of φ (cubic Hermite in φ, φ' on each step).
fn upward_crossings(v: &[Sample]) -> Vec<f64> {
    v.windows(2)
        .filter(|w| w[0].phi < 0.0 && w[1].phi >= 0.0)
        .map(|w| {
            let h = w[1].t - w[0].t;
            w[0].t + h * hermite_root(w[0].phi, w[0].omega, w[1].phi, w[1].omega, h)
        })
        .collect()
}

/// Roll maxima (t, φ): where φ' falls through 0, located by Hermite in φ', φ'' and valued
/// by Hermite in φ, φ'.
fn maxima(v: &[Sample]) -> Vec<(f64, f64)> {
    v.windows(2)
        .filter(|w| w[0].omega > 0.0 && w[1].omega <= 0.0)
        .map(|w| {
            let h = w[1].t - w[0].t;
            let s = hermite_root(w[0].omega, w[0].alpha, w[1].omega, w[1].alpha, h);
            let phi = hermite(w[0].phi, w[0].omega, w[1].phi, w[1].omega, h, s);
            (w[0].t + h * s, phi)
        })
        .collect()
}

#[test]
fn free_decay_period_and_energy() {
    let p = ship();
    let (i, c) = (p.inertia + p.added_inertia, p.restoring);
    let tn = 2.0 * PI * (i / c).sqrt();
    assert!((p.natural_period() / tn - 1.0).abs() < 1e-15);
    let energy = |x: &Sample| 0.5 * i * x.omega * x.omega + 0.5 * c * x.phi * x.phi;

    // (a) A host step of 10 ms: sub-steps of 1 ms (the h/10 bound), ω_n dt = 6.3e-4.
    let h = 0.01;
    let v = run_free(p, h, (11.5 * tn / h) as usize);
    let up = upward_crossings(&v);
    assert!(up.len() >= 11, "{} crossings", up.len());
    let period = (up[10] - up[0]) / 10.0;
    let err = (period / tn - 1.0).abs();
    let e0 = energy(&v[0]);
    let drift = v
        .iter()
        .map(|x| (energy(x) / e0 - 1.0).abs())
        .fold(0.0, f64::max);
    println!(
        "free decay, h = 10 ms: T_n = {tn:.9} s, period over 10 crossings {period:.9} s, \
         relative error {err:.2e}, energy drift {drift:.2e}"
    );
    assert!(err < 1e-6, "period error {err:e}");
    // RK4 on an oscillator loses (ω dt)⁶/72 of the energy per step: 6e-21 here, so the
    // drift is rounding only (measured ~1e-15).
    assert!(drift < 1e-12, "energy drift {drift:e}");

    // (b) A host step of 1 s: the T_n/200 bound sets the sub-step (ω_n dt = 2π/200), where
    // RK4's known errors are an energy loss of (ω dt)⁶/72 and a phase lag of (ω dt)⁵/120
    // per sub-step. Over 10 periods (2000 sub-steps) these are 2.7e-8 and 5.1e-7 rad.
    let h = 1.0;
    let n = (10.0 * tn / h) as usize;
    let v = run_free(p, h, n);
    let wn = 2.0 * PI / tn;
    let per_step = (h / (tn / 200.0)).ceil();
    let sub = n as f64 * per_step;
    let z = wn * h / per_step;
    let loss = sub * z.powi(6) / 72.0;
    let lag = sub * z.powi(5) / 120.0;
    let drift = (energy(v.last().unwrap()) / e0 - 1.0).abs();
    let phase_err = v
        .iter()
        .map(|x| (x.phi - p.phi0 * (wn * x.t).cos()).abs() / p.phi0)
        .fold(0.0, f64::max);
    println!(
        "free decay, h = 1 s: energy loss {drift:.3e} (RK4 estimate {loss:.3e}), \
         max |φ − φ0 cos ω_n t|/φ0 {phase_err:.3e} (phase-lag estimate {lag:.3e})"
    );
    assert!(
        drift < 1.2 * loss && drift > 0.8 * loss,
        "energy loss {drift:e}"
    );
    assert!(phase_err < 1.2 * lag, "phase error {phase_err:e}");
}

#[test]
fn damped_decay_logarithmic_decrement() {
    let mut p = ship();
    let (i, c) = (p.inertia + p.added_inertia, p.restoring);
    let zeta = 0.05;
    p.damping = 2.0 * zeta * (i * c).sqrt();
    let tn = p.natural_period();
    let h = 0.01;
    let v = run_free(p, h, (9.0 * tn / h) as usize);
    // The φ'' sent is the equation of motion's at every sample, t = 0 included.
    let eom = v
        .iter()
        .map(|x| (x.alpha + (p.damping * x.omega + c * x.phi) / i).abs())
        .fold(0.0, f64::max);
    assert!(
        eom < 1e-15 * c * p.phi0 / i,
        "φ'' off the equation of motion by {eom:e}"
    );
    let peaks = maxima(&v);
    assert!(peaks.len() >= 8, "{} maxima", peaks.len());
    let expected = 2.0 * PI * zeta / (1.0 - zeta * zeta).sqrt();
    let td = tn / (1.0 - zeta * zeta).sqrt();
    let mut worst: f64 = 0.0;
    let mut worst_td: f64 = 0.0;
    for w in peaks.windows(2) {
        let delta = (w[0].1 / w[1].1).ln();
        worst = worst.max((delta / expected - 1.0).abs());
        worst_td = worst_td.max(((w[1].0 - w[0].0) / td - 1.0).abs());
    }
    println!(
        "damped decay, ζ = {zeta}: δ analytic {expected:.9}, worst relative error over {} \
         decrements {worst:.2e}; damped period error {worst_td:.2e}",
        peaks.len() - 1
    );
    // Peak values from a cubic Hermite at h = 10 ms: error ~ (ω h)⁴/384 ≈ 4e-12 relative;
    // RK4 at 1 ms adds ~1e-15. Measured ~1e-10 (the peak location by bisection on φ').
    assert!(worst < 1e-7, "log decrement error {worst:e}");
    assert!(worst_td < 1e-6, "damped period error {worst_td:e}");
}

#[test]
fn forced_response_matches_rao() {
    let base = ship();
    let (i, c) = (base.inertia + base.added_inertia, base.restoring);
    let zeta = 0.1;
    let b = 2.0 * zeta * (i * c).sqrt();
    let tn = base.natural_period();
    let m0 = 1.0e5;
    let h = 0.01;
    for ratio in [0.7, 1.0, 1.4] {
        let tw = ratio * tn;
        let p = ShipParams {
            damping: b,
            wave_moment: m0,
            wave_period: tw,
            ramp: 2.0 * tn,
            phi0: 0.0,
            ..base
        };
        // The transient decays as exp(−ζ ω_n t): below 1e-9 from 330 s on, where the fit
        // window (10 wave periods before the end, at most 139 s) starts.
        let t_end = 470.0;
        let v = run_free(p, h, (t_end / h).round() as usize);
        let w = 2.0 * PI / tw;
        // The wave moment recovered from the equation of motion at each sample against the
        // half-cosine ramp times the sine, ramp included.
        let ramp_err = v
            .iter()
            .map(|x| {
                let r = if x.t < p.ramp {
                    0.5 * (1.0 - (PI * x.t / p.ramp).cos())
                } else {
                    1.0
                };
                let wave = i * x.alpha + b * x.omega + c * x.phi;
                (wave - r * m0 * (w * x.t).sin()).abs() / m0
            })
            .fold(0.0, f64::max);
        assert!(ramp_err < 1e-9, "wave moment off by {ramp_err:e} M0");
        // Least squares φ ≈ a sin ωt + b cos ωt over the last 10 wave periods.
        let t0 = v.last().unwrap().t - 10.0 * tw;
        let (mut ss, mut sc, mut cc, mut ys, mut yc) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for x in v.iter().filter(|x| x.t >= t0) {
            let (s, co) = (w * x.t).sin_cos();
            ss += s * s;
            sc += s * co;
            cc += co * co;
            ys += x.phi * s;
            yc += x.phi * co;
        }
        let det = ss * cc - sc * sc;
        let fa = (ys * cc - yc * sc) / det;
        let fb = (yc * ss - ys * sc) / det;
        let amp = fa.hypot(fb);
        let phase = (-fb).atan2(fa); // φ = A sin(ωt − ε)
        let rao = m0 / ((c - i * w * w).powi(2) + (b * w).powi(2)).sqrt();
        let eps = (b * w).atan2(c - i * w * w);
        let amp_err = (amp / rao - 1.0).abs();
        let phase_err = (phase - eps).abs();
        println!(
            "forced, Tw/T_n = {ratio}: amplitude {amp:.9e} rad vs RAO {rao:.9e} \
             (relative error {amp_err:.2e}), phase {phase:.9} vs {eps:.9} rad \
             (error {phase_err:.2e})"
        );
        assert!(amp_err < 1e-4, "amplitude error {amp_err:e}");
        assert!(phase_err < 1e-4, "phase error {phase_err:e}");
    }
}

/// The loop case: I44 + A44 = 1.5e7 kg m², C44 = 6e6 N m/rad, a fluid of 2e5 kg with G at
/// (0.5, 1.5) m from O and I_f = μ (I44 + A44); C_f = −2.943e6 N m/rad. ζ = 0.05 of the
/// ship with the frozen fluid. Wave 1e5 N m at Tw = 15 s, no ramp; φ0 = 0.05 rad.
fn loop_ship(mu: f64, rigid_fluid_on_lhs: bool) -> ShipParams {
    let mut p = ShipParams {
        fluid_mass: 2.0e5,
        fluid_cg_x: 0.5,
        fluid_cg_y: 1.5,
        fluid_inertia: mu * 1.5e7,
        wave_moment: 1.0e5,
        wave_period: 15.0,
        rigid_fluid_on_lhs,
        phi0: 0.05,
        ..ship()
    };
    let i = p.inertia + p.added_inertia + 2.0 * 1.5e7;
    let c = p.restoring - p.fluid_mass * p.g * p.fluid_cg_y;
    p.damping = 2.0 * 0.05 * (i * c).sqrt();
    p
}

/// The frozen fluid's moment about O, linearised: −I_f α − C_f θ − m_f g x_G.
fn frozen_moment(p: &ShipParams, theta: f64, alpha: f64) -> f64 {
    let cf = -p.fluid_mass * p.g * p.fluid_cg_y;
    -p.fluid_inertia * alpha - cf * theta - p.fluid_mass * p.g * p.fluid_cg_x
}

/// How the emulated tank answers the motion it was sent for a step of h.
#[derive(Clone, Copy, Debug)]
enum Tank {
    /// The moment for the motion it was sent (θ_k, α_k): what the brief's loop prescribes.
    AsSent,
    /// The mean over the step of the frozen fluid's moment along the tank's extrapolated
    /// path θ_k + ω_k s + α_k s²/2: what `moment.z.mean` of the slosh FMU would report.
    StepMean,
}

fn tank_moment(tank: Tank, p: &ShipParams, s: &ShipRoll, h: f64) -> f64 {
    let m = s.tank_motion();
    match tank {
        Tank::AsSent => frozen_moment(p, m.theta, m.alpha),
        Tank::StepMean => frozen_moment(
            p,
            m.theta + m.omega * h / 2.0 + m.alpha * h * h / 6.0,
            m.alpha,
        ),
    }
}

/// φ(t) of the ship with the frozen fluid, (I44 + A44 + I_f) φ'' + B44 φ' + (C44 + C_f) φ
/// = M0 sin(2π t/Tw) − m_f g x_G with φ(0) = φ0, φ'(0) = ω0 (no ramp, underdamped).
fn exact(p: &ShipParams, t: f64) -> f64 {
    assert_eq!(p.ramp, 0.0);
    let i = p.inertia + p.added_inertia + p.fluid_inertia;
    let (b, c) = (p.damping, p.restoring - p.fluid_mass * p.g * p.fluid_cg_y);
    let (m0, nu) = (p.wave_moment, 2.0 * PI / p.wave_period);
    let f = -p.fluid_mass * p.g * p.fluid_cg_x;
    let den = (c - i * nu * nu).powi(2) + (b * nu).powi(2);
    let (hr, hi) = ((c - i * nu * nu) / den, -b * nu / den);
    let part = |t: f64| f / c + m0 * (hr * (nu * t).sin() + hi * (nu * t).cos());
    let part_dot = |t: f64| m0 * nu * (hr * (nu * t).cos() - hi * (nu * t).sin());
    let sigma = b / (2.0 * i);
    let wd = (c / i - sigma * sigma).sqrt();
    let c1 = p.phi0 - part(0.0);
    let c2 = (p.omega0 - part_dot(0.0) + sigma * c1) / wd;
    part(t) + (-sigma * t).exp() * (c1 * (wd * t).cos() + c2 * (wd * t).sin())
}

/// Closes the loop for `t_end` seconds; returns the largest |φ − φ_exact| over the run
/// relative to the largest |φ_exact|, φ_exact of the ship with the frozen fluid.
fn loop_error(p: ShipParams, tank: Tank, h: f64, t_end: f64) -> f64 {
    let mut s = ShipRoll::new(p).unwrap();
    let (mut err, mut scale): (f64, f64) = (0.0, 0.0);
    for _ in 0..(t_end / h).round() as usize {
        let m = tank_moment(tank, &p, &s, h);
        s.step(h, m).unwrap();
        let e = exact(&p, s.time());
        err = err.max((s.phi() - e).abs());
        scale = scale.max(e.abs());
    }
    err / scale
}

#[test]
fn lagged_inertia_diverges_and_the_remedy_converges() {
    let h = 0.01;
    // The first φ'' sent is that of the ship with the frozen fluid, either way.
    for on_lhs in [false, true] {
        let p = loop_ship(2.0, on_lhs);
        let i = p.inertia + p.added_inertia + p.fluid_inertia;
        let c = p.restoring - p.fluid_mass * p.g * p.fluid_cg_y;
        let a0 = (-p.fluid_mass * p.g * p.fluid_cg_x - c * p.phi0) / i;
        let got = ShipRoll::new(p).unwrap().tank_motion().alpha;
        assert!((got / a0 - 1.0).abs() < 1e-15, "{got} vs {a0}");
    }
    // Without the remedy: the tank's −I_f α_k, one step late, drives α_{k+1} ≈ −μ α_k.
    for tank in [Tank::AsSent, Tank::StepMean] {
        let p = loop_ship(2.0, false);
        let mut s = ShipRoll::new(p).unwrap();
        let mut alphas = vec![s.tank_motion().alpha];
        let mut failed = None;
        for _ in 0..2000 {
            let m = tank_moment(tank, &p, &s, h);
            if let Err(e) = s.step(h, m) {
                failed = Some(e);
                break;
            }
            alphas.push(s.tank_motion().alpha);
        }
        // Over the last 100 steps the sign of φ'' flips every step (a period of 2h) and
        // |φ''| grows by |λ| = μ / (1 + (B44 h/(I44 + A44)) μ/(1 + μ)) = 1.99896 a step.
        let n = alphas.len();
        let last = &alphas[n - 101..];
        let flips = last.windows(2).all(|w| w[0] * w[1] < 0.0);
        let growth = (last[100].abs() / last[0].abs()).powf(1.0 / 100.0);
        let b_h = p.damping * h / (p.inertia + p.added_inertia);
        let predicted = 2.0 / (1.0 + b_h * 2.0 / 3.0);
        println!(
            "no remedy, μ = 2, tank {tank:?}: φ'' alternates each step: {flips}, grows \
             ×{growth:.6} a step (predicted {predicted:.6}); ended at t = {:.2} s by: {}",
            s.time(),
            failed.as_deref().unwrap_or("(no error)")
        );
        assert!(flips, "no step-frequency oscillation");
        assert!((growth / predicted - 1.0).abs() < 1e-4, "growth {growth}");
        // The tank's moment overflows first (I_f α), or the state does.
        let e = failed.expect("the diverging loop is refused once it overflows");
        assert!(
            e.starts_with("tank_moment must be finite") || e.contains("non-finite"),
            "{e}"
        );
    }

    // With the remedy: the tank that returns the moment for what it was sent leaves
    // M_slosh = 0 up to rounding, so only RK4's error (sub-steps of h/10) remains.
    let p = loop_ship(2.0, true);
    let e10 = loop_error(p, Tank::AsSent, 0.01, 60.0);
    let e5 = loop_error(p, Tank::AsSent, 0.005, 60.0);
    println!("remedy, μ = 2, tank AsSent: relative error h = 10 ms {e10:.2e}, 5 ms {e5:.2e}");
    assert!(e10 < 1e-9 && e5 < 1e-9, "{e10:e} {e5:e}");

    // A tank that reports the mean over its extrapolated path differs from the subtracted
    // M_rigid(φ_k, φ''_k) by −C_f (ω_k h/2 + α_k h²/6): a lagged spring of first order in h.
    let e10 = loop_error(p, Tank::StepMean, 0.01, 60.0);
    let e5 = loop_error(p, Tank::StepMean, 0.005, 60.0);
    let order = (e10 / e5).log2();
    println!(
        "remedy, μ = 2, tank StepMean: relative error h = 10 ms {e10:.3e}, 5 ms {e5:.3e}, \
         observed order {order:.3}"
    );
    assert!(e10 < 1e-2, "{e10:e}");
    assert!((order - 1.0).abs() < 0.1, "order {order}");
}

/// Spectral radius of a real 3×3 matrix (roots of its characteristic polynomial).
fn spectral_radius(a: [[f64; 3]; 3]) -> f64 {
    let tr = a[0][0] + a[1][1] + a[2][2];
    let minors = a[0][0] * a[1][1] - a[0][1] * a[1][0] + a[0][0] * a[2][2] - a[0][2] * a[2][0]
        + a[1][1] * a[2][2]
        - a[1][2] * a[2][1];
    let det = a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
        - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
    // λ³ − tr λ² + minors λ − det: a real root by bisection, then the quadratic left.
    let poly = |x: f64| ((x - tr) * x + minors) * x - det;
    let bound = 1.0 + tr.abs().max(minors.abs()).max(det.abs());
    let (mut lo, mut hi) = (-bound, bound);
    for _ in 0..200 {
        let m = 0.5 * (lo + hi);
        if (poly(m) > 0.0) == (poly(hi) > 0.0) {
            hi = m;
        } else {
            lo = m;
        }
    }
    let r = 0.5 * (lo + hi);
    // λ² + p λ + q = (λ³ − tr λ² + minors λ − det) / (λ − r)
    let p = r - tr;
    let q = minors + r * p;
    let disc = p * p - 4.0 * q;
    let other = if disc < 0.0 {
        q.abs().sqrt()
    } else {
        ((-p).abs() + disc.sqrt()) / 2.0
    };
    r.abs().max(other)
}

/// The one-step map of the loop without the remedy, on (φ, φ', φ'') sent to the tank:
/// built column by column from the model itself (wave and x_G off so that it is linear).
fn loop_map(mu: f64, h: f64, tank: Tank) -> [[f64; 3]; 3] {
    let p = ShipParams {
        wave_moment: 0.0,
        fluid_cg_x: 0.0,
        ..loop_ship(mu, false)
    };
    // Without the remedy the step depends on (φ, φ') and the moment only.
    let step = |phi0: f64, omega0: f64, moment: f64| {
        let mut s = ShipRoll::new(ShipParams { phi0, omega0, ..p }).unwrap();
        s.step(h, moment).unwrap();
        let m = s.tank_motion();
        [m.theta, m.omega, m.alpha]
    };
    let (s_phi, s_om, s_m) = (
        step(1.0, 0.0, 0.0),
        step(0.0, 1.0, 0.0),
        step(0.0, 0.0, 1.0),
    );
    // The tank's moment as a linear form of (θ, ω, α).
    let cf = -p.fluid_mass * p.g * p.fluid_cg_y;
    let (w, a) = match tank {
        Tank::AsSent => (0.0, 0.0),
        Tank::StepMean => (h / 2.0, h * h / 6.0),
    };
    let tank_row = [-cf, -cf * w, -p.fluid_inertia - cf * a];
    let mut j = [[0.0; 3]; 3];
    for (r, row) in j.iter_mut().enumerate() {
        row[0] = s_phi[r] + s_m[r] * tank_row[0];
        row[1] = s_om[r] + s_m[r] * tank_row[1];
        row[2] = s_m[r] * tank_row[2];
    }
    j
}

/// I_f / (I44 + A44) at which the loop without the remedy turns unstable.
fn threshold(h: f64, tank: Tank) -> f64 {
    let (mut lo, mut hi) = (0.5, 2.0);
    assert!(spectral_radius(loop_map(lo, h, tank)) < 1.0);
    assert!(spectral_radius(loop_map(hi, h, tank)) > 1.0);
    for _ in 0..60 {
        let m = 0.5 * (lo + hi);
        if spectral_radius(loop_map(m, h, tank)) > 1.0 {
            hi = m;
        } else {
            lo = m;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn instability_threshold_of_the_lagged_loop() {
    let b_over_i = loop_ship(1.0, false).damping / 1.5e7;
    for tank in [Tank::AsSent, Tank::StepMean] {
        for h in [0.005, 0.01, 0.02] {
            let mu = threshold(h, tank);
            // The parasitic root is λ ≈ −μ / (1 + (B44 h/(I44 + A44)) μ/(1 + μ)): |λ| = 1
            // at μ = 1 + B44 h / (2 (I44 + A44)) + O(h²).
            let predicted = 1.0 + b_over_i * h / 2.0;
            println!(
                "threshold I_f/(I44+A44), tank {tank:?}, h = {} ms: {mu:.7} \
                 (1 + B44 h/(2 (I44+A44)) = {predicted:.7})",
                h * 1e3
            );
            assert!(
                (mu - predicted).abs() < 0.1 * (predicted - 1.0),
                "{mu} vs {predicted}"
            );
        }
    }
    // With the remedy the same loop at μ = 10 follows the ship with the frozen fluid.
    let p = loop_ship(10.0, true);
    let e_sent = loop_error(p, Tank::AsSent, 0.01, 120.0);
    let e_mean = loop_error(p, Tank::StepMean, 0.01, 120.0);
    println!(
        "remedy, μ = 10, h = 10 ms: relative error AsSent {e_sent:.2e}, StepMean {e_mean:.2e}"
    );
    assert!(e_sent < 1e-9 && e_mean < 1e-2, "{e_sent:e} {e_mean:e}");
}

#[test]
fn bad_parameters_are_refused_by_name() {
    let cases: Vec<(&str, ShipParams)> = vec![
        (
            "inertia",
            ShipParams {
                inertia: -1.0,
                ..ship()
            },
        ),
        (
            "inertia",
            ShipParams {
                inertia: 0.0,
                ..ship()
            },
        ),
        (
            "added_inertia",
            ShipParams {
                added_inertia: -1.0,
                ..ship()
            },
        ),
        (
            "damping",
            ShipParams {
                damping: -1.0,
                ..ship()
            },
        ),
        (
            "restoring",
            ShipParams {
                restoring: 0.0,
                ..ship()
            },
        ),
        (
            "restoring",
            ShipParams {
                restoring: f64::INFINITY,
                ..ship()
            },
        ),
        (
            "wave_moment",
            ShipParams {
                wave_moment: f64::NAN,
                ..ship()
            },
        ),
        (
            "wave_period",
            ShipParams {
                wave_moment: 1.0,
                wave_period: 0.0,
                ..ship()
            },
        ),
        (
            "wave_period",
            ShipParams {
                wave_period: -1.0,
                ..ship()
            },
        ),
        (
            "ramp",
            ShipParams {
                ramp: -0.5,
                ..ship()
            },
        ),
        (
            "fluid_mass",
            ShipParams {
                fluid_mass: -1.0,
                ..ship()
            },
        ),
        (
            "fluid_cg_y",
            ShipParams {
                fluid_cg_y: f64::NAN,
                ..ship()
            },
        ),
        (
            "fluid_inertia",
            ShipParams {
                fluid_inertia: -1.0,
                ..ship()
            },
        ),
        // An inertia about G instead of O: below m r².
        (
            "fluid_inertia",
            ShipParams {
                fluid_mass: 1e5,
                fluid_cg_y: 2.0,
                fluid_inertia: 3e5,
                ..ship()
            },
        ),
        // A fluid high enough to capsize the ship: C44 − m_f g y_G ≤ 0.
        (
            "restoring",
            ShipParams {
                fluid_mass: 1e6,
                fluid_cg_y: 1.0,
                fluid_inertia: 1e7,
                ..ship()
            },
        ),
        ("g", ShipParams { g: -9.81, ..ship() }),
        (
            "phi0",
            ShipParams {
                phi0: f64::NAN,
                ..ship()
            },
        ),
        (
            "omega0",
            ShipParams {
                omega0: f64::NEG_INFINITY,
                ..ship()
            },
        ),
    ];
    for (name, p) in cases {
        let e = p.validate().expect_err(name);
        assert!(e.starts_with(name), "{name}: {e}");
        let e2 = ShipRoll::new(p).expect_err(name);
        assert_eq!(e, e2);
    }
    // The switch off changes nothing in what is valid.
    ShipParams {
        rigid_fluid_on_lhs: false,
        ..ship()
    }
    .validate()
    .unwrap();
    // No wave: its period is not needed.
    ShipParams {
        wave_moment: 0.0,
        wave_period: 0.0,
        ..ship()
    }
    .validate()
    .unwrap();
}

#[test]
fn bad_step_inputs_are_refused_and_leave_the_state() {
    let mut s = ShipRoll::new(ship()).unwrap();
    s.step(0.01, 0.0).unwrap();
    let before = s.save();
    for (h, m, name) in [
        (0.0, 0.0, "h "),
        (-0.01, 0.0, "h "),
        (f64::NAN, 0.0, "h "),
        (f64::INFINITY, 0.0, "h "),
        (0.01, f64::NAN, "tank_moment "),
        (0.01, f64::INFINITY, "tank_moment "),
        (1e12, 0.0, "h = 1000000000000 s is too long"),
    ] {
        let e = s.step(h, m).expect_err(name);
        assert!(e.starts_with(name), "{name}: {e}");
        assert_eq!(s.save(), before, "state changed by a refused step ({name})");
    }
    s.step(0.01, 0.0).unwrap();
    // A finite moment that overflows the state of a (absurdly) light ship.
    let p = ShipParams {
        inertia: 1e-300,
        added_inertia: 0.0,
        restoring: 1e-300,
        ..ship()
    };
    let mut s = ShipRoll::new(p).unwrap();
    let before = s.save();
    let e = s.step(0.01, 1e10).expect_err("overflow");
    assert!(e.starts_with("the state became non-finite"), "{e}");
    assert_eq!(s.save(), before);
}

#[test]
fn save_restore_round_trips_bit_for_bit() {
    let p = loop_ship(2.0, true);
    let mut a = ShipRoll::new(p).unwrap();
    let run = |s: &mut ShipRoll, n: usize| -> Vec<[u64; 4]> {
        (0..n)
            .map(|_| {
                let m = tank_moment(Tank::StepMean, &p, s, 0.01);
                s.step(0.01, m).unwrap();
                let k = s.tank_motion();
                [s.time(), k.theta, k.omega, k.alpha].map(f64::to_bits)
            })
            .collect()
    };
    run(&mut a, 137);
    let bytes = a.save();
    let first = run(&mut a, 200);
    // Into the same instance and into one with other parameters and state.
    let mut b = ShipRoll::new(ship()).unwrap();
    b.step(0.3, 5.0).unwrap();
    b.restore(&bytes).unwrap();
    a.restore(&bytes).unwrap();
    assert_eq!(a, b);
    assert_eq!(run(&mut a, 200), first);
    assert_eq!(run(&mut b, 200), first);
    assert_eq!(a.save(), b.save());

    // Truncated, extended, foreign and corrupted bytes are refused, the state kept.
    let keep = a.save();
    let mut bad: Vec<(&str, Vec<u8>)> = vec![
        ("bytes", bytes[..bytes.len() - 1].to_vec()),
        ("bytes", bytes[..0].to_vec()),
        ("bytes", [bytes.as_slice(), &[0]].concat()),
    ];
    let mut v = bytes.clone();
    v[0] ^= 1;
    bad.push(("leading bytes", v));
    let mut v = bytes.clone();
    v[8] = 2;
    bad.push(("version", v));
    let mut v = bytes.clone();
    v[12..20].copy_from_slice(&(-1.0f64).to_le_bytes()); // inertia
    bad.push(("inertia", v));
    let mut v = bytes.clone();
    v[12 + 14 * 8] = 7;
    bad.push(("switch", v));
    let mut v = bytes.clone();
    let at = bytes.len() - 8;
    v[at..].copy_from_slice(&f64::NAN.to_le_bytes()); // φ''
    bad.push(("phi_ddot", v));
    for (what, v) in bad {
        let e = a.restore(&v).expect_err(what);
        assert!(e.contains(what), "{what}: {e}");
        assert_eq!(a.save(), keep);
    }
}

/// Parameters and inputs drawn from valid, edge and invalid values: every call returns
/// Ok or Err, none panics.
#[test]
fn no_input_panics() {
    let values = [
        1.0,
        0.0,
        -1.0,
        1e-300,
        1e300,
        f64::MAX,
        f64::NAN,
        f64::INFINITY,
        2.5e7,
    ];
    // Step lengths from their own list: valid long steps (10⁵ sub-steps and more) would only
    // make the test slow.
    let steps = [
        0.01,
        0.0,
        -0.01,
        1e-303,
        1e297,
        f64::MAX,
        f64::NAN,
        f64::INFINITY,
    ];
    let mut seed: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut draw = |n: usize| {
        seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (seed >> 33) as usize % n
    };
    let mut accepted = 0;
    for k in 0..20_000 {
        let mut p = ship();
        let fields: [&mut f64; 14] = [
            &mut p.inertia,
            &mut p.added_inertia,
            &mut p.damping,
            &mut p.restoring,
            &mut p.wave_moment,
            &mut p.wave_period,
            &mut p.ramp,
            &mut p.fluid_mass,
            &mut p.fluid_cg_x,
            &mut p.fluid_cg_y,
            &mut p.fluid_inertia,
            &mut p.g,
            &mut p.phi0,
            &mut p.omega0,
        ];
        // Change about one field in eight, so that some draws are valid.
        for f in fields {
            if draw(8) == 0 {
                *f = values[draw(values.len())];
            }
        }
        p.rigid_fluid_on_lhs = k % 2 == 0;
        let _ = p.natural_period();
        if let Ok(mut s) = ShipRoll::new(p) {
            accepted += 1;
            for _ in 0..3 {
                let (h, m) = (steps[draw(steps.len())], values[draw(values.len())]);
                let _ = s.step(h, m);
                let _ = s.tank_motion();
            }
            let bytes = s.save();
            s.restore(&bytes).unwrap();
            let _ = s.restore(&bytes[..bytes.len() / 2]);
        }
    }
    println!("no_input_panics: {accepted} of 20000 draws accepted");
    assert!(accepted > 1000);
}
