//! Wall pressure probes and the fluid's load on the tank.

use crate::neighbours::NeighbourList;
use crate::particles::{Particles, Vec2};
use crate::scene::{ProbeSpec, Wall};

/// A probe resolved against the particles: the wall-layer particles its sensor covers.
#[derive(Debug, Clone)]
pub struct Probe {
    pub name: String,
    pub wall: Wall,
    pub position: f64,
    pub half_size: f64,
    /// Indices of the wall-layer particles under the sensor.
    pub wall_particles: Vec<usize>,
}

/// Coordinate along a wall and inward distance from it (tank coordinates).
fn wall_coords(wall: Wall, q: Vec2, length: f64, height: f64) -> (f64, f64) {
    match wall {
        Wall::Left => (q.y, q.x),
        Wall::Right => (q.y, length - q.x),
        Wall::Bottom => (q.x, q.y),
        Wall::Roof => (q.x, height - q.y),
    }
}

impl Probe {
    pub fn new(spec: &ProbeSpec, particles: &Particles, l0: f64) -> Probe {
        let half = spec.size.unwrap_or(l0).max(l0) / 2.0;
        let nf = particles.n_fluid;
        let along = |k: usize| -> f64 {
            let q = particles.rest[k];
            match spec.wall {
                Wall::Left | Wall::Right => q.y,
                Wall::Bottom | Wall::Roof => q.x,
            }
        };
        let on_wall: Vec<usize> = (0..particles.n_wall)
            .filter(|&k| particles.wall_of[k] == Some(spec.wall))
            .collect();
        let mut chosen: Vec<usize> = on_wall
            .iter()
            .copied()
            .filter(|&k| (along(k) - spec.position).abs() <= half + 1e-9 * l0)
            .collect();
        if chosen.is_empty() {
            // A sensor narrower than the spacing: the nearest wall particle.
            if let Some(&k) = on_wall.iter().min_by(|&&a, &&b| {
                (along(a) - spec.position)
                    .abs()
                    .total_cmp(&(along(b) - spec.position).abs())
            }) {
                chosen.push(k);
            }
        }
        Probe {
            name: spec.name.clone(),
            wall: spec.wall,
            position: spec.position,
            half_size: half,
            wall_particles: chosen.into_iter().map(|k| k + nf).collect(),
        }
    }

    /// Pressure at the physical wall: the mean of the wall-layer particles under the sensor
    /// (their pressures `wall_p`, indexed from the first wall particle) averaged with the
    /// first fluid row's pressure in front of them at the probe position ([`front_value`];
    /// each row sits l0/2 from the wall, so the average is the wall value for a linear
    /// profile; METHOD.md finding 3). `tank_pos(i)` gives particle i's tank
    /// coordinates.
    pub fn sample(
        &self,
        particles: &Particles,
        wall_p: &[f64],
        nl: &NeighbourList,
        tank_pos: impl Fn(usize) -> Vec2,
        l0: f64,
        size: (f64, f64),
    ) -> f64 {
        let p = &particles.pressure;
        let nf = particles.n_fluid;
        let wall_mean = self
            .wall_particles
            .iter()
            .map(|&i| wall_p[i - nf])
            .sum::<f64>()
            / self.wall_particles.len() as f64;
        // Collect, then sum in index order: the value must not depend on neighbour-list order
        // (a restored state rebuilds its lists).
        let reach = self.half_size + 0.5 * l0;
        // (particle, offset along the wall from the probe, pressure) of the first fluid row.
        let mut front: Vec<(usize, f64, f64)> = Vec::new();
        for &w in &self.wall_particles {
            for &j in nl.of(w) {
                let j = j as usize;
                if j >= particles.n_fluid {
                    continue;
                }
                let (s, d) = wall_coords(self.wall, tank_pos(j), size.0, size.1);
                let offset = s - self.position;
                if d < l0 && d > -0.5 * l0 && offset.abs() < reach {
                    front.push((j, offset, p[j]));
                }
            }
        }
        front.sort_unstable_by_key(|&(j, _, _)| j);
        front.dedup_by_key(|&mut (j, _, _)| j);
        let samples: Vec<(f64, f64)> = front.iter().map(|&(_, s, p)| (s, p)).collect();
        match front_value(&samples, reach, l0) {
            Some(front) => 0.5 * (wall_mean + front),
            None => wall_mean,
        }
    }
}

