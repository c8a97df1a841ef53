//! The roll model against closed-form solutions, the co-simulation loop with an emulated
//! frozen-fluid tank under the Jacobi exchange (and under a tank-first host, which is not
//! this model's exchange), and bad inputs.
//! Run with `--nocapture` to see the measured figures each test prints.

use slosh_ship_roll::model::{ShipParams, ShipRoll, TankMotion};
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
        moment_is_step_mean: true,
        extrapolate_tank_moment: false,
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
/// ship with the frozen fluid at μ = 2 (B44 = 1.1729e6 N m s/rad whatever μ). Wave 1e5 N m
/// at Tw = 15 s, no ramp; φ0 = 0.05 rad. `step_mean`: the moment output the ship assumes.
fn loop_ship(mu: f64, rigid_fluid_on_lhs: bool, step_mean: bool) -> ShipParams {
    let mut p = ShipParams {
        fluid_mass: 2.0e5,
        fluid_cg_x: 0.5,
        fluid_cg_y: 1.5,
        fluid_inertia: mu * 1.5e7,
        wave_moment: 1.0e5,
        wave_period: 15.0,
        rigid_fluid_on_lhs,
        moment_is_step_mean: step_mean,
        phi0: 0.05,
        ..ship()
    };
    let i = p.inertia + p.added_inertia + 2.0 * 1.5e7;
    let c = p.restoring - p.fluid_mass * p.g * p.fluid_cg_y;
    p.damping = 2.0 * 0.05 * (i * c).sqrt();
    p
}

/// The loop case without wave and x_G (a linear, homogeneous loop), without the remedy.
fn free_loop_ship(mu: f64, step_mean: bool) -> ShipParams {
    ShipParams {
        wave_moment: 0.0,
        fluid_cg_x: 0.0,
        ..loop_ship(mu, false, step_mean)
    }
}

/// The frozen fluid's moment about O, linearised: −I_f α − C_f θ − m_f g x_G.
fn frozen_moment(p: &ShipParams, theta: f64, alpha: f64) -> f64 {
    let cf = -p.fluid_mass * p.g * p.fluid_cg_y;
    -p.fluid_inertia * alpha - cf * theta - p.fluid_mass * p.g * p.fluid_cg_x
}

/// Which moment output of the tank FMU the emulated host connects to the ship.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Output {
    /// `moment.z.mean`: the mean over the tank's last step.
    Mean,
    /// `moment.z`: the value at the end of the tank's last step.
    End,
}

/// An emulated tank FMU holding a frozen fluid (its fluid parameters from `p`). It steps
/// from one communication point to the next with the motion it was sent at the first,
/// following θ(s) = θ + ω s + α s²/2, and outputs at the second the frozen fluid's moment
/// along that path: its mean or its end value. Before its first step (h = 0) both are the
/// load of the initial motion.
#[derive(Clone, Debug, PartialEq)]
struct FrozenTank {
    p: ShipParams,
    theta: f64,
    omega: f64,
    alpha: f64,
    h: f64,
}

impl FrozenTank {
    /// Initialised with the ship's initial outputs.
    fn new(p: ShipParams, ship: &ShipRoll) -> FrozenTank {
        let m = ship.tank_motion();
        FrozenTank {
            p,
            theta: m.theta,
            omega: m.omega,
            alpha: m.alpha,
            h: 0.0,
        }
    }

    /// The output at the current communication point.
    fn output(&self, out: Output) -> f64 {
        let (w, a) = match out {
            Output::Mean => (self.h / 2.0, self.h * self.h / 6.0),
            Output::End => (self.h, self.h * self.h / 2.0),
        };
        frozen_moment(
            &self.p,
            self.theta + self.omega * w + self.alpha * a,
            self.alpha,
        )
    }

    /// Steps over h with the motion it is sent at the start of the step.
    fn step(&mut self, m: TankMotion, h: f64) {
        (self.theta, self.omega, self.alpha, self.h) = (m.theta, m.omega, m.alpha, h);
    }
}

/// One communication step of a Jacobi host: both exchange at t_n, then both step over h.
fn jacobi_step(
    ship: &mut ShipRoll,
    tank: &mut FrozenTank,
    out: Output,
    h: f64,
) -> Result<(), String> {
    let moment = tank.output(out);
    let sent = ship.tank_motion();
    ship.step(h, moment)?;
    tank.step(sent, h);
    Ok(())
}

