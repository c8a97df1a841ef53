//! Stage 1: cell-list neighbours with a skin, kept across steps (a Verlet list). The list
//! holds every pair within r_max + skin at the positions it was built from; while no particle
//! has moved more than half the skin since, every pair now within r_max is in it (each end
//! moved at most skin/2). The step checks that before each stage that reads the list at new
//! positions and rebuilds only when the skin is used up.

use super::counters::{Stage, StageTimer};
use super::status::{SearchPoint, StepFailure};
use super::Simulation;
use crate::error::SloshError;
use crate::neighbours;
use crate::particles::Vec2;

impl Simulation {
    /// Rebuilds the neighbour list from the current positions (the one place that does).
    pub(super) fn refresh_neighbours(&mut self, when: SearchPoint) -> Result<(), StepFailure> {
        let timer = StageTimer::start(Stage::Neighbours);
        let np = self.particles.n_pressure();
        let radius = self.cfg.search_radius;
        let pos = &self.particles.pos;
        let built = self.workers.install(|| neighbours::build(pos, np, radius));
        timer.stop(&mut self.stats.times);
        let list = built.ok_or(StepFailure::NeighbourSearch { when })?;
        self.neighbours = list;
        self.built_at.clear();
        self.built_at.extend_from_slice(&self.particles.pos);
        self.stats.neighbour_builds += 1;
        Ok(())
    }

    /// Outside a step (construction, restore, rollback): a refusal is a divergence at the
    /// current time.
    pub(crate) fn rebuild_neighbours(&mut self) -> Result<(), SloshError> {
        self.refresh_neighbours(SearchPoint::Setup)
            .map_err(|failure| {
                SloshError::Diverged(super::Divergence {
                    failure,
                    retries: 0,
                    t_last_good: self.t,
                })
            })
    }

    /// Rebuilds the list when some particle has moved more than half the skin since it was
    /// built (or is not finite: the rebuild then refuses it), so that the stage that follows
    /// finds every pair within r_max.
    pub(super) fn keep_neighbours(&mut self, when: SearchPoint) -> Result<(), StepFailure> {
        if self.cfg.frozen || self.within_skin() {
            return Ok(());
        }
        // A non-finite position is named as such, not as a refused search.
        if let Some(particle) = self
            .particles
            .pos
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(StepFailure::NonFinitePosition { particle });
        }
        self.refresh_neighbours(when)
    }

    /// Whether every particle is within half the skin of where the list was built. A NaN
    /// distance is not within it (`f64::max` would have dropped it).
    fn within_skin(&self) -> bool {
        within_half_skin(&self.particles.pos, &self.built_at, self.cfg.skin)
    }
}

/// Whether every position of `pos` is within half the skin of its entry in `built_at` (the
/// list built from `built_at` then holds every pair now within r_max).
pub(super) fn within_half_skin(pos: &[Vec2], built_at: &[Vec2], skin: f64) -> bool {
    let limit = (0.5 * skin).powi(2);
    pos.len() == built_at.len()
        && pos
            .iter()
            .zip(built_at)
            .all(|(a, b)| (a - b).norm_squared() <= limit)
}
