//! The ship's roll equation and its integration over a communication step.
//!
//! Roll angle φ about the roll axis O, counter-clockwise positive (the sense of the tank's
//! `tank.theta` input and `moment.z` output, whose moment is about the same axis O):
//!
//! ```text
//! (I44 + A44 + I_f) φ'' + B44 φ' + (C44 + C_f) φ = M_wave(t) − m_f g x_G + M_slosh
//! M_slosh = M_tank − M_rigid(θ_p, φ''_p),   M_rigid(θ, φ'') = −I_f φ'' − C_f θ − m_f g x_G
//! C_f = −m_f g y_G
//! ```
//!
//! The host is assumed to use the Jacobi exchange: at each communication point t_n the ship
//! and the tank exchange their outputs, then both step from t_n to t_n + h_n. The M_tank the
//! ship receives at t_n is then the tank's output at t_n, which the tank computed over its
//! previous step [t_{n−1}, t_n] following the motion the ship output at t_{n−1},
//! θ(s) = φ_p + φ'_p s + φ''_p s²/2 (s ∈ [0, h_p], (φ_p, φ'_p, φ''_p) that motion, h_p that
//! step's length). θ_p is that path's mean φ_p + φ'_p h_p/2 + φ''_p h_p²/6 when the host
//! connects the tank's `moment.z.mean` (`moment_is_step_mean`), its end value
//! φ_p + φ'_p h_p + φ''_p h_p²/2 when it connects `moment.z`. Before the first step the
//! remembered motion is the initial one with h_p = 0 (θ_p = φ0), matching the tank's initial
//! output. The constant −m_f g x_G cancels between the two lines, so the excitation held
//! over a step is M_tank + I_f φ''_p + C_f θ_p: for a frozen fluid exactly −m_f g x_G. With
//! `rigid_fluid_on_lhs = false` the equation is the plain
//! (I44 + A44) φ'' + B44 φ' + C44 φ = M_wave(t) + M_tank. With `extrapolate_tank_moment`
//! the exchanged part (M_slosh, or M_tank without the remedy) is not held as received but
//! extrapolated linearly from the last two communication points to the middle of the step
//! it is held over, which makes the exchange's lag second order in h. See docs/COUPLING.md.
//!
//! Integration: classical RK4 over sub-steps of at most h/10, T/200 (T the shorter of the
//! natural period integrated and that with the frozen fluid), Tw/200 when there is a wave,
//! and 0.1 (inertia on the left)/B44 when damped.

use std::f64::consts::PI;

