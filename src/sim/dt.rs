//! The time-step limit: Courant, acceleration, pressure, forcing period and the user cap.

use super::Simulation;
use crate::scene::Frame;

impl Simulation {
    /// The largest Δt allowed now: Courant limit on fluid and wall speeds, the user cap,
    /// ≥ 100 steps per forcing period, an acceleration limit C·sqrt(l0/|a|) and a pressure
    /// limit 2C·l0/sqrt(p_max/ρ).
    pub fn dt_limit(&self) -> f64 {
        if let Some(dt) = self.cfg.dt_fixed {
            return dt;
        }
        let l0 = self.cfg.l0;
        let moving_walls = self.cfg.frame == Frame::Inertial && !self.motion.is_still();
        let upto = if moving_walls {
            self.particles.len()
        } else {
            self.particles.n_fluid
        };
        let umax2 = self.particles.vel[..upto]
            .iter()
            .map(|u| u.norm_squared())
            .fold(0.0, f64::max);
        let mut dt = self.cfg.dt_max;
        if umax2 > 0.0 {
            dt = dt.min(self.cfg.courant * l0 / umax2.sqrt());
        }
        if let Some(period) = self.motion.period() {
            dt = dt.min(period / 100.0);
        }
        if !self.gravity.is_constant() {
            dt = dt.min(self.gravity.period / 100.0);
        }
        let k = self.kin;
        let size = self.cfg.length.max(self.cfg.height);
        let amax = self.gravity.at(self.t).abs()
            + k.ax.hypot(k.ay)
            + k.omega * k.omega * size
            + k.alpha.abs() * size;
        if amax > 0.0 {
            dt = dt.min(self.cfg.courant * (l0 / amax).sqrt());
        }
        // Pressure limit. A particle displaced by δ from its lattice place meets a pressure
        // change of about p_max δ/l0, so particle-scale disturbances oscillate with a speed
        // of about sqrt(p_max/ρ) (sqrt(g h) in still water of depth h) whatever the flow
        // speed. Measured with the cap lifted (`slosh study`, 0.2 m fill): runs diverge
        // above Δt ≈ 0.7–0.95 l0/sqrt(g h) (l0 = 10 and 5 mm; at 2.5 mm the deep fill
        // diverges at any Δt, docs/ACCURACY.md); 2C = 0.3 at the default
        // C keeps a margin above 2 and leaves the default cap binding at l0 ≥ 5 mm in a
        // 0.1 m fill, where the physics tests were calibrated.
        let nf = self.particles.n_fluid;
        let pmax = self.particles.pressure[..nf]
            .iter()
            .fold(0.0_f64, |m, &p| m.max(p));
        if pmax > 0.0 {
            dt = dt.min(2.0 * self.cfg.courant * l0 / (pmax / self.cfg.rho).sqrt());
        }
        dt
    }
}
