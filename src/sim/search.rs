//! Stage 1: cell-list neighbours at r^k, with a skin. The list is rebuilt at the start of
//! every step, and again after the predictor when a particle has moved more than half the
//! skin since the build (a Verlet list kept across steps is the performance issue's work).

use super::counters::{Stage, StageTimer};
use super::status::{SearchPoint, StepFailure};
use super::Simulation;
use crate::error::SloshError;
use crate::neighbours;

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

    /// The largest distance a particle has moved since the list was built.
    pub(super) fn max_drift(&self) -> f64 {
        self.particles
            .pos
            .iter()
            .zip(&self.built_at)
            .map(|(a, b)| (a - b).norm_squared())
            .fold(0.0, f64::max)
            .sqrt()
    }
}