/// Parameters of the roll model. SI units; angles in rad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShipParams {
    /// I44, roll moment of inertia of the ship about O, without the tank's fluid [kg m²] (> 0).
    pub inertia: f64,
    /// A44, added inertia in roll [kg m²] (≥ 0).
    pub added_inertia: f64,
    /// B44, linear roll damping [N m s/rad] (≥ 0).
    pub damping: f64,
    /// C44 = ρ g ∇ GM, roll restoring without the weight of the tank's fluid [N m/rad] (> 0).
    pub restoring: f64,
    /// M0, amplitude of the regular-wave roll moment M0 sin(2π t/Tw) [N m].
    pub wave_moment: f64,
    /// Tw, period of the wave moment [s] (> 0 when `wave_moment` ≠ 0).
    pub wave_period: f64,
    /// Duration of the half-cosine ramp of the wave moment, 0 → 1 [s] (≥ 0; 0: no ramp).
    pub ramp: f64,
    /// m_f, mass of the tank's fluid, for the breadth the tank's moment is for [kg] (≥ 0).
    pub fluid_mass: f64,
    /// x_G, centre of gravity of the fluid at rest, from O, tank axes, upright [m].
    pub fluid_cg_x: f64,
    /// y_G, centre of gravity of the fluid at rest, from O, tank axes (up), upright [m].
    pub fluid_cg_y: f64,
    /// I_f, moment of inertia of the frozen fluid about O (not about G) [kg m²]
    /// (≥ m_f (x_G² + y_G²)).
    pub fluid_inertia: f64,
    /// Gravitational acceleration, along −y [m/s²] (≥ 0); the same as the tank's.
    pub g: f64,
    /// Puts the frozen fluid's inertia and restoring on the left-hand side and takes only
    /// M_slosh = M_tank − M_rigid as excitation (the remedy against the lagged inertia);
    /// false takes the raw tank moment as excitation.
    pub rigid_fluid_on_lhs: bool,
    /// Which of the tank's moment outputs the host connects to the ship's moment input, so
    /// that the remedy subtracts the frozen fluid's moment the same way the tank reports it:
    /// true for `moment.z.mean` (the mean over the tank's last step), false for `moment.z`
    /// (the value at the end of that step). Used by the remedy's subtraction, and by the
    /// extrapolation to place the received value in time (the middle or the end of the tank's
    /// last step).
    pub moment_is_step_mean: bool,
    /// Extrapolates the exchanged moment (M_slosh with the remedy, M_tank without) linearly
    /// from the last two communication points to the middle of the step it is held over. The
    /// held value is otherwise a step late (its phase lags the sloshing by ω h, which changes
    /// the coupled modes' damping: docs/COUPLING.md); extrapolated, the lag is second order.
    pub extrapolate_tank_moment: bool,
    /// Initial roll angle [rad].
    pub phi0: f64,
    /// Initial roll rate [rad/s].
    pub omega0: f64,
}

impl ShipParams {
    /// Checks every parameter; the error names the first bad one and says why.
    pub fn validate(&self) -> Result<(), String> {
        let named = [
            ("inertia", self.inertia),
            ("added_inertia", self.added_inertia),
            ("damping", self.damping),
            ("restoring", self.restoring),
            ("wave_moment", self.wave_moment),
            ("wave_period", self.wave_period),
            ("ramp", self.ramp),
            ("fluid_mass", self.fluid_mass),
            ("fluid_cg_x", self.fluid_cg_x),
            ("fluid_cg_y", self.fluid_cg_y),
            ("fluid_inertia", self.fluid_inertia),
            ("g", self.g),
            ("phi0", self.phi0),
            ("omega0", self.omega0),
        ];
        for (name, v) in named {
            if !v.is_finite() {
                return Err(format!("{name} must be finite, got {v}"));
            }
        }
        let positive = [("inertia", self.inertia), ("restoring", self.restoring)];
        for (name, v) in positive {
            if v <= 0.0 {
                return Err(format!("{name} must be > 0, got {v}"));
            }
        }
        let non_negative = [
            ("added_inertia", self.added_inertia),
            ("damping", self.damping),
            ("wave_period", self.wave_period),
            ("ramp", self.ramp),
            ("fluid_mass", self.fluid_mass),
            ("fluid_inertia", self.fluid_inertia),
            ("g", self.g),
        ];
        for (name, v) in non_negative {
            if v < 0.0 {
                return Err(format!("{name} must be >= 0, got {v}"));
            }
        }
        if self.wave_moment != 0.0 && self.wave_period <= 0.0 {
            return Err(format!(
                "wave_period must be > 0 when wave_moment is not 0 (wave_moment = {}), got {}",
                self.wave_moment, self.wave_period
            ));
        }
        // Parallel axes: I_O = I_G + m r² ≥ m r². Catches an inertia given about G.
        let least = self.fluid_mass * (self.fluid_cg_x.powi(2) + self.fluid_cg_y.powi(2));
        if self.fluid_inertia < least * (1.0 - 1e-12) {
            return Err(format!(
                "fluid_inertia must be at least fluid_mass (fluid_cg_x² + fluid_cg_y²) = {least} \
                 kg m² (it is about O, not about the centre of gravity), got {}",
                self.fluid_inertia
            ));
        }
        let total = self.restoring + self.fluid_restoring();
        if total <= 0.0 || !total.is_finite() {
            return Err(format!(
                "restoring + fluid restoring (−fluid_mass g fluid_cg_y) = {} + {} = {total} \
                 N m/rad must be > 0: the ship with the frozen fluid has no stable upright \
                 position (restoring too small or fluid_cg_y too high)",
                self.restoring,
                self.fluid_restoring()
            ));
        }
        let inertia = self.inertia + self.added_inertia + self.fluid_inertia;
        if !inertia.is_finite() {
            return Err(format!(
                "inertia + added_inertia + fluid_inertia = {inertia} must be finite"
            ));
        }
        Ok(())
    }

