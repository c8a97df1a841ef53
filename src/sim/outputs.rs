//! The outputs of a state: probe pressures at the wall, and the force and moment of the fluid
//! on the tank (inertial axes, per breadth unless the scene gives one).

use super::Simulation;
use crate::kernel;
use crate::motion::Kinematics;
use crate::operators;
use crate::particles::Vec2;
use crate::probes::{wall_load, Outputs};
use crate::scene::{GradientForm, WallPressure};
use rayon::prelude::*;
use std::borrow::Cow;

/// The fluid's rigid-body mass properties, as if it were frozen in the tank: what a
/// ship-motion model puts on its own left-hand side so that only the sloshing part of the
/// load is exchanged with a lag (docs/COUPLING.md). Per metre of breadth, or for
/// `tank.breadth` when the scene gives one.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MassProperties {
    /// Mass [kg].
    pub mass: f64,
    /// Centre of mass relative to the roll axis, tank axes [m].
    pub cg: [f64; 2],
    /// Moment of inertia about the roll axis [kg m²].
    pub inertia: f64,
}

impl Simulation {
    /// [`MassProperties`] of the fluid particles where they are now, in tank axes. Each
    /// particle stands for an l0 × l0 square of fluid: its own polar inertia, m l0²/6, is
    /// added to m r², so a rectangular fill gives the continuum's ∫ ρ r² dA exactly.
    pub fn fluid_mass_properties(&self) -> MassProperties {
        let nf = self.particles.n_fluid;
        let l0 = self.cfg.l0;
        let m = self.cfg.rho * l0 * l0 * self.cfg.breadth;
        let c = self.cfg.roll_axis;
        let (mut sx, mut sy, mut sr2) = (0.0, 0.0, 0.0);
        for i in 0..nf {
            let r = self.tank_position(i) - c;
            sx += r.x;
            sy += r.y;
            sr2 += r.norm_squared();
        }
        let n = nf.max(1) as f64;
        MassProperties {
            mass: m * nf as f64,
            cg: [sx / n, sy / n],
            inertia: m * (sr2 + nf as f64 * l0 * l0 / 6.0),
        }
    }

