//! The ship's roll equation and its integration over a communication step.
//!
//! Roll angle φ about the roll axis O, counter-clockwise positive (the sense of the tank's
//! `tank.theta` input and `moment.z` output, whose moment is about the same axis O):
//!
//! ```text
//! (I44 + A44 + I_f) φ'' + B44 φ' + (C44 + C_f) φ = M_wave(t) − m_f g x_G + M_slosh
//! M_slosh = M_tank − M_rigid(φ_k, φ''_k),   M_rigid(φ, φ'') = −I_f φ'' − C_f φ − m_f g x_G
//! C_f = −m_f g y_G
//! ```
//!
//! with (φ_k, φ''_k) the motion sent to the tank for the step that produced M_tank. The
//! constant −m_f g x_G cancels between the two lines, so the excitation held over a step is
//! M_tank + I_f φ''_k + C_f φ_k. With `rigid_fluid_on_lhs = false` the equation is the plain
//! (I44 + A44) φ'' + B44 φ' + C44 φ = M_wave(t) + M_tank. See docs/COUPLING.md.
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

/// The roll model stepped by a host: state (t, φ, φ', φ'') and its parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct ShipRoll {
    params: ShipParams,
    t: f64,
    phi: f64,
    omega: f64,
    /// φ'' sent to the tank with the current (t, φ, φ'); enters the next subtraction.
    alpha: f64,
}

/// Leading bytes of a saved state.
const MAGIC: &[u8; 8] = b"SHIPROLL";
/// Layout version of a saved state.
const VERSION: u32 = 1;
/// Saved state length: magic, version, 14 f64 parameters, the switch byte, t, φ, φ', φ''.
const SAVED_LEN: usize = 8 + 4 + 14 * 8 + 1 + 4 * 8;
/// More sub-steps than this in one communication step is refused (h far too long).
const MAX_SUBSTEPS: f64 = 1e6;

impl ShipRoll {
    /// A model at t = 0 with φ = phi0, φ' = omega0, and φ'' from the equation of motion
    /// with the frozen fluid (M_slosh = 0), whichever the switch.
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
    /// motion at the end of the last step with its inputs held), translations zero.
    pub fn tank_motion(&self) -> TankMotion {
        TankMotion {
            theta: self.phi,
            omega: self.omega,
            alpha: self.alpha,
            ..TankMotion::default()
        }
    }

    /// Advances from time() to time() + h with the tank's total moment `tank_moment` [N m]
    /// about O held over the step. `tank_moment` is the one the tank returned for the
    /// motion [`ShipRoll::tank_motion`] gave before this call. On an error the state is
    /// left as it was.
    pub fn step(&mut self, h: f64, tank_moment: f64) -> Result<(), String> {
        if !h.is_finite() || h <= 0.0 {
            return Err(format!("h must be finite and > 0, got {h}"));
        }
        if !tank_moment.is_finite() {
            return Err(format!("tank_moment must be finite, got {tank_moment}"));
        }
        let p = self.params;
        let (i_lhs, c_lhs) = p.lhs();
        // The held excitation besides the wave: M_tank − m_f g x_G − M_rigid(φ_k, φ''_k)
        // = M_tank + I_f φ''_k + C_f φ_k with the fluid on the left, else M_tank.
        let held = if p.rigid_fluid_on_lhs {
            tank_moment + p.fluid_inertia * self.alpha + p.fluid_restoring() * self.phi
        } else {
            tank_moment
        };
        if !held.is_finite() {
            return Err(format!(
                "tank_moment {tank_moment} N m less the frozen fluid's moment is not finite"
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
        let accel =
            |t: f64, phi: f64, om: f64| (held + p.wave(t) - p.damping * om - c_lhs * phi) / i_lhs;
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
        (self.t, self.phi, self.omega, self.alpha) = (t_end, phi, om, alpha);
        Ok(())
    }

    /// The whole model (parameters and state) as bytes: [`ShipRoll::restore`] brings it back
    /// bit for bit. Layout v1: b"SHIPROLL", u32 version, the 14 f64 parameters in declaration
    /// order, the switch as one byte, then t, φ, φ', φ''; little-endian.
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
        for v in [self.t, self.phi, self.omega, self.alpha] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out
    }

    /// Replaces the model with one [`ShipRoll::save`] wrote. Refuses a wrong length, magic
    /// or version, bad parameters and a non-finite state; on an error nothing changes.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), String> {
        if bytes.len() != SAVED_LEN {
            return Err(format!(
                "saved ship state must be {SAVED_LEN} bytes, got {}",
                bytes.len()
            ));
        }
        if &bytes[..8] != MAGIC {
            return Err("saved ship state: wrong leading bytes (not a ship-roll state)".into());
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
        if version != VERSION {
            return Err(format!(
                "saved ship state has layout version {version}, this build reads {VERSION}"
            ));
        }
        let f = |k: usize| {
            let at = 12 + 8 * k;
            f64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes"))
        };
        let switch = match bytes[12 + 14 * 8] {
            0 => false,
            1 => true,
            b => {
                return Err(format!(
                    "saved ship state: switch byte must be 0 or 1, got {b}"
                ))
            }
        };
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
            rigid_fluid_on_lhs: switch,
        };
        params
            .validate()
            .map_err(|e| format!("saved ship state: {e}"))?;
        let s = |k: usize| {
            let at = 12 + 14 * 8 + 1 + 8 * k;
            f64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes"))
        };
        let (t, phi, omega, alpha) = (s(0), s(1), s(2), s(3));
        for (name, v) in [
            ("t", t),
            ("phi", phi),
            ("phi_dot", omega),
            ("phi_ddot", alpha),
        ] {
            if !v.is_finite() {
                return Err(format!("saved ship state: {name} must be finite, got {v}"));
            }
        }
        if t < 0.0 {
            return Err(format!("saved ship state: t must be >= 0, got {t}"));
        }
        *self = ShipRoll {
            params,
            t,
            phi,
            omega,
            alpha,
        };
        Ok(())
    }
}