    /// Natural roll period of the ship with the frozen fluid [s]:
    /// 2π sqrt((I44 + A44 + I_f) / (C44 + C_f)), C_f = −m_f g y_G.
    pub fn natural_period(&self) -> f64 {
        2.0 * PI
            * ((self.inertia + self.added_inertia + self.fluid_inertia)
                / (self.restoring + self.fluid_restoring()))
            .sqrt()
    }

    /// C_f = −m_f g y_G: the frozen fluid's weight moment per radian of roll.
    fn fluid_restoring(&self) -> f64 {
        -self.fluid_mass * self.g * self.fluid_cg_y
    }

    /// The roll angle the tank's frozen-fluid moment is for when it followed `prev` over
    /// its step: the path θ(s) = φ + φ' s + φ'' s²/2, s ∈ [0, h], averaged
    /// (`moment_is_step_mean`) or at s = h.
    fn tank_angle(&self, prev: &Previous) -> f64 {
        let h = prev.h;
        if self.moment_is_step_mean {
            prev.phi + prev.omega * h / 2.0 + prev.alpha * h * h / 6.0
        } else {
            prev.phi + prev.omega * h + prev.alpha * h * h / 2.0
        }
    }

    /// Inertia and restoring of the left-hand side the model integrates.
    fn lhs(&self) -> (f64, f64) {
        let (i, c) = (self.inertia + self.added_inertia, self.restoring);
        if self.rigid_fluid_on_lhs {
            (i + self.fluid_inertia, c + self.fluid_restoring())
        } else {
            (i, c)
        }
    }

    /// M_wave(t) = r(t) M0 sin(2π t/Tw), r the half-cosine ramp 0 → 1 over `ramp` seconds.
    fn wave(&self, t: f64) -> f64 {
        if self.wave_moment == 0.0 {
            return 0.0;
        }
        let r = if self.ramp > 0.0 && t < self.ramp {
            0.5 * (1.0 - (PI * t / self.ramp).cos())
        } else {
            1.0
        };
        r * self.wave_moment * (2.0 * PI * t / self.wave_period).sin()
    }

    /// The longest RK4 sub-step for a communication step h (see the module doc).
    fn max_substep(&self, h: f64) -> f64 {
        let (i_lhs, c_lhs) = self.lhs();
        let t_lhs = 2.0 * PI * (i_lhs / c_lhs).sqrt();
        let mut dt = (h / 10.0)
            .min(t_lhs / 200.0)
            .min(self.natural_period() / 200.0);
        if self.wave_moment != 0.0 {
            dt = dt.min(self.wave_period / 200.0);
        }
        if self.damping > 0.0 {
            dt = dt.min(0.1 * i_lhs / self.damping);
        }
        dt
    }
}

/// Motion of the tank for its nine inputs (roll only: translations are zero).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TankMotion {
    /// Displacement along x [m] (0).
    pub x: f64,
    /// Displacement along y [m] (0).
    pub y: f64,
    /// Roll angle θ = φ [rad].
    pub theta: f64,
    /// Velocity along x [m/s] (0).
    pub vx: f64,
    /// Velocity along y [m/s] (0).
    pub vy: f64,
    /// Roll rate ω = φ' [rad/s].
    pub omega: f64,
    /// Acceleration along x [m/s²] (0).
    pub ax: f64,
    /// Acceleration along y [m/s²] (0).
    pub ay: f64,
    /// Roll acceleration α = φ'' [rad/s²].
    pub alpha: f64,
}