/// The first fluid row's pressure at the probe position from its particles' (offset along the
/// wall from the probe, pressure) pairs, all within `reach` (half the sensor's size plus l0/2)
/// of it; None without any. A NaN pressure gives NaN (the step's checks stop a run before
/// that).
///
/// A plain mean of the particles inside the sensor's reach jumps whenever one crosses its edge:
/// on a side wall, whose pressure falls by ρg per metre along it, by up to ρg·l0/3 (3 % of ρgh
/// at 10 rows), which was most of the still-water side probes' scatter. So each particle is
/// weighted by (1 − (s/reach)²)², which reaches zero at the edge, and the row is read at the
/// probe by a weighted straight line through the samples. A line through samples bunched
/// together is ill-determined, so the line's share ramps from 0 at a weighted spread (sd) of
/// l0/8 to 1 at l0/4, the weighted mean below: the reading stays continuous as the particles
/// move, and is exact for a linear profile once the samples spread over l0/4. The result is
/// kept within the samples' range, so a line through a few particles on one side of the probe
/// (a breaking flow, a free surface just above it) cannot invent a pressure; only there can a
/// particle entering the window at its edge still move the reading at once, by widening that
/// range.
fn front_value(samples: &[(f64, f64)], reach: f64, l0: f64) -> Option<f64> {
    if samples.is_empty() {
        return None;
    }
    if samples.iter().any(|&(_, p)| p.is_nan()) {
        return Some(f64::NAN);
    }
    let weight = |s: f64| {
        let q = (1.0 - (s / reach).powi(2)).max(0.0);
        q * q
    };
    let (mut w_sum, mut ws_sum, mut wp_sum) = (0.0, 0.0, 0.0);
    for &(s, p) in samples {
        let w = weight(s);
        w_sum += w;
        ws_sum += w * s;
        wp_sum += w * p;
    }
    if !(w_sum > 0.0) {
        // Every sample on the edge: their plain mean.
        return Some(samples.iter().map(|&(_, p)| p).sum::<f64>() / samples.len() as f64);
    }
    let (s_mean, p_mean) = (ws_sum / w_sum, wp_sum / w_sum);
    let (mut var_sum, mut cov_sum) = (0.0, 0.0);
    for &(s, p) in samples {
        let w = weight(s);
        var_sum += w * (s - s_mean).powi(2);
        cov_sum += w * (s - s_mean) * (p - p_mean);
    }
    let s_var = var_sum / w_sum;
    let line_share = ((s_var.sqrt() - 0.125 * l0) / (0.125 * l0)).clamp(0.0, 1.0);
    if line_share == 0.0 {
        return Some(p_mean);
    }
    let slope = cov_sum / (w_sum * s_var);
    let (lo, hi) = samples
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &(_, p)| {
            (lo.min(p), hi.max(p))
        });
    Some((p_mean - line_share * slope * s_mean).clamp(lo, hi))
}

/// What the solver reports each step: probe pressures and the load on the tank.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Outputs {
    /// Probe pressures [Pa], in the scene's probe order.
    pub probes: Vec<f64>,
    /// Force of the fluid on the tank, inertial axes [N/m, or N with a breadth].
    pub force: [f64; 2],
    /// Moment about the reference point [N·m/m, or N·m with a breadth].
    pub moment: f64,
}

impl Outputs {
    /// self += w (a + b) / 2 component by component (a trapezoid's share of an integral);
    /// self takes the shape of `a` when empty.
    pub fn add_trapezoid(&mut self, w: f64, a: &Outputs, b: &Outputs) {
        if self.probes.len() != a.probes.len() {
            self.probes = vec![0.0; a.probes.len()];
        }
        for ((s, x), y) in self.probes.iter_mut().zip(&a.probes).zip(&b.probes) {
            *s += 0.5 * w * (x + y);
        }
        for k in 0..2 {
            self.force[k] += 0.5 * w * (a.force[k] + b.force[k]);
        }
        self.moment += 0.5 * w * (a.moment + b.moment);
    }

    /// Every component multiplied by `f`.
    pub fn scaled(mut self, f: f64) -> Outputs {
        self.probes.iter_mut().for_each(|p| *p *= f);
        self.force.iter_mut().for_each(|c| *c *= f);
        self.moment *= f;
        self
    }
}

/// F = −Σ p_k n_k s_k over the wall layer (n inward), in tank axes, and the moment about
/// `reference` of the same forces applied at the physical wall. p_k is taken at the physical
/// wall, half a spacing in front of wall particle k, with the normal pressure gradient a
/// rigid wall imposes, ∂p/∂n = ρ (g − a_wall)·n (no flow through it): p_face = p_k +
/// (l0/2) ∂p/∂n, never below 0, and 0 where p_k is (a dry wall). With p_k itself the
/// still-water weight came out l0/(2h) high (+5 % at 10 rows) and the sway force (L + l0)/L
/// high. `normal_gradient(k)` gives ρ (g − a_wall)·n for wall particle k, `wall_p[k]` its
/// pressure p_k.
pub fn wall_load(
    particles: &Particles,
    wall_p: &[f64],
    normal_gradient: impl Fn(usize) -> f64,
    l0: f64,
    reference: Vec2,
) -> (Vec2, f64) {
    let mut f = Vec2::zeros();
    let mut m = 0.0;
    debug_assert_eq!(wall_p.len(), particles.n_wall);
    for (k, &pk) in wall_p.iter().enumerate() {
        let s = particles.wall_segment[k];
        if s == 0.0 {
            continue;
        }
        let n = particles.wall_normal[k];
        let pk = if pk > 0.0 {
            (pk + 0.5 * l0 * normal_gradient(k)).max(0.0)
        } else {
            0.0
        };
        let fk = -pk * s * n;
        let at = particles.rest[k] + 0.5 * l0 * n - reference;
        f += fk;
        m += at.x * fk.y - at.y * fk.x;
    }
    (f, m)
}

