//! Tank motion: the kinematics of the tank at a time, from a prescribed law, a time table,
//! or a host that supplies them step by step.

use crate::error::{SceneError, SloshError};
use crate::particles::Vec2;
use crate::scene::{Dof, MotionSpec, Scene};
use std::f64::consts::PI;

/// Rigid tank kinematics: displacement of the tank origin (x, y), roll angle θ about the roll
/// axis, and their first and second time derivatives. SI units, θ counter-clockwise.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Kinematics {
    /// Displacement of the tank origin along x [m].
    pub x: f64,
    /// Displacement of the tank origin along y [m].
    pub y: f64,
    /// Roll angle about the roll axis, counter-clockwise [rad].
    pub theta: f64,
    /// Velocity along x [m/s].
    pub vx: f64,
    /// Velocity along y [m/s].
    pub vy: f64,
    /// Roll rate [rad/s].
    pub omega: f64,
    /// Acceleration along x [m/s²].
    pub ax: f64,
    /// Acceleration along y [m/s²].
    pub ay: f64,
    /// Roll acceleration [rad/s²].
    pub alpha: f64,
}

impl Kinematics {
    /// Field names, in the order of [`Kinematics::to_array`].
    pub const NAMES: [&'static str; 9] =
        ["x", "y", "theta", "vx", "vy", "omega", "ax", "ay", "alpha"];

    /// The nine values in the order of [`Kinematics::NAMES`].
    pub fn to_array(&self) -> [f64; 9] {
        [
            self.x, self.y, self.theta, self.vx, self.vy, self.omega, self.ax, self.ay, self.alpha,
        ]
    }
    /// Kinematics from nine values in the order of [`Kinematics::NAMES`].
    pub fn from_array(a: [f64; 9]) -> Self {
        Kinematics {
            x: a[0],
            y: a[1],
            theta: a[2],
            vx: a[3],
            vy: a[4],
            omega: a[5],
            ax: a[6],
            ay: a[7],
            alpha: a[8],
        }
    }
    /// Rejects NaN and infinities, linear accelerations beyond 1000 g and roll angles beyond
    /// ±π/2, naming the offending value.
    pub fn check(&self) -> Result<(), SloshError> {
        for (name, v) in Self::NAMES.iter().zip(self.to_array()) {
            if !v.is_finite() {
                return Err(SloshError::input(
                    format!("tank.{name}"),
                    format!("must be finite, got {v}"),
                ));
            }
        }
        if self.ax.hypot(self.ay) > 1000.0 * 9.81 {
            return Err(SloshError::input("tank.ax/ay", "acceleration above 1000 g"));
        }
        if self.theta.abs() > PI / 2.0 {
            return Err(SloshError::input(
                "tank.theta",
                format!("roll angle {} rad exceeds π/2", self.theta),
            ));
        }
        Ok(())
    }
    /// The motion over a step of length s from these kinematics, with constant acceleration:
    /// x + v s + a s²/2 (the FMU's extrapolation rule).
    pub fn extrapolate(&self, s: f64) -> Kinematics {
        Kinematics {
            x: self.x + self.vx * s + 0.5 * self.ax * s * s,
            y: self.y + self.vy * s + 0.5 * self.ay * s * s,
            theta: self.theta + self.omega * s + 0.5 * self.alpha * s * s,
            vx: self.vx + self.ax * s,
            vy: self.vy + self.ay * s,
            omega: self.omega + self.alpha * s,
            ..*self
        }
    }
    /// (cos θ, sin θ) of the roll angle.
    pub fn rotation(&self) -> (f64, f64) {
        (self.theta.cos(), self.theta.sin())
    }
    /// Inertial position of a tank point q (tank coordinates), roll axis at `c`.
    #[inline]
    pub fn to_inertial(&self, q: Vec2, c: Vec2) -> Vec2 {
        let (co, si) = self.rotation();
        let d = q - c;
        Vec2::new(
            self.x + c.x + co * d.x - si * d.y,
            self.y + c.y + si * d.x + co * d.y,
        )
    }
    /// Tank coordinates of an inertial point.
    #[inline]
    pub fn to_tank(&self, p: Vec2, c: Vec2) -> Vec2 {
        let (co, si) = self.rotation();
        let d = p - Vec2::new(self.x + c.x, self.y + c.y);
        Vec2::new(c.x + co * d.x + si * d.y, c.y - si * d.x + co * d.y)
    }
    /// Rotates a tank-axes vector to inertial axes.
    #[inline]
    pub fn rotate(&self, v: Vec2) -> Vec2 {
        let (co, si) = self.rotation();
        Vec2::new(co * v.x - si * v.y, si * v.x + co * v.y)
    }
    /// Rotates an inertial vector to tank axes.
    #[inline]
    pub fn unrotate(&self, v: Vec2) -> Vec2 {
        let (co, si) = self.rotation();
        Vec2::new(co * v.x + si * v.y, -si * v.x + co * v.y)
    }
    /// Inertial velocity of the material tank point q.
    #[inline]
    pub fn velocity_of(&self, q: Vec2, c: Vec2) -> Vec2 {
        let r = self.rotate(q - c);
        Vec2::new(self.vx - self.omega * r.y, self.vy + self.omega * r.x)
    }
    /// Every value is exactly zero: the tank at rest at its origin.
    pub fn is_still(&self) -> bool {
        self.to_array().iter().all(|v| *v == 0.0)
    }
}

/// Natural cubic spline through (t_k, y_k): position, velocity and acceleration continuous.
#[derive(Debug, Clone)]
pub struct Spline {
    t: Vec<f64>,
    y: Vec<f64>,
    m: Vec<f64>, // second derivatives at the knots
}

impl Spline {
    fn new(t: Vec<f64>, y: Vec<f64>) -> Spline {
        let n = t.len();
        let mut m = vec![0.0; n];
        if n > 2 {
            // Tridiagonal system for the interior second derivatives (Thomas algorithm).
            let mut c = vec![0.0; n];
            let mut d = vec![0.0; n];
            for i in 1..n - 1 {
                let h0 = t[i] - t[i - 1];
                let h1 = t[i + 1] - t[i];
                let a = h0 / 6.0;
                let b = (h0 + h1) / 3.0;
                let cc = h1 / 6.0;
                let rhs = (y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0;
                let denom = b - a * c[i - 1];
                c[i] = cc / denom;
                d[i] = (rhs - a * d[i - 1]) / denom;
            }
            for i in (1..n - 1).rev() {
                m[i] = d[i] - c[i] * m[i + 1];
            }
        }
        Spline { t, y, m }
    }
    /// (value, first, second derivative); constant extrapolation beyond the table.
    fn eval(&self, s: f64) -> (f64, f64, f64) {
        let n = self.t.len();
        if n == 1 || s <= self.t[0] {
            return (self.y[0], 0.0, 0.0);
        }
        if s >= self.t[n - 1] {
            return (self.y[n - 1], 0.0, 0.0);
        }
        let k = match self.t.binary_search_by(|v| v.partial_cmp(&s).unwrap()) {
            Ok(k) => k.min(n - 2),
            Err(k) => k - 1,
        };
        let h = self.t[k + 1] - self.t[k];
        let a = (self.t[k + 1] - s) / h;
        let b = (s - self.t[k]) / h;
        let (m0, m1) = (self.m[k], self.m[k + 1]);
        let v = a * self.y[k]
            + b * self.y[k + 1]
            + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * h * h / 6.0;
        let dv = (self.y[k + 1] - self.y[k]) / h
            + ((1.0 - 3.0 * a * a) * m0 + (3.0 * b * b - 1.0) * m1) * h / 6.0;
        let ddv = a * m0 + b * m1;
        (v, dv, ddv)
    }
}

/// A tank motion law.
#[derive(Debug, Clone)]
pub enum Motion {
    /// No motion: the tank stays at rest.
    Still,
    /// A sinusoid on one degree of freedom, ramped in (see [`MotionSpec::Sinusoidal`]).
    Sinusoidal {
        /// Degree of freedom that moves.
        dof: Dof,
        /// Amplitude [m] for sway/heave, [rad] for roll.
        amplitude: f64,
        /// Period [s].
        period: f64,
        /// Phase [rad].
        phase: f64,
        /// Ramp-in time [s] (0: no ramp).
        ramp: f64,
    },
    /// A time table: natural cubic splines of x, y and θ.
    Table([Spline; 3]),
    /// Host-supplied: kinematics given at `t0`, extrapolated with constant acceleration.
    External {
        /// Time at which `at_t0` was given [s].
        t0: f64,
        /// Kinematics at `t0`.
        at_t0: Kinematics,
    },
}

/// Ramp r(t) = ½(1 − cos(πt/T_r)) for t < T_r, with its derivatives.
fn ramp(t: f64, tr: f64) -> (f64, f64, f64) {
    if tr <= 0.0 || t >= tr {
        (1.0, 0.0, 0.0)
    } else if t <= 0.0 {
        (0.0, 0.0, 0.0)
    } else {
        let w = PI / tr;
        (
            0.5 * (1.0 - (w * t).cos()),
            0.5 * w * (w * t).sin(),
            0.5 * w * w * (w * t).cos(),
        )
    }
}

impl Motion {
    /// The motion law of a scene, reading and parsing its motion table if it has one.
    pub fn from_scene(scene: &Scene) -> Result<Motion, SceneError> {
        Ok(match &scene.motion {
            MotionSpec::None => Motion::Still,
            MotionSpec::Sinusoidal {
                dof,
                amplitude,
                period,
                phase,
                ramp,
            } => Motion::Sinusoidal {
                dof: *dof,
                amplitude: *amplitude,
                period: *period,
                phase: *phase,
                ramp: *ramp,
            },
            MotionSpec::Table { file } => {
                let path = match &scene.base_dir {
                    Some(d) => d.join(file),
                    None => file.into(),
                };
                let text = std::fs::read_to_string(&path).map_err(|e| SceneError::Io {
                    path: path.display().to_string(),
                    reason: e.to_string(),
                })?;
                Motion::Table(parse_table(&text).map_err(|r| {
                    SceneError::invalid("motion.file", format!("{}: {r}", path.display()))
                })?)
            }
            MotionSpec::External => Motion::External {
                t0: 0.0,
                at_t0: Kinematics::default(),
            },
        })
    }