impl TankMotion {
    /// The nine values in the order of the tank's inputs: x, y, theta, vx, vy, omega, ax, ay,
    /// alpha.
    pub fn to_array(&self) -> [f64; 9] {
        [
            self.x, self.y, self.theta, self.vx, self.vy, self.omega, self.ax, self.ay, self.alpha,
        ]
    }
}

/// The motion the model output at the previous communication point and the length of the
/// step that followed it: what the tank followed over that step.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Previous {
    phi: f64,
    omega: f64,
    alpha: f64,
    h: f64,
}

/// The roll model stepped by a host: state (t, φ, φ', φ''), the motion it output at the
/// previous communication point with the length of the step after it, and its parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct ShipRoll {
    params: ShipParams,
    t: f64,
    phi: f64,
    omega: f64,
    /// φ'' output (to the tank) with the current (t, φ, φ').
    alpha: f64,
    /// The motion output at the previous communication point and the step after it (the
    /// initial motion and 0 before the first step): enters the next subtraction.
    prev: Previous,
    /// The exchanged moment received at the previous communication point and the time it
    /// stands for (the middle or the end of the tank's step that produced it): the
    /// extrapolation's second point. None before the first step.
    last_held: Option<(f64, f64)>,
}

/// Leading bytes of a saved state.
const MAGIC: &[u8; 8] = b"SHIPROLL";
/// Layout version of a saved state.
const VERSION: u32 = 3;
/// Saved state length: magic, version, 14 f64 parameters, the three switch bytes, t, φ, φ',
/// φ'', the previous point's φ, φ', φ'' and step length, then a presence byte and the last
/// exchanged moment with its time.
const SAVED_LEN: usize = 8 + 4 + 14 * 8 + 3 + 8 * 8 + 1 + 2 * 8;
/// More sub-steps than this in one communication step is refused (h far too long).
const MAX_SUBSTEPS: f64 = 1e6;