#[cfg(test)]
mod tests {
    use super::front_value;

    const L0: f64 = 0.01;
    const REACH: f64 = 0.01;

    #[test]
    fn the_front_row_is_read_exactly_at_the_probe_for_a_linear_profile() {
        // Hydrostatic along a side wall: p = 500 − ρg s, samples unevenly placed, none at 0.
        let p = |s: f64| 500.0 - 9810.0 * s;
        let samples: Vec<(f64, f64)> = [-0.0071, -0.0012, 0.0043, 0.0089]
            .iter()
            .map(|&s| (s, p(s)))
            .collect();
        let v = front_value(&samples, REACH, L0).unwrap();
        assert!((v - 500.0).abs() < 1e-9, "{v}");
        // The plain mean of the same samples is off by ρg times their mean offset.
        let mean = samples.iter().map(|x| x.1).sum::<f64>() / 4.0;
        assert!((mean - 500.0).abs() > 1.0, "{mean}");
    }

    #[test]
    fn a_particle_crossing_the_edge_moves_the_reading_continuously() {
        // Two particles inside, a third entering at the edge: the reading must not jump by
        // its share of a plain mean (ρg·l0/3 here) as it comes in.
        let p = |s: f64| 500.0 - 9810.0 * s + 3.0 * (s * 900.0).sin();
        let inside = [(-0.004, p(-0.004)), (0.002, p(0.002))];
        let without = front_value(&inside, REACH, L0).unwrap();
        let s = REACH * (1.0 - 1e-4);
        let mut with = inside.to_vec();
        with.push((s, p(s)));
        let with = front_value(&with, REACH, L0).unwrap();
        // Measured: 1.6e-7 Pa; a plain mean moves by 36 Pa.
        assert!((with - without).abs() < 0.05, "{without} → {with}");
        // Nor does an outlier entering at the edge.
        let mut outlier = inside.to_vec();
        outlier.push((REACH * (1.0 - 1e-6), 1e4));
        let outlier = front_value(&outlier, REACH, L0).unwrap();
        // Measured: 4.1e-8 Pa (its weight is 4e-12).
        assert!((outlier - without).abs() < 1e-3, "{without} → {outlier}");
    }

    #[test]
    fn the_reading_is_continuous_as_a_row_slides_past() {
        // A row of particles l0 apart slides along a side wall by l0 in steps of l0/2000: one
        // or two of them inside the reach at a time, sometimes bunched by the weights. The
        // reading may not step by more than a small share of the old window-edge jump
        // (ρg·l0/3 = 33 Pa here); a hard switch between the mean and the line jumped by
        // 0.074 ρg·l0 = 7 Pa.
        let rho_g = 9810.0;
        let p = |s: f64| 500.0 - rho_g * s;
        let read = |shift: f64| {
            let samples: Vec<(f64, f64)> = (-3..=3)
                .map(|k| k as f64 * L0 + shift)
                .filter(|s| s.abs() < REACH)
                .map(|s| (s, p(s)))
                .collect();
            front_value(&samples, REACH, L0).unwrap()
        };
        let steps = 2000;
        let mut largest: f64 = 0.0;
        let mut last = read(0.0);
        for k in 1..=steps {
            let now = read(L0 * k as f64 / steps as f64);
            largest = largest.max((now - last).abs());
            last = now;
        }
        // Measured: 0.049 Pa, against the bound of 0.98 Pa and the hard switch's 7.3 Pa.
        assert!(largest < 0.01 * rho_g * L0, "largest step {largest} Pa");
    }

    #[test]
    fn a_nan_pressure_is_not_hidden() {
        let v = front_value(&[(-0.004, 100.0), (0.003, f64::NAN)], REACH, L0).unwrap();
        assert!(v.is_nan(), "{v}");
        let v = front_value(&[(0.003, f64::NAN)], REACH, L0).unwrap();
        assert!(v.is_nan(), "{v}");
    }

    #[test]
    fn few_or_bunched_samples_fall_back_to_a_bounded_mean() {
        assert_eq!(front_value(&[], REACH, L0), None);
        // Bunched (weighted sd below l0/8): no line, the weighted mean.
        let bunched = [(0.001, 100.0), (0.0012, 300.0)];
        let w = |s: f64| (1.0 - (s / REACH).powi(2)).powi(2);
        let mean = (w(0.001) * 100.0 + w(0.0012) * 300.0) / (w(0.001) + w(0.0012));
        let v = front_value(&bunched, REACH, L0).unwrap();
        assert!((v - mean).abs() < 1e-9, "{v} against {mean}");
        // A steep line through two samples on one side would read 101.7 at the probe: it is
        // clamped to their range.
        let one_sided = [(0.0001, 100.0), (0.006, 0.0)];
        let v = front_value(&one_sided, REACH, L0).unwrap();
        assert!((v - 100.0).abs() < 1e-12, "{v}");
        // Only samples on the edge: their mean.
        let edge = [(REACH, 10.0), (-REACH, 30.0)];
        assert_eq!(front_value(&edge, REACH, L0), Some(20.0));
    }
}