/// One communication step of a host that steps the tank first and hands the ship the fresh
/// moment, computed for the motion the ship gives now (the frozen fluid at that motion).
fn tank_first_step(ship: &mut ShipRoll, p: &ShipParams, h: f64) -> Result<(), String> {
    let m = ship.tank_motion();
    ship.step(h, frozen_moment(p, m.theta, m.alpha))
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

/// Closes the Jacobi loop with the frozen tank over the given step lengths; returns the
/// largest |φ − φ_exact| over the run relative to the largest |φ_exact|, φ_exact of the
/// ship with the frozen fluid.
fn loop_error(p: ShipParams, out: Output, steps: impl IntoIterator<Item = f64>) -> f64 {
    let mut s = ShipRoll::new(p).unwrap();
    let mut tank = FrozenTank::new(p, &s);
    let (mut err, mut scale): (f64, f64) = (0.0, 0.0);
    for h in steps {
        jacobi_step(&mut s, &mut tank, out, h).unwrap();
        let e = exact(&p, s.time());
        err = err.max((s.phi() - e).abs());
        scale = scale.max(e.abs());
    }
    err / scale
}

/// Steps of h up to t_end.
fn uniform(h: f64, t_end: f64) -> impl Iterator<Item = f64> {
    std::iter::repeat_n(h, (t_end / h).round() as usize)
}

#[test]
fn jacobi_remedy_is_exact_for_a_frozen_fluid() {
    // The first φ'' sent is that of the ship with the frozen fluid, either way.
    for on_lhs in [false, true] {
        let p = loop_ship(2.0, on_lhs, true);
        let i = p.inertia + p.added_inertia + p.fluid_inertia;
        let c = p.restoring - p.fluid_mass * p.g * p.fluid_cg_y;
        let a0 = (-p.fluid_mass * p.g * p.fluid_cg_x - c * p.phi0) / i;
        let got = ShipRoll::new(p).unwrap().tank_motion().alpha;
        assert!((got / a0 - 1.0).abs() < 1e-15, "{got} vs {a0}");
    }
    // The switch matching the output connected: the subtraction is the tank's frozen moment
    // along the very path it followed, M_slosh = 0 up to rounding, and only RK4 (sub-steps
    // of h/10, ω dt ≤ 2.6e-4) and rounding remain.
    let mut worst: f64 = 0.0;
    for (mu, extrapolate) in [(2.0, false), (10.0, false), (2.0, true), (10.0, true)] {
        for (out, mean) in [(Output::Mean, true), (Output::End, false)] {
            // The frozen fluid leaves a constant held moment, which the extrapolation keeps.
            let p = ShipParams {
                extrapolate_tank_moment: extrapolate,
                ..loop_ship(mu, true, mean)
            };
            let e10 = loop_error(p, out, uniform(0.01, 60.0));
            let e5 = loop_error(p, out, uniform(0.005, 60.0));
            // Steps of varying length: 4, 13, 7, 10 ms in turn (the tank's step length is
            // the one remembered).
            let varied = [0.004, 0.013, 0.007, 0.01].into_iter().cycle().take(6400);
            let ev = loop_error(p, out, varied);
            println!(
                "Jacobi, remedy, μ = {mu}, output {out:?}, matching switch, extrapolation \
                 {extrapolate}: relative error h = 10 ms {e10:.2e}, 5 ms {e5:.2e}, varied \
                 steps {ev:.2e}"
            );
            worst = worst.max(e10).max(e5).max(ev);
        }
    }
    // Measured at most 7.4e-13: rounding in the exact solution and in the 6e3 to 1.2e4
    // steps.
    assert!(worst < 1e-11, "worst {worst:e}");
}

#[test]
fn jacobi_remedy_with_the_mismatched_switch_is_first_order() {
    // The tank reports the mean, the ship assumes the end value: the residual is
    // M_slosh = −C_f (θ̄ − θ(h)) = C_f (ω_p h/2 + α_p h²/3), a lagged spring of first order
    // in h.
    for mu in [2.0, 10.0] {
        let p = loop_ship(mu, true, false);
        let e10 = loop_error(p, Output::Mean, uniform(0.01, 60.0));
        let e5 = loop_error(p, Output::Mean, uniform(0.005, 60.0));
        let order = (e10 / e5).log2();
        println!(
            "Jacobi, remedy, μ = {mu}, mean reported, end assumed: relative error \
             h = 10 ms {e10:.3e}, 5 ms {e5:.3e}, observed order {order:.4}"
        );
        // Measured 2.61e-3 and 1.31e-3 at μ = 2 (order 0.996), 9.8e-4 and 4.9e-4 at μ = 10
        // (order 0.999).
        assert!(e10 < 1e-2 && e10 > 1e-4, "{e10:e}");
        assert!((order - 1.0).abs() < 0.02, "order {order}");
    }
}

/// Fits f_{n+2} = P f_{n+1} + Q f_n, f the fourth difference of α (which leaves the roll
/// mode at (ω h)⁴ ≤ 1e-8 and the step-frequency pair at 4), over the last `window` values
/// of `alphas`; the pair is then λ² − P λ − Q = 0: returns (|λ| = sqrt(−Q), Re λ = P/2,
/// the fit's relative rms residual).
fn parasitic_pair(alphas: &[f64], window: usize) -> (f64, f64, f64) {
    let f: Vec<f64> = alphas
        .windows(5)
        .map(|a| a[4] - 4.0 * a[3] + 6.0 * a[2] - 4.0 * a[1] + a[0])
        .collect();
    let f = &f[f.len() - window..];
    // Scaled to the last value so that growing windows do not overflow the sums.
    let scale = f[f.len() - 1].abs().max(f[f.len() - 2].abs());
    let (mut s11, mut s12, mut s22, mut y1, mut y2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for w in f.windows(3) {
        let (a, b, y) = (w[1] / scale, w[0] / scale, w[2] / scale);
        s11 += a * a;
        s12 += a * b;
        s22 += b * b;
        y1 += a * y;
        y2 += b * y;
    }
    let det = s11 * s22 - s12 * s12;
    let pp = (y1 * s22 - y2 * s12) / det;
    let q = (s11 * y2 - s12 * y1) / det;
    let (mut res, mut norm) = (0.0, 0.0);
    for w in f.windows(3) {
        let (a, b, y) = (w[1] / scale, w[0] / scale, w[2] / scale);
        res += (y - pp * a - q * b).powi(2);
        norm += y * y;
    }
    ((-q).sqrt(), pp / 2.0, (res / norm).sqrt())
}

/// A free Jacobi run of the loop without the remedy (no wave, no x_G, φ0 = 0.05 rad):
/// the φ'' output at every point, t = 0 included, until `n` steps or the first refused step.
fn free_jacobi_run(mu: f64, h: f64, out: Output, n: usize) -> (Vec<f64>, Option<String>) {
    let p = free_loop_ship(mu, out == Output::Mean);
    let mut s = ShipRoll::new(p).unwrap();
    let mut tank = FrozenTank::new(p, &s);
    let mut alphas = vec![s.tank_motion().alpha];
    for _ in 0..n {
        if let Err(e) = jacobi_step(&mut s, &mut tank, out, h) {
            return (alphas, Some(e));
        }
        alphas.push(s.tank_motion().alpha);
    }
    (alphas, None)
}

/// Complex numbers as (re, im), for [`predicted_pair`].
fn cmul(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0)
}

fn cinv(a: (f64, f64)) -> (f64, f64) {
    let d = a.0 * a.0 + a.1 * a.1;
    (a.0 / d, -a.1 / d)
}

/// The parasitic pair of the Jacobi loop without the remedy, to second order in h.
///
/// The ship's step n takes M_n = −I_f α_{n−1} − C_f θ_{n−1} (the tank followed the motion
/// of t_{n−1}), and α_{n+1} = (M_n − B44 ω_{n+1} − C44 φ_{n+1})/(I44 + A44). Modes λⁿ give
/// λ² = −(μ + c_f a)(1 − λ g(λ)) − λ k(λ), with β = B44 h/I, c = C44 h²/I, c_f = C_f h²/I
/// (I = I44 + A44), u = 1/(λ − 1), g = β u + c (u/2 + u²) the response of B44 ω + C44 φ to
/// the held moment, k = c_f ((1/2 + w) u + u²) that of the tank's C_f θ, (w, a) = (1/2, 1/6)
/// for the mean and (1, 1/2) for the end value. At leading order λ² = −μ: the inertia
/// arrives two steps after the α it answers. The right-hand side is evaluated at
/// λ = i sqrt(μ); to first order |λ|² = μ / (1 + β μ/(1 + μ)), Re λ = −β μ/(2 (1 + μ)).
/// Returns (|λ|, Re λ) of the root near i sqrt(μ).
fn predicted_pair(mu: f64, h: f64, out: Output) -> (f64, f64) {
    let p = free_loop_ship(mu, out == Output::Mean);
    let i = p.inertia + p.added_inertia;
    let beta = p.damping * h / i;
    let c = p.restoring * h * h / i;
    let cf = -p.fluid_mass * p.g * p.fluid_cg_y * h * h / i;
    let (w, a) = match out {
        Output::Mean => (0.5, 1.0 / 6.0),
        Output::End => (1.0, 0.5),
    };
    let l0 = (0.0, mu.sqrt());
    let u = cinv((l0.0 - 1.0, l0.1));
    let u2 = cmul(u, u);
    let g = (
        beta * u.0 + c * (u.0 / 2.0 + u2.0),
        beta * u.1 + c * (u.1 / 2.0 + u2.1),
    );
    let k = (cf * ((0.5 + w) * u.0 + u2.0), cf * ((0.5 + w) * u.1 + u2.1));
    let (lg, lk) = (cmul(l0, g), cmul(l0, k));
    let m = mu + cf * a;
    let l2 = (-m * (1.0 - lg.0) - lk.0, m * lg.1 - lk.1);
    // The square root near i sqrt(μ): |λ| = |λ²|^½, arg λ = arg(λ²)/2 with arg(λ²) near π.
    let modulus = l2.0.hypot(l2.1).sqrt();
    let arg = l2.1.atan2(l2.0).rem_euclid(2.0 * PI) / 2.0;
    (modulus, modulus * arg.cos())
}

/// μ* from [`predicted_pair`] at |λ| = 1: 1 + β/2 − c/4 − c_f a − c_f (w/2 − 1/4).
fn predicted_threshold(h: f64, out: Output) -> f64 {
    let p = free_loop_ship(1.0, out == Output::Mean);
    let i = p.inertia + p.added_inertia;
    let beta = p.damping * h / i;
    let c = p.restoring * h * h / i;
    let cf = -p.fluid_mass * p.g * p.fluid_cg_y * h * h / i;
    let (w, a) = match out {
        Output::Mean => (0.5, 1.0 / 6.0),
        Output::End => (1.0, 0.5),
    };
    1.0 + beta / 2.0 - c / 4.0 - cf * a - cf * (w / 2.0 - 0.25)
}

#[test]
fn jacobi_loop_without_the_remedy_diverges() {
    let h = 0.01;
    for out in [Output::Mean, Output::End] {
        let (alphas, failed) = free_jacobi_run(2.0, h, out, 5000);
        // λ² ≈ −μ: φ'' changes sign every second step (a period of 4h).
        let n = alphas.len();
        let last = &alphas[n - 201..];
        let alternates = last.windows(3).all(|w| w[0] * w[2] < 0.0);
        let (growth, re, resid) = parasitic_pair(&alphas, 200);
        let (g_pred, re_pred) = predicted_pair(2.0, h, out);
        // First order: |λ|² = μ / (1 + β μ/(1 + μ)), β = B44 h/(I44 + A44).
        let beta = free_loop_ship(2.0, true).damping * h / 1.5e7;
        let first_order = (2.0 / (1.0 + beta * 2.0 / 3.0)).sqrt();
        println!(
            "Jacobi, no remedy, μ = 2, h = 10 ms, output {out:?}: φ''_(n+2)/φ''_n < 0: \
             {alternates}; |λ| = {growth:.9} (predicted {g_pred:.9}, first order \
             {first_order:.6}), Re λ = {re:.4e} (predicted {re_pred:.4e}), fit residual \
             {resid:.1e}; ended at t = {:.2} s by: {}",
            (n - 1) as f64 * h,
            failed.as_deref().unwrap_or("(no error)")
        );
        assert!(alternates, "no 4h oscillation");
        assert!(resid < 1e-9, "fit residual {resid:e}");
        // Measured 1.7e-8 from the second-order |λ| (the first order is 3e-6 off for the end
        // value), and Re λ 7e-4 from its second-order value (the first order is 6 % off).
        assert!((growth / g_pred - 1.0).abs() < 1e-7, "growth {growth}");
        assert!((re / re_pred - 1.0).abs() < 5e-3, "Re λ {re}");
        // The tank's moment overflows first (I_f α), or the state does.
        let e = failed.expect("the diverging loop is refused once it overflows");
        assert!(
            e.starts_with("tank_moment must be finite") || e.contains("non-finite"),
            "{e}"
        );
    }
}

/// |λ| of the step-frequency pair of a free Jacobi run without the remedy: fitted over the
/// last 1000 of 4000 steps.
fn measured_growth(mu: f64, h: f64, out: Output) -> f64 {
    let (alphas, failed) = free_jacobi_run(mu, h, out, 4000);
    assert!(failed.is_none(), "{failed:?}");
    let (growth, _, resid) = parasitic_pair(&alphas, 1000);
    assert!(resid < 1e-5, "μ = {mu}, h = {h}: fit residual {resid:e}");
    growth
}

#[test]
fn instability_threshold_of_the_jacobi_loop() {
    let mut worst: f64 = 0.0;
    for out in [Output::Mean, Output::End] {
        for h in [0.005, 0.01, 0.02] {
            // Bisection on μ for |λ| = 1, between a stable and an unstable loop.
            let (mut lo, mut hi) = (1.0, 1.01);
            assert!(measured_growth(lo, h, out) < 1.0);
            assert!(measured_growth(hi, h, out) > 1.0);
            for _ in 0..30 {
                let m = 0.5 * (lo + hi);
                if measured_growth(m, h, out) > 1.0 {
                    hi = m;
                } else {
                    lo = m;
                }
            }
            let mu = 0.5 * (lo + hi);
            let predicted = predicted_threshold(h, out);
            let b_h = free_loop_ship(1.0, true).damping * h / 1.5e7;
            let rel = (mu - predicted) / (predicted - 1.0);
            println!(
                "Jacobi threshold I_f/(I44+A44), output {out:?}, h = {} ms: {mu:.9} \
                 (second order {predicted:.9}, off by {rel:.1e} of μ* − 1; \
                 1 + B44 h/(2 (I44+A44)) = {:.9})",
                h * 1e3,
                1.0 + b_h / 2.0
            );
            worst = worst.max(rel.abs());
        }
    }
    assert!(worst < 5e-3, "worst {worst:e}");
}

#[test]
fn a_tank_first_host_is_not_this_models_exchange() {
    // Handed the fresh moment for its current motion, the model still subtracts the frozen
    // moment of the previous point: M_slosh = −I_f (α_n − α_{n−1}) − C_f (…) and, with
    // μ' = I_f/(I44 + A44 + I_f), α_{n+1} ≈ −μ' (α_n − α_{n−1}): λ² + μ' λ − μ' = 0, whose
    // root λ = −(μ' + sqrt(μ'² + 4 μ'))/2 leaves the unit circle at μ' = 1/2, I_f = I44 + A44.
    let h = 0.01;
    let p = loop_ship(2.0, true, true);
    let mut s = ShipRoll::new(p).unwrap();
    let mut alphas = vec![s.tank_motion().alpha];
    let mut failed = None;
    for _ in 0..10_000 {
        if let Err(e) = tank_first_step(&mut s, &p, h) {
            failed = Some(e);
            break;
        }
        alphas.push(s.tank_motion().alpha);
    }
    let n = alphas.len();
    let last = &alphas[n - 101..];
    let flips = last.windows(2).all(|w| w[0] * w[1] < 0.0);
    let growth = (last[100].abs() / last[0].abs()).powf(1.0 / 100.0);
    let mp: f64 = 2.0 / 3.0;
    let predicted = (mp + (mp * mp + 4.0 * mp).sqrt()) / 2.0;
    println!(
        "tank-first host, remedy, μ = 2, h = 10 ms: φ'' alternates each step: {flips}, \
         grows ×{growth:.6} a step (zeroth order {predicted:.6}); ended at t = {:.2} s by: {}",
        s.time(),
        failed.as_deref().unwrap_or("(no error)")
    );
    assert!(flips, "no step-frequency oscillation");
    // Measured 1e-4 below: the O(B44 h/I) corrections.
    assert!((growth / predicted - 1.0).abs() < 1e-3, "growth {growth}");
    assert!(
        failed.is_some(),
        "the diverging loop is refused once it overflows"
    );
}

/// How the tank of a tank-first host answers the motion it is sent for a step of h (not
/// this model's exchange; without the remedy the ship does not use its memory, so these
/// figures hold for it).
#[derive(Clone, Copy, Debug)]
enum Fresh {
    /// The moment for the motion it was sent (θ_k, α_k).
    AsSent,
    /// The mean over the step along the extrapolated path θ_k + ω_k s + α_k s²/2.
    StepMean,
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

/// The one-step map of a tank-first loop without the remedy, on (φ, φ', φ'') sent to the
/// tank: built column by column from the model itself (wave and x_G off so that it is
/// linear).
fn tank_first_map(mu: f64, h: f64, tank: Fresh) -> [[f64; 3]; 3] {
    let p = free_loop_ship(mu, true);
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
        Fresh::AsSent => (0.0, 0.0),
        Fresh::StepMean => (h / 2.0, h * h / 6.0),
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

#[test]
fn instability_threshold_of_a_tank_first_loop() {
    let b_over_i = free_loop_ship(1.0, true).damping / 1.5e7;
    for tank in [Fresh::AsSent, Fresh::StepMean] {
        for h in [0.005, 0.01, 0.02] {
            let (mut lo, mut hi) = (0.5, 2.0);
            assert!(spectral_radius(tank_first_map(lo, h, tank)) < 1.0);
            assert!(spectral_radius(tank_first_map(hi, h, tank)) > 1.0);
            for _ in 0..60 {
                let m = 0.5 * (lo + hi);
                if spectral_radius(tank_first_map(m, h, tank)) > 1.0 {
                    hi = m;
                } else {
                    lo = m;
                }
            }
            let mu = 0.5 * (lo + hi);
            // The parasitic root is λ ≈ −μ / (1 + (B44 h/(I44 + A44)) μ/(1 + μ)): |λ| = 1
            // at μ = 1 + B44 h / (2 (I44 + A44)) + O(h²).
            let predicted = 1.0 + b_over_i * h / 2.0;
            println!(
                "tank-first threshold I_f/(I44+A44), no remedy, tank {tank:?}, h = {} ms: \
                 {mu:.7} (1 + B44 h/(2 (I44+A44)) = {predicted:.7})",
                h * 1e3
            );
            assert!(
                (mu - predicted).abs() < 0.1 * (predicted - 1.0),
                "{mu} vs {predicted}"
            );
        }
    }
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
    // The switches change nothing in what is valid.
    for (on_lhs, mean) in [(false, true), (true, false), (false, false)] {
        ShipParams {
            rigid_fluid_on_lhs: on_lhs,
            moment_is_step_mean: mean,
            ..ship()
        }
        .validate()
        .unwrap();
    }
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
    let p = ShipParams {
        extrapolate_tank_moment: true,
        ..loop_ship(2.0, true, true)
    };
    let run = |s: &mut ShipRoll, tank: &mut FrozenTank, n: usize| -> Vec<[u64; 4]> {
        (0..n)
            .map(|_| {
                jacobi_step(s, tank, Output::Mean, 0.01).unwrap();
                let k = s.tank_motion();
                [s.time(), k.theta, k.omega, k.alpha].map(f64::to_bits)
            })
            .collect()
    };
    // Layout v3: 8 + 4 + 14·8 + 3 + 8·8 + 1 + 2·8 bytes; the state from byte 127 on.
    const STATE: usize = 12 + 14 * 8 + 3;
    let mut a = ShipRoll::new(p).unwrap();
    let mut tank_a = FrozenTank::new(p, &a);
    // Before the first step too (the remembered motion is the initial one, length 0).
    let at_start = a.save();
    assert_eq!(at_start.len(), 208);
    let mut z = ShipRoll::new(ship()).unwrap();
    z.restore(&at_start).unwrap();
    assert_eq!(z, a);

    run(&mut a, &mut tank_a, 137);
    let bytes = a.save();
    let tank_at_save = tank_a.clone();
    let first = run(&mut a, &mut tank_a, 200);
    // Into the same instance and into one with other parameters and state.
    let mut b = ShipRoll::new(ShipParams {
        moment_is_step_mean: false,
        ..ship()
    })
    .unwrap();
    b.step(0.3, 5.0).unwrap();
    b.restore(&bytes).unwrap();
    a.restore(&bytes).unwrap();
    assert_eq!(a, b);
    assert_eq!(b.params(), &p);
    assert_eq!(run(&mut a, &mut tank_at_save.clone(), 200), first);
    assert_eq!(run(&mut b, &mut tank_at_save.clone(), 200), first);
    assert_eq!(a.save(), b.save());

    // The remembered motion is part of the state: the same (t, φ, φ', φ'') with another
    // previous φ'' takes another step.
    let mut v = bytes.clone();
    let prev_alpha = f64::from_le_bytes(v[STATE + 48..STATE + 56].try_into().unwrap());
    v[STATE + 48..STATE + 56].copy_from_slice(&(prev_alpha * 1.5).to_le_bytes());
    let mut c = ShipRoll::new(p).unwrap();
    c.restore(&v).unwrap();
    assert_ne!(
        run(&mut c, &mut tank_at_save.clone(), 1),
        first[..1].to_vec()
    );
    // So is the last exchanged moment the extrapolation starts from.
    let mut v = bytes.clone();
    let held = f64::from_le_bytes(v[STATE + 65..STATE + 73].try_into().unwrap());
    v[STATE + 65..STATE + 73].copy_from_slice(&(held + 1e3).to_le_bytes());
    let mut c = ShipRoll::new(p).unwrap();
    c.restore(&v).unwrap();
    assert_ne!(
        run(&mut c, &mut tank_at_save.clone(), 1),
        first[..1].to_vec()
    );

    // Truncated, extended, foreign and corrupted bytes are refused, the state kept.
    let keep = a.save();
    let mut bad: Vec<(&str, Vec<u8>)> = vec![
        ("bytes", bytes[..bytes.len() - 1].to_vec()),
        ("bytes", bytes[..0].to_vec()),
        ("bytes", bytes[..11].to_vec()),
        ("bytes", [bytes.as_slice(), &[0]].concat()),
    ];
    let mut v = bytes.clone();
    v[0] ^= 1;
    bad.push(("leading bytes", v));
    // A version-1 state (157 bytes: one switch byte, no remembered motion), and the v1
    // number on a v2 length.
    let mut v = bytes[..157].to_vec();
    v[8..12].copy_from_slice(&1u32.to_le_bytes());
    bad.push(("layout version 1,", v.clone()));
    v.resize(190, 0);
    bad.push(("layout version 1,", v));
    // A version-2 state (190 bytes: two switch bytes, no remembered exchanged moment).
    let mut v = bytes[..190].to_vec();
    v[8..12].copy_from_slice(&2u32.to_le_bytes());
    bad.push(("layout version 2,", v));
    let mut v = bytes.clone();
    v[8] = 4;
    bad.push(("layout version 4,", v));
    let mut v = bytes.clone();
    v[12..20].copy_from_slice(&(-1.0f64).to_le_bytes()); // inertia
    bad.push(("inertia", v));
    let mut v = bytes.clone();
    v[12 + 14 * 8] = 7;
    bad.push(("switch byte rigid_fluid_on_lhs", v));
    let mut v = bytes.clone();
    v[12 + 14 * 8 + 1] = 2;
    bad.push(("switch byte moment_is_step_mean", v));
    let mut v = bytes.clone();
    v[12 + 14 * 8 + 2] = 9;
    bad.push(("switch byte extrapolate_tank_moment", v));
    let mut v = bytes.clone();
    v[STATE + 64] = 2;
    bad.push(("last exchanged moment present", v));
    let mut v = bytes.clone();
    v[STATE + 65..STATE + 73].copy_from_slice(&f64::NAN.to_le_bytes());
    bad.push(("the last exchanged moment", v));
    let mut v = bytes.clone();
    v[STATE + 73..STATE + 81].copy_from_slice(&2.0f64.to_le_bytes()); // after t = 1.37 s
    bad.push(("the time at most t", v));
    let mut v = bytes.clone();
    v[STATE + 24..STATE + 32].copy_from_slice(&f64::NAN.to_le_bytes()); // φ''
    bad.push(("phi_ddot must be finite", v));
    let mut v = bytes.clone();
    v[STATE + 32..STATE + 40].copy_from_slice(&f64::INFINITY.to_le_bytes());
    bad.push(("previous phi must be finite", v));
    let mut v = bytes.clone();
    v[STATE + 48..STATE + 56].copy_from_slice(&f64::NAN.to_le_bytes());
    bad.push(("previous phi_ddot must be finite", v));
    for h_prev in [-0.01, 1.38] {
        // t = 1.37 s at the save.
        let mut v = bytes.clone();
        v[STATE + 56..STATE + 64].copy_from_slice(&f64::to_le_bytes(h_prev));
        bad.push(("previous step length must be in [0, t", v));
    }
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
        p.moment_is_step_mean = k % 3 == 0;
        p.extrapolate_tank_moment = k % 5 < 2;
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

/// A one-mode linear tank in the time domain (the first mode of tools/roll_linear.py for the
/// coupling tank: 0.6 m, 0.06 m of water, axis at the bottom centre), stepped as the tank
/// FMU is: along θ + ω s + α s²/2 over each step, reporting the step's mean moment
/// M = −I_f θ'' + m g y_G θ − a β'' − b β with β'' + 2ξσβ' + σ²β = −(q θ'' + r θ).
struct SloshingTank {
    beta: f64,
    beta_dot: f64,
    mean: f64,
}

const SLOSH: (f64, f64, f64, f64, f64, f64) = (
    0.035648,  // a = ρ b Ω_1 [kg m]
    -715.64,   // b = ρ g b X_1 [N]
    1.8929e-4, // q = (2 k t / L) Ω_1
    -3.8000,   // r = (2 k t / L) g X_1 [1/s² per rad]
    3.95298,   // σ_1 [rad/s]
    0.05,      // ξ_1
);

impl SloshingTank {
    fn moment(p: &ShipParams, th: f64, thdd: f64, b: f64, bd: f64) -> f64 {
        let (a, bb, q, r, sigma, xi) = SLOSH;
        let bdd = -2.0 * xi * sigma * bd - sigma * sigma * b - (q * thdd + r * th);
        -p.fluid_inertia * thdd + p.fluid_mass * p.g * p.fluid_cg_y * th - a * bdd - bb * b
    }

    fn step(&mut self, p: &ShipParams, m: TankMotion, h: f64) {
        let (_, _, q, r, sigma, xi) = SLOSH;
        let n = (h / 1e-3).ceil().max(1.0) as usize;
        let dt = h / n as f64;
        let f = |s: f64, b: f64, bd: f64| {
            let th = m.theta + m.omega * s + m.alpha * s * s / 2.0;
            let bdd = -2.0 * xi * sigma * bd - sigma * sigma * b - (q * m.alpha + r * th);
            (bd, bdd, Self::moment(p, th, m.alpha, b, bd))
        };
        let (mut b, mut bd, mut total) = (self.beta, self.beta_dot, 0.0);
        for j in 0..n {
            let s0 = j as f64 * dt;
            let k1 = f(s0, b, bd);
            let k2 = f(s0 + dt / 2.0, b + dt / 2.0 * k1.0, bd + dt / 2.0 * k1.1);
            let k3 = f(s0 + dt / 2.0, b + dt / 2.0 * k2.0, bd + dt / 2.0 * k2.1);
            let k4 = f(s0 + dt, b + dt * k3.0, bd + dt * k3.1);
            b += dt / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
            bd += dt / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
            total += dt / 6.0 * (k1.2 + 2.0 * k2.2 + 2.0 * k3.2 + k4.2);
        }
        (self.beta, self.beta_dot, self.mean) = (b, bd, total / h);
    }
}

/// The coupling case of docs/COUPLING.md with the one-mode tank: the exact steady roll
/// amplitude per unit wave moment at ν, 1/|C − ν² I + i ν B − K(ν)|.
fn sloshing_exact(p: &ShipParams, nu: f64) -> f64 {
    let (a, bb, q, r, sigma, xi) = SLOSH;
    // K = I_f ν² + m g y_G − (a ν² − b)(r − q ν²)/D, D = σ² − ν² + 2 i ξ σ ν (complex).
    let (dr, di) = (sigma * sigma - nu * nu, 2.0 * xi * sigma * nu);
    let num = (a * nu * nu - bb) * (r - q * nu * nu);
    let dd = dr * dr + di * di;
    let (kr, ki) = (
        p.fluid_inertia * nu * nu + p.fluid_mass * p.g * p.fluid_cg_y - num * dr / dd,
        num * di / dd,
    );
    let i = p.inertia + p.added_inertia;
    let (re, im) = (p.restoring - nu * nu * i - kr, nu * p.damping - ki);
    1.0 / (re * re + im * im).sqrt()
}

/// Steady roll amplitude of the Jacobi loop with the one-mode tank at ν over 80–120 s
/// (least squares on 1, cos ν t, sin ν t).
fn sloshing_loop_amplitude(p: ShipParams, nu: f64, h: f64) -> f64 {
    let mut ship = ShipRoll::new(p).unwrap();
    let mut tank = SloshingTank {
        beta: 0.0,
        beta_dot: 0.0,
        mean: SloshingTank::moment(&p, p.phi0, ship.tank_motion().alpha, 0.0, 0.0),
    };
    let n = (120.0 / h).round() as usize;
    let (mut ata, mut atb) = ([[0.0f64; 3]; 3], [0.0f64; 3]);
    for _ in 0..n {
        let sent = ship.tank_motion();
        ship.step(h, tank.mean).unwrap();
        tank.step(&p, sent, h);
        let t = ship.time();
        if t >= 80.0 {
            let row = [1.0, (nu * t).cos(), (nu * t).sin()];
            for i in 0..3 {
                for j in 0..3 {
                    ata[i][j] += row[i] * row[j];
                }
                atb[i] += row[i] * ship.phi();
            }
        }
    }
    // 3×3 normal equations by Cramer's rule.
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(ata);
    let coef = |k: usize| {
        let mut m = ata;
        for i in 0..3 {
            m[i][k] = atb[i];
        }
        det(m) / d
    };
    coef(1).hypot(coef(2))
}

/// The held moment is a step late: with a sloshing tank this lag is a phase error ν h in
/// the exchanged sloshing moment, which near a coupled peak shifts the damping and so the
/// amplitude, to first order in h. Extrapolated to the middle of the step it is held over,
/// the error is second order. Measured at the lower coupled peak of the tuned case
/// (ν = 0.84 ω_n; steady amplitude over 80–120 s against the exact frequency response).
#[test]
fn extrapolating_the_exchanged_moment_makes_the_lag_second_order() {
    let base = ShipParams {
        inertia: 100.0,
        added_inertia: 20.0,
        damping: 10.0,
        restoring: 1850.0,
        wave_moment: 1.0,
        fluid_mass: 36.0,
        fluid_cg_x: 0.0,
        fluid_cg_y: 0.03,
        fluid_inertia: 1.1232,
        phi0: 0.0,
        ..ship()
    };
    let omega_n = ((base.restoring - base.fluid_mass * base.g * base.fluid_cg_y)
        / (base.inertia + base.added_inertia + base.fluid_inertia))
        .sqrt();
    let nu = 0.84 * omega_n;
    let p = ShipParams {
        wave_period: 2.0 * PI / nu,
        ..base
    };
    let exact = sloshing_exact(&p, nu);
    let mut errors = Vec::new();
    for extrapolate in [false, true] {
        let q = ShipParams {
            extrapolate_tank_moment: extrapolate,
            ..p
        };
        let e: Vec<f64> = [0.02, 0.01, 0.005]
            .iter()
            .map(|&h| (sloshing_loop_amplitude(q, nu, h) / exact - 1.0).abs())
            .collect();
        let orders = [(e[0] / e[1]).log2(), (e[1] / e[2]).log2()];
        println!(
            "one-mode tank at 0.84 ω_n, extrapolation {extrapolate}: amplitude error at \
             20 / 10 / 5 ms {:.3e} / {:.3e} / {:.3e}, observed orders {:.3} / {:.3}",
            e[0], e[1], e[2], orders[0], orders[1]
        );
        errors.push((e, orders));
    }
    let (hold, hold_orders) = &errors[0];
    let (extr, extr_orders) = &errors[1];
    assert!(hold[1] > 0.01, "hold at 10 ms {:e}", hold[1]);
    assert!(
        hold_orders.iter().all(|o| (o - 1.0).abs() < 0.25),
        "{hold_orders:?}"
    );
    assert!(extr_orders[1] > 1.7, "{extr_orders:?}");
    assert!(extr[1] < 0.1 * hold[1], "{extr:?} vs {hold:?}");
}