impl ShipRoll {
    /// A model at t = 0 with φ = phi0, φ' = omega0, and φ'' from the equation of motion
    /// with the frozen fluid (M_slosh = 0), whichever the switch. The remembered previous
    /// motion is this initial motion with a step length of 0.
    pub fn new(params: ShipParams) -> Result<ShipRoll, String> {
        params.validate()?;
        let p = &params;
        let alpha = (p.wave(0.0)
            - p.fluid_mass * p.g * p.fluid_cg_x
            - p.damping * p.omega0
            - (p.restoring + p.fluid_restoring()) * p.phi0)
            / (p.inertia + p.added_inertia + p.fluid_inertia);
        if !alpha.is_finite() {
            return Err(format!(
                "the initial roll acceleration is not finite ({alpha})"
            ));
        }
        Ok(ShipRoll {
            params,
            t: 0.0,
            phi: params.phi0,
            omega: params.omega0,
            alpha,
            prev: Previous {
                phi: params.phi0,
                omega: params.omega0,
                alpha,
                h: 0.0,
            },
            last_held: None,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &ShipParams {
        &self.params
    }

    /// Current time [s].
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Current roll angle φ [rad].
    pub fn phi(&self) -> f64 {
        self.phi
    }

    /// Current roll rate φ' [rad/s].
    pub fn phi_dot(&self) -> f64 {
        self.omega
    }

    /// The motion to send to the tank now: θ = φ, ω = φ', α = φ'' (from the equation of
    /// motion at the end of the last step with its inputs held), translations zero. Under
    /// the Jacobi exchange this is the ship's output at the current communication point,
    /// which the tank follows over the step that starts now; the next [`ShipRoll::step`]
    /// after that one subtracts the frozen fluid's moment along it.
    pub fn tank_motion(&self) -> TankMotion {
        TankMotion {
            theta: self.phi,
            omega: self.omega,
            alpha: self.alpha,
            ..TankMotion::default()
        }
    }

    /// Advances from time() to time() + h with the tank's total moment `tank_moment` [N m]
    /// about O held over the step.
    ///
    /// The exchange assumed is Jacobi's: `tank_moment` must be the tank's output at the
    /// current communication point time(), exchanged before either model steps. Before the
    /// first step that is the tank's initial output, its load for the initial motion; after
    /// it, the output the tank computed over its own previous step, which it took with the
    /// motion [`ShipRoll::tank_motion`] gave before the previous call of `step` and of that
    /// call's length. Which output it is, `moment.z.mean` or `moment.z`, is set by
    /// [`ShipParams::moment_is_step_mean`]. With `rigid_fluid_on_lhs` the frozen fluid's
    /// moment along that remembered motion is subtracted, which is exact for a frozen fluid.
    /// This call then remembers the motion at its start and `h` for the next call.
    ///
    /// A host that steps the tank first and then hands the ship the fresh moment (computed
    /// for the motion [`ShipRoll::tank_motion`] gives now) is not this model's exchange:
    /// the subtraction is then one step older than the moment, the residual
    /// −I_f (φ''_n − φ''_{n−1}) is a lagged inertia again, and the loop diverges once
    /// I_f > I44 + A44.
    ///
    /// On an error the state is left as it was.
    pub fn step(&mut self, h: f64, tank_moment: f64) -> Result<(), String> {
        if !h.is_finite() || h <= 0.0 {
            return Err(format!("h must be finite and > 0, got {h}"));
        }
        if !tank_moment.is_finite() {
            return Err(format!("tank_moment must be finite, got {tank_moment}"));
        }
        let p = self.params;
        let (i_lhs, c_lhs) = p.lhs();
        // The held excitation besides the wave: M_tank − m_f g x_G − M_rigid(θ_p, φ''_p)
        // = M_tank + I_f φ''_p + C_f θ_p with the fluid on the left, else M_tank; θ_p and
        // φ''_p along the motion the tank followed to produce M_tank.
        let held = if p.rigid_fluid_on_lhs {
            tank_moment
                + p.fluid_inertia * self.prev.alpha
                + p.fluid_restoring() * p.tank_angle(&self.prev)
        } else {
            tank_moment
        };
        if !held.is_finite() {
            return Err(format!(
                "tank_moment {tank_moment:e} N m less the frozen fluid's moment is not finite"
            ));
        }
        // The time the received value stands for: the middle of the tank's last step for a
        // step mean, its end otherwise (the initial output, h_p = 0, is at t either way).
        let stands_for = if p.moment_is_step_mean {
            self.t - self.prev.h / 2.0
        } else {
            self.t
        };
        let applied = match self.last_held {
            Some((before, at)) if p.extrapolate_tank_moment && stands_for > at => {
                held + (held - before) * (self.t + h / 2.0 - stands_for) / (stands_for - at)
            }
            _ => held,
        };
        if !applied.is_finite() {
            return Err(format!(
                "the extrapolated tank moment is not finite (received {held:e} N m)"
            ));
        }
        let n = (h / p.max_substep(h)).ceil().max(1.0);
        if n.is_nan() || n > MAX_SUBSTEPS {
            return Err(format!(
                "h = {h} s is too long: it needs {n:e} integration sub-steps (at most {MAX_SUBSTEPS:e})"
            ));
        }
        let n = n as u64;
        let dt = h / n as f64;
        let accel = |t: f64, phi: f64, om: f64| {
            (applied + p.wave(t) - p.damping * om - c_lhs * phi) / i_lhs
        };
        let (mut phi, mut om) = (self.phi, self.omega);
        for k in 0..n {
            let t = self.t + k as f64 * dt;
            let k1 = (om, accel(t, phi, om));
            let (p2, o2) = (phi + 0.5 * dt * k1.0, om + 0.5 * dt * k1.1);
            let k2 = (o2, accel(t + 0.5 * dt, p2, o2));
            let (p3, o3) = (phi + 0.5 * dt * k2.0, om + 0.5 * dt * k2.1);
            let k3 = (o3, accel(t + 0.5 * dt, p3, o3));
            let (p4, o4) = (phi + dt * k3.0, om + dt * k3.1);
            let k4 = (o4, accel(t + dt, p4, o4));
            phi += dt / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
            om += dt / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        }
        let t_end = self.t + h;
        let alpha = accel(t_end, phi, om);
        if !(phi.is_finite() && om.is_finite() && alpha.is_finite() && t_end.is_finite()) {
            return Err(format!(
                "the state became non-finite over the step from t = {} s to {t_end} s \
                 (phi = {phi}, phi_dot = {om}, phi_ddot = {alpha}); state left at t = {} s",
                self.t, self.t
            ));
        }
        self.prev = Previous {
            phi: self.phi,
            omega: self.omega,
            alpha: self.alpha,
            h,
        };
        self.last_held = Some((held, stands_for));
        (self.t, self.phi, self.omega, self.alpha) = (t_end, phi, om, alpha);
        Ok(())
    }

    /// The whole model (parameters and state) as bytes: [`ShipRoll::restore`] brings it back
    /// bit for bit. Layout v3, 208 bytes: b"SHIPROLL", u32 version 3, the 14 f64 parameters
    /// in declaration order, the switches `rigid_fluid_on_lhs`, `moment_is_step_mean` and
    /// `extrapolate_tank_moment` as one byte each (0 or 1), then t, φ, φ', φ'', then the
    /// motion output at the previous communication point φ, φ', φ'' and the length of the
    /// step after it, then a byte (1: present) and the last exchanged moment and the time
    /// it stands for (0, 0 when absent); little-endian.
    pub fn save(&self) -> Vec<u8> {
        let p = &self.params;
        let mut out = Vec::with_capacity(SAVED_LEN);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        for v in [
            p.inertia,
            p.added_inertia,
            p.damping,
            p.restoring,
            p.wave_moment,
            p.wave_period,
            p.ramp,
            p.fluid_mass,
            p.fluid_cg_x,
            p.fluid_cg_y,
            p.fluid_inertia,
            p.g,
            p.phi0,
            p.omega0,
        ] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.push(u8::from(p.rigid_fluid_on_lhs));
        out.push(u8::from(p.moment_is_step_mean));
        out.push(u8::from(p.extrapolate_tank_moment));
        let q = &self.prev;
        for v in [
            self.t, self.phi, self.omega, self.alpha, q.phi, q.omega, q.alpha, q.h,
        ] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.push(u8::from(self.last_held.is_some()));
        let (m, at) = self.last_held.unwrap_or((0.0, 0.0));
        out.extend_from_slice(&m.to_le_bytes());
        out.extend_from_slice(&at.to_le_bytes());
        out
    }

    /// Replaces the model with one [`ShipRoll::save`] wrote. Refuses a wrong magic, version
    /// (version 1, without the previous point's motion, included) or length, bad parameters,
    /// a non-finite state and a previous step length outside [0, t]; on an error nothing
    /// changes.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), String> {
        if bytes.len() < 12 {
            return Err(format!(
                "saved ship state must be {SAVED_LEN} bytes, got {}",
                bytes.len()
            ));
        }
        if &bytes[..8] != MAGIC {
            return Err("saved ship state: wrong leading bytes (not a ship-roll state)".into());
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
        if version == 1 {
            return Err(format!(
                "saved ship state has layout version 1, from a build that assumed the tank \
                 steps first and did not save the motion of the previous communication point \
                 the Jacobi exchange needs; this build reads only version {VERSION} and cannot \
                 restore it"
            ));
        }
        if version == 2 {
            return Err(format!(
                "saved ship state has layout version 2, from a build without the tank-moment \
                 extrapolation and its memory of the last exchanged moment; this build reads \
                 only version {VERSION} and cannot restore it"
            ));
        }
        if version != VERSION {
            return Err(format!(
                "saved ship state has layout version {version}, this build reads {VERSION}"
            ));
        }
        if bytes.len() != SAVED_LEN {
            return Err(format!(
                "saved ship state must be {SAVED_LEN} bytes, got {}",
                bytes.len()
            ));
        }
        let f = |k: usize| {
            let at = 12 + 8 * k;
            f64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes"))
        };
        let switch = |at: usize, name: &str| match bytes[at] {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(format!(
                "saved ship state: switch byte {name} must be 0 or 1, got {b}"
            )),
        };
        let on_lhs = switch(12 + 14 * 8, "rigid_fluid_on_lhs")?;
        let step_mean = switch(12 + 14 * 8 + 1, "moment_is_step_mean")?;
        let extrapolate = switch(12 + 14 * 8 + 2, "extrapolate_tank_moment")?;
        let params = ShipParams {
            inertia: f(0),
            added_inertia: f(1),
            damping: f(2),
            restoring: f(3),
            wave_moment: f(4),
            wave_period: f(5),
            ramp: f(6),
            fluid_mass: f(7),
            fluid_cg_x: f(8),
            fluid_cg_y: f(9),
            fluid_inertia: f(10),
            g: f(11),
            phi0: f(12),
            omega0: f(13),
            rigid_fluid_on_lhs: on_lhs,
            moment_is_step_mean: step_mean,
            extrapolate_tank_moment: extrapolate,
        };
        params
            .validate()
            .map_err(|e| format!("saved ship state: {e}"))?;
        let s = |k: usize| {
            let at = 12 + 14 * 8 + 3 + 8 * k;
            f64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes"))
        };
        let (t, phi, omega, alpha) = (s(0), s(1), s(2), s(3));
        let prev = Previous {
            phi: s(4),
            omega: s(5),
            alpha: s(6),
            h: s(7),
        };
        for (name, v) in [
            ("t", t),
            ("phi", phi),
            ("phi_dot", omega),
            ("phi_ddot", alpha),
            ("previous phi", prev.phi),
            ("previous phi_dot", prev.omega),
            ("previous phi_ddot", prev.alpha),
            ("previous step length", prev.h),
        ] {
            if !v.is_finite() {
                return Err(format!("saved ship state: {name} must be finite, got {v}"));
            }
        }
        if t < 0.0 {
            return Err(format!("saved ship state: t must be >= 0, got {t}"));
        }
        // The previous step ended at t and began at t − h_p ≥ 0.
        if prev.h < 0.0 || prev.h > t {
            return Err(format!(
                "saved ship state: previous step length must be in [0, t = {t}] s, got {}",
                prev.h
            ));
        }
        let held_at = 12 + 14 * 8 + 3 + 8 * 8;
        let last_held = match switch(held_at, "last exchanged moment present")? {
            false => None,
            true => {
                let v = |k: usize| {
                    let at = held_at + 1 + 8 * k;
                    f64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes"))
                };
                let (m, at) = (v(0), v(1));
                if !(m.is_finite() && at.is_finite() && at <= t) {
                    return Err(format!(
                        "saved ship state: the last exchanged moment {m} N m and its time {at} s \
                         must be finite, the time at most t = {t} s"
                    ));
                }
                Some((m, at))
            }
        };
        *self = ShipRoll {
            params,
            t,
            phi,
            omega,
            alpha,
            prev,
            last_held,
        };
        Ok(())
    }
}