    /// g − a_wall at each wall or dummy particle k, in tank axes: gravity (inertial, down)
    /// less the wall's rigid-body acceleration a_O + α × r − ω² r about the roll axis, for the
    /// kinematics `kin` at time `t`. It is the acceleration a rigid wall imposes on the fluid
    /// touching it. (The Coriolis part of a fluid sliding along a rotating wall, 2ω u_t, is
    /// left out: small against g at ship roll rates.)
    pub(crate) fn wall_body_acceleration<'a>(
        &'a self,
        kin: &'a Kinematics,
        t: f64,
    ) -> impl Fn(usize) -> Vec2 + Sync + 'a {
        let c = self.cfg.roll_axis;
        let g = Vec2::new(0.0, -self.gravity.at(t));
        let rest = &self.particles.rest;
        move |k: usize| {
            let r = kin.rotate(rest[k] - c);
            let a = Vec2::new(kin.ax, kin.ay) + kin.alpha * Vec2::new(-r.y, r.x)
                - kin.omega * kin.omega * r;
            kin.unrotate(g - a)
        }
    }

    /// ∂p/∂n = ρ (g − a_wall)·n at each wall particle k (n its inward normal, tank axes), the
    /// normal pressure gradient a rigid wall imposes (no flow through it).
    pub(crate) fn wall_normal_gradient<'a>(
        &'a self,
        kin: &'a Kinematics,
        t: f64,
    ) -> impl Fn(usize) -> f64 + Sync + 'a {
        let rho = self.cfg.rho;
        let accel = self.wall_body_acceleration(kin, t);
        let normal = &self.particles.wall_normal;
        move |k: usize| rho * accel(k).dot(&normal[k])
    }

    /// The pressure of each wall-layer particle k that the outputs read
    /// (`physics.wall_pressure`): its own, or the fluid's carried to it along the fluid's
    /// pressure gradient, p̂_k = Σ_j w_kj (p_j + ∇p_j·(r_k − r_j)) / Σ_j w_kj over the fluid
    /// within r_e (0 with none: a dry wall), never below 0 when negative pressures are
    /// clamped. ∇p_j is the gradient of the pressure field at j (GC, exact for a linear field)
    /// at the current state, so an impact's deceleration is carried to the wall as well as the
    /// hydrostatic head. The wall layer's
    /// own PPE row sees a one-sided neighbourhood: in still water at 10 rows its pressure
    /// settles about 2.5 % under hydrostatic, and the weight read from it came out 2–3.5 %
    /// light (docs/ACCURACY.md "Session 23").
    fn wall_pressures(&self) -> Cow<'_, [f64]> {
        let nf = self.particles.n_fluid;
        let np = self.particles.n_pressure();
        let p = &self.particles.pressure;
        if self.cfg.wall_pressure == WallPressure::Ppe {
            return Cow::Borrowed(&p[nf..np]);
        }
        let (pos, nl, cfg) = (&self.particles.pos, &self.neighbours, &self.cfg);
        let re = cfg.density.re;
        // The fluid particles within r_e of a wall particle, each once, in index order.
        let mut beside: Vec<usize> = (nf..np)
            .flat_map(|k| {
                nl.of(k)
                    .iter()
                    .map(|&j| j as usize)
                    .filter(move |&j| j < nf && kernel::weight((pos[j] - pos[k]).norm(), re) > 0.0)
            })
            .collect();
        beside.sort_unstable();
        beside.dedup();
        self.workers.install(|| {
            // ∇p_j: GC with the bracket p_n − p_j (Koshizuka's form with p̂_j = p_j), exact
            // for a linear field on any neighbourhood (where GC falls back, on a thin sheet,
            // it is the plain gradient). The corrector's own bracket p_n − p̂_j adds
            // (p_j − p̂_j) Σ w r/r² where the neighbourhood is one-sided (at a wall): a force
            // on the particle, not the field's gradient. The wall layer's pressures take
            // part, as in the corrector: over the fluid alone the still water read 0.3–1.8 %
            // heavy and case 1 further from theory (docs/ACCURACY.md "Session 23").
            let grad: Vec<Vec2> = beside
                .par_iter()
                .map(|&j| {
                    operators::corrected_pressure_gradient(
                        j,
                        pos,
                        p,
                        p,
                        nl,
                        &cfg.gradient,
                        GradientForm::Koshizuka,
                        np,
                    )
                })
                .collect();
            (nf..np)
                .into_par_iter()
                .map(|k| {
                    let (mut sum, mut wsum) = (0.0, 0.0);
                    for &j in nl.of(k) {
                        let j = j as usize;
                        if j >= nf {
                            continue;
                        }
                        let d = pos[k] - pos[j];
                        let w = kernel::weight(d.norm(), re);
                        if w > 0.0 {
                            // `beside` holds every such j (same list, same test); a miss would
                            // carry p_j unchanged.
                            let g = beside
                                .binary_search(&j)
                                .map_or(Vec2::zeros(), |at| grad[at]);
                            sum += w * (p[j] + g.dot(&d));
                            wsum += w;
                        }
                    }
                    // Dry: 0. A NaN stays NaN. (Not the free-surface flags: a restored state
                    // does not hold them, and its outputs must be the saved run's.)
                    let pk = if wsum > 0.0 { sum / wsum } else { 0.0 };
                    if cfg.clamp_negative && pk < 0.0 {
                        0.0
                    } else {
                        pk
                    }
                })
                .collect::<Vec<f64>>()
                .into()
        })
    }

    /// Probe pressures, force and moment on the tank from the current state.
    pub(crate) fn compute_outputs(&mut self) {
        // A new state: its diagnostics are computed again when asked for.
        self.diagnostics.take();
        let size = (self.cfg.length, self.cfg.height);
        let l0 = self.cfg.l0;
        let wall_p = self.wall_pressures();
        let probes: Vec<f64> = self
            .probes
            .iter()
            .map(|pr| {
                pr.sample(
                    &self.particles,
                    &wall_p,
                    &self.neighbours,
                    |i| self.tank_position(i),
                    l0,
                    size,
                )
            })
            .collect();
        let normal_gradient = self.wall_normal_gradient(&self.kin, self.t);
        let (f_tank, m) = wall_load(
            &self.particles,
            &wall_p,
            normal_gradient,
            l0,
            self.cfg.moment_ref,
        );
        let f = self.kin.rotate(f_tank) * self.cfg.breadth;
        self.outputs = Outputs {
            probes,
            force: [f.x, f.y],
            moment: m * self.cfg.breadth,
        };
    }
}

#[cfg(test)]
mod tests {
    use crate::{Scene, Simulation};

    /// A full-length fill L × h is a rectangle: m = ρ L h b, its centre at (L/2, h/2) in tank
    /// coordinates, I about a point = m ((L² + h²)/12 + d²) with d the distance to the centre.
    #[test]
    fn a_rectangular_fill_has_the_continuum_mass_properties() {
        for axis in [None, Some([0.3, -2.0]), Some([-1.0, 5.0])] {
            let mut scene = Scene::bundled("fmu_sway").unwrap();
            scene.tank.roll_axis = axis;
            scene.tank.breadth = Some(2.5);
            let (l, h) = (scene.tank.length, scene.fluid.depth.unwrap());
            let (rho, b) = (scene.fluid.density, 2.5);
            let c = axis.unwrap_or([l / 2.0, 0.0]);
            let sim = Simulation::new(scene).unwrap();
            let p = sim.fluid_mass_properties();
            let mass = rho * l * h * b;
            let (dx, dy) = (l / 2.0 - c[0], h / 2.0 - c[1]);
            let inertia = mass * ((l * l + h * h) / 12.0 + dx * dx + dy * dy);
            let rel = |a: f64, b: f64| (a - b).abs() / b.abs().max(1e-300);
            assert!(rel(p.mass, mass) < 1e-12, "{axis:?}: {} vs {mass}", p.mass);
            assert!(
                (p.cg[0] - dx).abs() < 1e-12 && (p.cg[1] - dy).abs() < 1e-12,
                "{axis:?}: {:?}",
                p.cg
            );
            assert!(
                rel(p.inertia, inertia) < 1e-12,
                "{axis:?}: {} vs {inertia}",
                p.inertia
            );
        }
    }
}