    /// The tank is at rest: no motion, or external kinematics that are all zero.
    pub fn is_still(&self) -> bool {
        match self {
            Motion::Still => true,
            Motion::External { at_t0, .. } => at_t0.is_still(),
            _ => false,
        }
    }

    /// Period of the forcing, if any: Δt is capped so that one period takes ≥ 100 steps.
    pub fn period(&self) -> Option<f64> {
        match self {
            Motion::Sinusoidal { period, .. } => Some(*period),
            _ => None,
        }
    }

    /// Kinematics at time t [s].
    pub fn at(&self, t: f64) -> Kinematics {
        match self {
            Motion::Still => Kinematics::default(),
            Motion::Sinusoidal {
                dof,
                amplitude,
                period,
                phase,
                ramp: tr,
            } => {
                let w = 2.0 * PI / period;
                let arg = w * t + phase;
                let (s, ds, dds) = (
                    amplitude * arg.sin(),
                    amplitude * w * arg.cos(),
                    -amplitude * w * w * arg.sin(),
                );
                let (r, dr, ddr) = ramp(t, *tr);
                let (q, dq, ddq) = (r * s, dr * s + r * ds, ddr * s + 2.0 * dr * ds + r * dds);
                let mut k = Kinematics::default();
                match dof {
                    Dof::Sway => (k.x, k.vx, k.ax) = (q, dq, ddq),
                    Dof::Heave => (k.y, k.vy, k.ay) = (q, dq, ddq),
                    Dof::Roll => (k.theta, k.omega, k.alpha) = (q, dq, ddq),
                }
                k
            }
            Motion::Table(sp) => {
                let (x, vx, ax) = sp[0].eval(t);
                let (y, vy, ay) = sp[1].eval(t);
                let (theta, omega, alpha) = sp[2].eval(t);
                Kinematics {
                    x,
                    y,
                    theta,
                    vx,
                    vy,
                    omega,
                    ax,
                    ay,
                    alpha,
                }
            }
            Motion::External { t0, at_t0 } => at_t0.extrapolate(t - t0),
        }
    }
}

/// Parses a motion table: header `t,x,y,theta` (any order, `#` comments), strictly increasing t.
fn parse_table(text: &str) -> Result<[Spline; 3], String> {
    let mut lines = text
        .lines()
        .map(str::trim)
        .enumerate()
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let (_, header) = lines.next().ok_or("empty motion table")?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let find = |name: &str| cols.iter().position(|c| *c == name);
    let it = find("t").ok_or("header has no `t` column")?;
    let ix = find("x");
    let iy = find("y");
    let ith = find("theta");
    if ix.is_none() && iy.is_none() && ith.is_none() {
        return Err("header needs at least one of `x`, `y`, `theta`".into());
    }
    let mut t = Vec::new();
    let mut ys = [Vec::new(), Vec::new(), Vec::new()];
    for (ln, line) in lines {
        let vals: Result<Vec<f64>, _> = line.split(',').map(|v| v.trim().parse::<f64>()).collect();
        let vals = vals.map_err(|e| format!("line {}: {e}", ln + 1))?;
        if vals.len() != cols.len() {
            return Err(format!(
                "line {}: {} values for {} columns",
                ln + 1,
                vals.len(),
                cols.len()
            ));
        }
        if let Some(v) = vals.iter().find(|v| !v.is_finite()) {
            return Err(format!("line {}: non-finite value {v}", ln + 1));
        }
        if let Some(&last) = t.last() {
            if vals[it] <= last {
                return Err(format!(
                    "line {}: time {} does not increase",
                    ln + 1,
                    vals[it]
                ));
            }
        }
        t.push(vals[it]);
        for (k, col) in [ix, iy, ith].iter().enumerate() {
            ys[k].push(col.map(|c| vals[c]).unwrap_or(0.0));
        }
    }
    if t.len() < 2 {
        return Err("a motion table needs at least two rows".into());
    }
    if let Some(th) = ys[2].iter().find(|v| v.abs() > PI / 2.0) {
        return Err(format!("roll angle {th} rad exceeds π/2"));
    }
    // Finite rows can still overflow the interpolation (a time span or a slope beyond the
    // f64 range, e.g. t from −5e305 to 1.8e308): every spline must be finite, with its first
    // and second derivatives, at every knot and between them.
    if let Some(w) = t.windows(2).find(|w| !(w[1] - w[0]).is_finite()) {
        return Err(format!(
            "times {} and {} are too far apart to interpolate",
            w[0], w[1]
        ));
    }
    let [a, b, c] = ys;
    let splines = [
        Spline::new(t.clone(), a),
        Spline::new(t.clone(), b),
        Spline::new(t.clone(), c),
    ];
    for w in t.windows(2) {
        for s in [w[0], 0.5 * (w[0] + w[1]), w[1]] {
            for spline in &splines {
                let (y, dy, ddy) = spline.eval(s);
                if !(y.is_finite() && dy.is_finite() && ddy.is_finite()) {
                    return Err(format!(
                        "the interpolated motion is not finite at t = {s} (values or slopes beyond the f64 range)"
                    ));
                }
            }
        }
    }
    Ok(splines)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sinusoid_derivatives_are_consistent() {
        let m = Motion::Sinusoidal {
            dof: Dof::Sway,
            amplitude: 0.05,
            period: 1.5,
            phase: 0.0,
            ramp: 0.7,
        };
        let h = 1e-5;
        for &t in &[0.1, 0.5, 0.69, 1.0, 3.3] {
            let (a, b, c) = (m.at(t - h), m.at(t), m.at(t + h));
            assert!(((c.x - a.x) / (2.0 * h) - b.vx).abs() < 1e-6);
            assert!(((c.vx - a.vx) / (2.0 * h) - b.ax).abs() < 1e-4);
        }
    }

    #[test]
    fn spline_table_reproduces_a_smooth_motion() {
        let mut text = String::from("t,x,theta\n");
        for k in 0..=400 {
            let t = k as f64 * 0.01;
            text += &format!("{t},{},{}\n", 0.02 * (3.0 * t).sin(), 0.1 * (2.0 * t).cos());
        }
        let m = Motion::Table(parse_table(&text).unwrap());
        let k = m.at(1.234);
        assert!((k.x - 0.02 * (3.0f64 * 1.234).sin()).abs() < 1e-8);
        assert!((k.vx - 0.06 * (3.0f64 * 1.234).cos()).abs() < 1e-5);
        assert!((k.ax + 0.18 * (3.0f64 * 1.234).sin()).abs() < 1e-3);
        assert!((k.omega + 0.2 * (2.0f64 * 1.234).sin()).abs() < 1e-5);
    }

    #[test]
    fn bad_tables_are_rejected_with_the_line() {
        assert!(parse_table("").unwrap_err().contains("empty"));
        assert!(parse_table("x,y\n1,2\n").unwrap_err().contains("`t`"));
        assert!(parse_table("t,x\n0,0\n0,1\n")
            .unwrap_err()
            .contains("does not increase"));
        assert!(parse_table("t,x\n0,0\n1,NaN\n")
            .unwrap_err()
            .contains("non-finite"));
        assert!(parse_table("t,x\n0,0\n1,inf\n")
            .unwrap_err()
            .contains("non-finite"));
        assert!(parse_table("t,x\n0,0\n1\n")
            .unwrap_err()
            .contains("values for"));
    }

    #[test]
    fn frames_round_trip() {
        let k = Kinematics {
            x: 0.1,
            y: -0.2,
            theta: 0.3,
            ..Default::default()
        };
        let c = Vec2::new(0.3, 0.0);
        let q = Vec2::new(0.05, 0.12);
        let back = k.to_tank(k.to_inertial(q, c), c);
        assert!((back - q).norm() < 1e-14);
    }
}
