//! Stage 5, the corrector: u = u* − (Δt/ρ)∇p, r = r* + Δt (u − u*), with the gradient form of
//! the scene (CMPS family: symmetric, Koshizuka, symmetric-minus-min, CMPS; METHOD.md), times
//! the inverse moment matrix when the gradient correction (GC) is on.

use super::counters::{Stage, StageTimer};
use super::Simulation;
use crate::operators;
use crate::particles::Vec2;
use crate::scene::GradientForm;
use rayon::prelude::*;

impl Simulation {
    pub(super) fn correct(&mut self, dt: f64) {
        let timer = StageTimer::start(Stage::Corrector);
        let cfg = &self.cfg;
        let nf = self.particles.n_fluid;
        let np = self.particles.n_pressure();
        let (pos, pressure, nl) = (
            &self.particles.pos,
            &self.particles.pressure,
            &self.neighbours,
        );
        let re_g = cfg.gradient.re;
        let grad = &mut self.scratch.grad;
        grad.resize(nf, Vec2::zeros());
        let corrected = cfg.gradient_correction;
        if operators::reads_only_own_min(cfg.form) {
            // p̂_i in the same visit of i's neighbourhood as the gradient: no sweep first.
            grad.par_iter_mut().enumerate().for_each(|(i, g)| {
                *g = operators::gradient_with_own_min(
                    i,
                    pos,
                    pressure,
                    nl,
                    &cfg.gradient,
                    cfg.form,
                    np,
                    corrected,
                );
            });
        } else {
            // The symmetric form needs no p̂; CMPS needs every neighbour's: a sweep first.
            let pmin = &mut self.scratch.pmin;
            if matches!(cfg.form, GradientForm::Symmetric) {
                pmin.clear();
            } else {
                pmin.resize(np, 0.0);
                pmin.par_iter_mut().enumerate().for_each(|(i, m)| {
                    *m = operators::min_pressure(i, pos, pressure, nl, re_g, np);
                });
            }
            let pmin = &*pmin;
            let gradient = if corrected {
                operators::corrected_pressure_gradient
            } else {
                operators::pressure_gradient
            };
            grad.par_iter_mut().enumerate().for_each(|(i, g)| {
                *g = gradient(i, pos, pressure, pmin, nl, &cfg.gradient, cfg.form, np);
            });
        }
        let grad = &*grad;
        let (rho, frozen) = (cfg.rho, cfg.frozen);
        let (pos, vel) = (&mut self.particles.pos, &mut self.particles.vel);
        pos[..nf]
            .par_iter_mut()
            .zip(vel[..nf].par_iter_mut())
            .zip(grad.par_iter())
            .for_each(|((r, u), gp)| {
                let du = -(dt / rho) * gp;
                *u += du;
                if !frozen {
                    *r += dt * du;
                }
            });
        timer.stop(&mut self.stats.times);
    }
}
