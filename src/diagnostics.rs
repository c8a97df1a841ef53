//! The health of a state as numbers: is the fluid a continuum of the right volume, with the
//! free surface where it should be and loads that do not drop out? Computed from a
//! [`StepView`] at output times (an O(N) sweep, no neighbour search), written to
//! `diagnostics.csv` and summarised in `summary.json`.
//!
//! Depth is measured in inertial coordinates (gravity is −y there in both frames): fluid
//! particles are binned in columns l0 wide, the highest particle of a column is its top, and a
//! particle's depth is the top of its column minus its own height. This needs no free-surface
//! flag, so it can check the flags.

use crate::particles::Vec2;
use crate::scene::Wall;
use crate::sim::StepView;

/// Depth below which a fluid particle counts as bulk [l0].
pub const BULK_DEPTH: f64 = 4.0;
/// Depth below which a free-surface flag is a hole [l0].
pub const HOLE_DEPTH: f64 = 3.0;
/// A probe at least this deep [l0] must read at least half its hydrostatic pressure.
pub const PROBE_DEPTH: f64 = 2.0;
/// The dropout checks hold while the apparent gravity g(t) + a_y (the tank's upward
/// acceleration adds to it) is at least this share of the scene's mean g. Near free fall the
/// hydrostatic reference vanishes, and after a spell of negative apparent gravity the fluid
/// has lifted off the floor and rightly loads nothing (case 1 continued to 11 T: zero loads
/// at g_d = 0.02 g0, six samples flagged as dropouts before this rule).
pub const FREE_FALL_SHARE: f64 = 0.25;

/// Diagnostics of one state.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Diagnostics {
    /// Time [s].
    pub time: f64,
    /// ⟨n*/n0⟩ over the bulk (fluid deeper than [`BULK_DEPTH`] l0); NaN without bulk.
    pub bulk_density: f64,
    /// Standard deviation of n*/n0 over the bulk; NaN without bulk.
    pub bulk_density_sd: f64,
    /// Bulk particles.
    pub bulk_particles: usize,
    /// Free-surface (p = 0) fluid particles deeper than [`HOLE_DEPTH`] l0.
    pub holes: usize,
    /// Top particles of their column (depth < l0/2) that are not flagged as free surface.
    pub unflagged_top: usize,
    /// Fluid volume (area) error: l0² (Σ_bulk-and-interior n0/n* + N_surface) / (N l0²) − 1,
    /// i.e. the volume the particles' number density implies against their nominal volume.
    pub volume_error: f64,
    /// Probes at least [`PROBE_DEPTH`] l0 under both the surface of the fluid they touch and
    /// the still-water level reading below half of ρ g(t) × that depth (a dry probe is none;
    /// see [`ColumnTops::connected_top`]).
    pub probe_dropouts: usize,
    /// Whether the fluid's vertical load on the tank is below half its weight (−fy < M g / 2).
    pub weight_dropout: bool,
}

impl Diagnostics {
    /// The diagnostics of the state a view shows. Before the first step the number density
    /// is not computed yet: density figures are NaN and the volume error 0 then.
    pub fn of(view: &StepView) -> Diagnostics {
        let p = view.particles();
        let nf = p.n_fluid;
        let l0 = view.l0();
        let n0 = view.n0();
        let stepped = view.stats().steps > 0;
        let (n, surface) = (view.number_density(), view.surface_flags());
        let pos: Vec<Vec2> = (0..nf).map(|i| view.inertial_position(i)).collect();
        let tops = ColumnTops::new(&pos, l0);

        let (mut sum, mut sum2, mut bulk) = (0.0, 0.0, 0usize);
        let (mut holes, mut unflagged_top) = (0, 0);
        let mut volume = 0.0;
        for (i, q) in pos.iter().enumerate() {
            let depth = tops.top_at(q.x).map_or(0.0, |top| top - q.y);
            if stepped {
                let ratio = n[i] / n0;
                if depth > BULK_DEPTH * l0 {
                    sum += ratio;
                    sum2 += ratio * ratio;
                    bulk += 1;
                }
                if surface[i] && depth > HOLE_DEPTH * l0 {
                    holes += 1;
                }
                if depth < 0.5 * l0 && !surface[i] {
                    unflagged_top += 1;
                }
                volume += if surface[i] || !(ratio > 0.0) {
                    1.0
                } else {
                    1.0 / ratio
                };
            }
        }
        let (bulk_density, bulk_density_sd) = if bulk > 0 {
            let mean = sum / bulk as f64;
            (mean, (sum2 / bulk as f64 - mean * mean).max(0.0).sqrt())
        } else {
            (f64::NAN, f64::NAN)
        };
        let volume_error = if stepped && nf > 0 {
            volume / nf as f64 - 1.0
        } else {
            0.0
        };

        let scene = view.scene();
        let rho = scene.fluid.density;
        let kin = view.kinematics();
        let g = view.gravity_at(view.time()) + kin.ay;
        let loaded = g >= FREE_FALL_SHARE * scene.gravity.g;
        let axis = view.roll_axis();
        let outputs = view.reported_outputs();
        let mut probe_dropouts = 0;
        for (k, probe) in view.probes().iter().enumerate() {
            let centre: Vec2 = probe
                .wall_particles
                .iter()
                .map(|&w| p.rest[w - nf])
                .sum::<Vec2>()
                / probe.wall_particles.len().max(1) as f64;
            // Probe on the side walls: the fluid column next to the wall; on the floor: the
            // column above it. A roof probe has no hydrostatic reference.
            if probe.wall == Wall::Roof {
                continue;
            }
            let at = kin.to_inertial(centre, axis);
            let still = kin.y + view.fill_depth();
            if loaded && probe_drops_out(&tops, at, still, outputs.probes[k], rho * g) {
                probe_dropouts += 1;
            }
        }
        let breadth = scene.tank.breadth.unwrap_or(1.0);
        let weight = nf as f64 * rho * l0 * l0 * breadth * g;
        let weight_dropout = stepped && loaded && -outputs.force[1] < 0.5 * weight;
        Diagnostics {
            time: view.time(),
            bulk_density,
            bulk_density_sd,
            bulk_particles: bulk,
            holes,
            unflagged_top,
            volume_error,
            probe_dropouts,
            weight_dropout,
        }
    }

    /// Header of `diagnostics.csv`, in the order of [`Diagnostics::csv_row`].
    pub const CSV_HEADER: &'static str = "t,bulk_density,bulk_density_sd,bulk_particles,holes,unflagged_top,volume_error,probe_dropouts,weight_dropout";

    /// One row of `diagnostics.csv`.
    pub fn csv_row(&self) -> String {
        format!(
            "{:.9},{:.6},{:.6},{},{},{},{:.6},{},{}",
            self.time,
            self.bulk_density,
            self.bulk_density_sd,
            self.bulk_particles,
            self.holes,
            self.unflagged_top,
            self.volume_error,
            self.probe_dropouts,
            self.weight_dropout as u8
        )
    }
}

/// Over a run: the extremes of the diagnostics and how many output samples had dropouts.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct DiagnosticsSummary {
    /// Output samples seen.
    pub samples: usize,
    /// Largest |⟨n*/n0⟩ − 1| of the bulk.
    pub max_bulk_density_error: f64,
    /// Largest spread of n*/n0 in the bulk.
    pub max_bulk_density_sd: f64,
    /// Largest number of holes in one sample.
    pub max_holes: usize,
    /// Largest number of unflagged top particles in one sample.
    pub max_unflagged_top: usize,
    /// Largest |volume error|.
    pub max_volume_error: f64,
    /// Samples in which at least one submerged probe dropped out.
    pub probe_dropout_samples: usize,
    /// Samples in which the vertical load fell below half the weight.
    pub weight_dropout_samples: usize,
}

impl DiagnosticsSummary {
    /// Adds one sample.
    pub fn add(&mut self, d: &Diagnostics) {
        let nan_max = |m: f64, v: f64| if v.is_nan() { m } else { m.max(v) };
        self.samples += 1;
        self.max_bulk_density_error =
            nan_max(self.max_bulk_density_error, (d.bulk_density - 1.0).abs());
        self.max_bulk_density_sd = nan_max(self.max_bulk_density_sd, d.bulk_density_sd);
        self.max_holes = self.max_holes.max(d.holes);
        self.max_unflagged_top = self.max_unflagged_top.max(d.unflagged_top);
        self.max_volume_error = nan_max(self.max_volume_error, d.volume_error.abs());
        self.probe_dropout_samples += (d.probe_dropouts > 0) as usize;
        self.weight_dropout_samples += d.weight_dropout as usize;
    }

    /// Why the output of a run that finished cannot be trusted, if it cannot: any sample with
    /// a submerged probe reading below half its hydrostatic pressure. The weight dropouts are
    /// counted and reported alongside, but they do not judge a run on their own: a collapsing
    /// column (a dam break) rightly loads the tank with less than its weight while its centre
    /// of mass accelerates downward (measured: fy below half the weight in 14 of 21 samples of
    /// the dam break's first 0.1 s).
    pub fn verdict(&self) -> Option<String> {
        if self.probe_dropout_samples == 0 {
            return None;
        }
        let share = |k: usize| 100.0 * k as f64 / self.samples.max(1) as f64;
        Some(format!(
            "load dropouts in the output: a submerged probe below half its hydrostatic pressure in {} of {} samples ({:.1} %), the vertical load below half the fluid's weight in {} ({:.1} %); see diagnostics.csv",
            self.probe_dropout_samples,
            self.samples,
            share(self.probe_dropout_samples),
            self.weight_dropout_samples,
            share(self.weight_dropout_samples)
        ))
    }
}

/// Whether a probe at `at` (inertial) reading `reading` is a dropout: at least
/// [`PROBE_DEPTH`] l0 under the surface of the fluid it touches
/// ([`ColumnTops::connected_top`], the surface half a spacing above the top particle) and
/// under the still-water level `still`, and below half of `rho_g` × that depth. A dry probe
/// is none. The still-water cap: a run-up sheet climbing the wall above the still level is a
/// jet whose pressure is far below hydrostatic (case 2's probe B, 1.7 l0 under the still
/// level at 6 mm, sat in one 14 % of the time).
fn probe_drops_out(tops: &ColumnTops, at: Vec2, still: f64, reading: f64, rho_g: f64) -> bool {
    let l0 = tops.l0;
    // Columns within 1.5 l0 of the probe: a side-wall probe sits l0/2 outside the wall face,
    // and the column grid starts at the leftmost fluid particle, so a reach of l0 found no
    // column beside a left-wall probe whenever no particle in the tank was within l0/2 of
    // that wall's face.
    let Some(top) = tops.connected_top(at.x, at.y, PROBE_REACH * l0) else {
        return false;
    };
    let depth = (top + 0.5 * l0).min(still) - at.y;
    depth >= PROBE_DEPTH * l0 && reading < 0.5 * rho_g * depth
}

/// The fluid particles' heights in l0-wide columns (inertial x), sorted in each column.
struct ColumnTops {
    x0: f64,
    l0: f64,
    heights: Vec<Vec<f64>>,
}

/// A vertical gap between successive particles (centre to centre) wider than this [l0] ends
/// the fluid connected to a probe: an air layer more than l0 thick. In a continuum, even a
/// disordered one, successive heights in one or two columns lie well under l0 apart.
const CONNECTED_GAP: f64 = 2.0;

/// The columns a probe's depth is measured in: those within this [l0] of the probe.
const PROBE_REACH: f64 = 1.5;

impl ColumnTops {
    fn new(pos: &[Vec2], l0: f64) -> ColumnTops {
        let finite = pos.iter().filter(|q| q.x.is_finite() && q.y.is_finite());
        let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| {
            (a.min(q.x), b.max(q.x))
        });
        if !(lo <= hi) || !((hi - lo) / l0 < 1e7) {
            return ColumnTops {
                x0: 0.0,
                l0,
                heights: Vec::new(),
            };
        }
        let columns = ((hi - lo) / l0).floor() as usize + 1;
        let mut heights = vec![Vec::new(); columns];
        for q in pos.iter().filter(|q| q.x.is_finite() && q.y.is_finite()) {
            let c = (((q.x - lo) / l0).floor() as usize).min(columns - 1);
            heights[c].push(q.y);
        }
        for column in &mut heights {
            column.sort_unstable_by(f64::total_cmp);
        }
        ColumnTops {
            x0: lo,
            l0,
            heights,
        }
    }

    fn column(&self, x: f64) -> Option<usize> {
        let c = ((x - self.x0) / self.l0).floor();
        (c >= 0.0 && (c as usize) < self.heights.len()).then_some(c as usize)
    }

    /// Top of the column holding x.
    fn top_at(&self, x: f64) -> Option<f64> {
        self.column(x).and_then(|c| self.heights[c].last().copied())
    }

    /// The columns within `reach` of x.
    fn columns_near(&self, x: f64, reach: f64) -> std::ops::Range<usize> {
        let lo = ((x - reach - self.x0) / self.l0).floor().max(0.0) as usize;
        let hi = ((x + reach - self.x0) / self.l0).floor();
        if hi < 0.0 || self.heights.is_empty() {
            return 0..0;
        }
        lo..(hi as usize).min(self.heights.len() - 1) + 1
    }

    /// The top of the fluid that touches height y in the columns within `reach` of x: from
    /// the lowest particle at or above y − l0 upwards, until a gap wider than
    /// [`CONNECTED_GAP`] l0. None when no particle is within 1.5 l0 above y (a dry probe:
    /// the fluid has run down below it; a floor probe, whose wall particle sits l0/2 below
    /// the floor, has the first fluid row l0 above it). Spray over a dry probe, or a crest
    /// over an air pocket, is not the surface the probe is under.
    fn connected_top(&self, x: f64, y: f64, reach: f64) -> Option<f64> {
        let l0 = self.l0;
        let mut near: Vec<f64> = self
            .columns_near(x, reach)
            .flat_map(|c| {
                let column = &self.heights[c];
                let from = column.partition_point(|&h| h < y - l0);
                column[from..].iter().copied()
            })
            .collect();
        near.sort_unstable_by(f64::total_cmp);
        let (&first, rest) = near.split_first()?;
        if first > y + 1.5 * l0 {
            return None;
        }
        let mut top = first;
        for &h in rest {
            if h - top > CONNECTED_GAP * l0 {
                break;
            }
            top = h;
        }
        Some(top)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recorder::NoRecorder;
    use crate::{Scene, Simulation};

    #[test]
    fn still_water_is_healthy() {
        let mut scene = Scene::bundled("hydrostatic").unwrap();
        scene.l0 = 0.01;
        let mut sim = Simulation::new(scene).unwrap();
        sim.advance_to(0.05, &mut NoRecorder).unwrap();
        let d = Diagnostics::of(&sim.view());
        // 10 rows, 20 columns: bulk = rows deeper than 4 l0 below the top row: 5 rows, a
        // sixth where settling puts the top row a little above its lattice place. Measured
        // (t = 50 ms): 100 bulk particles, ⟨n*/n0⟩ − 1 = −0.14 %, volume error −0.28 %; the
        // 2 % bounds are the still-water scatter of the wall probes (README, 2–3 % of ρgh),
        // which a settled bulk must not exceed.
        assert!((100..=120).contains(&d.bulk_particles), "{d:?}");
        assert!((d.bulk_density - 1.0).abs() < 0.02, "{d:?}");
        assert_eq!(d.holes, 0, "{d:?}");
        assert_eq!(d.probe_dropouts, 0, "{d:?}");
        assert!(!d.weight_dropout, "{d:?}");
        assert!(d.volume_error.abs() < 0.02, "{d:?}");
    }

    #[test]
    fn the_view_computes_once_per_state() {
        let mut scene = Scene::bundled("hydrostatic").unwrap();
        scene.l0 = 0.01;
        let mut sim = Simulation::new(scene).unwrap();
        sim.advance_to(0.01, &mut NoRecorder).unwrap();
        let a: *const Diagnostics = sim.view().diagnostics();
        let b: *const Diagnostics = sim.view().diagnostics();
        assert_eq!(a, b, "a second observer gets the same computation");
        assert_eq!(sim.view().diagnostics(), &Diagnostics::of(&sim.view()));
        sim.advance_to(0.02, &mut NoRecorder).unwrap();
        assert_eq!(
            sim.view().diagnostics().time,
            0.02,
            "a new state, new diagnostics"
        );
        assert_eq!(sim.view().diagnostics(), &Diagnostics::of(&sim.view()));
    }

    #[test]
    fn a_run_with_dropouts_is_not_ok() {
        let mut s = DiagnosticsSummary::default();
        let calm = Diagnostics {
            bulk_density: 1.0,
            ..Default::default()
        };
        s.add(&calm);
        s.add(&calm);
        assert_eq!(s.verdict(), None);
        s.add(&Diagnostics {
            probe_dropouts: 2,
            weight_dropout: true,
            bulk_density: f64::NAN,
            ..calm
        });
        let v = s.verdict().expect("a dropout must be reported");
        assert!(
            v.contains("1 of 3 samples") && v.contains("in 1 (33.3 %)"),
            "{v}"
        );
        assert_eq!(
            s.max_bulk_density_error, 0.0,
            "NaN (no bulk) is not an extreme"
        );
    }

    #[test]
    fn the_run_summary_carries_the_diagnostics() {
        let mut scene = Scene::bundled("hydrostatic").unwrap();
        scene.l0 = 0.01;
        let mut sim = Simulation::new(scene).unwrap();
        let s = crate::runner::run(&mut sim, Some(0.05), &mut NoRecorder, |_, _| {});
        assert_eq!(s.status, "ok");
        // t = 0 and every 5 ms to 50 ms.
        assert_eq!(s.diagnostics.samples, 11);
        assert_eq!(s.diagnostics.probe_dropout_samples, 0);
    }

    #[test]
    fn a_fluid_lifted_off_by_negative_gravity_is_no_dropout() {
        // Case 1 continued to 11 T: g_d(t) goes negative at 10.69 T; at 10.82 T it is back
        // to +0.02 g0 while the fluid, frozen in place with its upward velocity, still loads
        // nothing. That is the physics of a lifted fluid, not a dropout.
        let mut scene = Scene::bundled("case1_oscillating_gravity").unwrap();
        scene.l0 = 0.01;
        let mut sim = Simulation::new(scene).unwrap();
        let s = crate::runner::run(&mut sim, Some(0.1085), &mut NoRecorder, |_, _| {});
        let g_now = sim.gravity_at(sim.time());
        assert!(
            g_now > 0.0 && g_now < FREE_FALL_SHARE * sim.scene().gravity.g,
            "g = {g_now}"
        );
        assert_eq!(
            sim.outputs().force[1],
            0.0,
            "the lifted fluid loads nothing"
        );
        assert_eq!(
            s.diagnostics.probe_dropout_samples, 0,
            "{:?}",
            s.diagnostics
        );
        assert_eq!(
            s.diagnostics.weight_dropout_samples, 0,
            "{:?}",
            s.diagnostics
        );
        assert_eq!(s.status, "ok");
    }

    /// A lattice of `cols` × `rows` particles l0 apart, the first at (l0/2, y0 + l0/2).
    fn block(l0: f64, cols: usize, rows: usize, y0: f64) -> Vec<Vec2> {
        (0..cols)
            .flat_map(|i| {
                (0..rows).map(move |j| Vec2::new((i as f64 + 0.5) * l0, y0 + (j as f64 + 0.5) * l0))
            })
            .collect()
    }

    #[test]
    fn column_tops_find_the_surface_the_probe_touches() {
        let l0 = 0.1;
        // Four columns of three rows: tops at 0.25.
        let mut pos = block(l0, 4, 3, 0.0);
        let t = ColumnTops::new(&pos, l0);
        assert!((t.top_at(0.15).unwrap() - 0.25).abs() < 1e-12);
        assert!(t.top_at(-0.2).is_none());
        // A left-wall probe half a spacing outside the fluid, at the first row's height.
        let probe = (-0.5 * l0, 0.05);
        let top = t.connected_top(probe.0, probe.1, l0).unwrap();
        assert!((top - 0.25).abs() < 1e-12, "{top}");
        assert!(t.connected_top(-1.0, 0.05, l0).is_none(), "no column there");
        // Spray 5 l0 above the fluid: the highest particle of its column, not the surface
        // the probe is under; nor does it wet a probe above the fluid.
        pos.push(Vec2::new(0.05, 0.8));
        let t = ColumnTops::new(&pos, l0);
        assert!((t.top_at(0.05).unwrap() - 0.8).abs() < 1e-12);
        assert!((t.connected_top(probe.0, probe.1, l0).unwrap() - 0.25).abs() < 1e-12);
        assert!(t.connected_top(probe.0, 0.5, l0).is_none(), "a dry probe");
        // A crest over an air layer 3 l0 thick (4 l0 centre to centre): the fluid under
        // the air is what loads the probe. Successive particles 1.5 l0 apart (a thin layer of
        // air or a disordered continuum) do not end the column.
        let mut crest = block(l0, 4, 3, 0.0);
        crest.extend(block(l0, 4, 2, 0.6));
        let t = ColumnTops::new(&crest, l0);
        assert!((t.connected_top(probe.0, probe.1, l0).unwrap() - 0.25).abs() < 1e-12);
        let mut loose = block(l0, 4, 3, 0.0);
        loose.extend(block(l0, 4, 2, 0.35));
        let t = ColumnTops::new(&loose, l0);
        assert!((t.connected_top(probe.0, probe.1, l0).unwrap() - 0.5).abs() < 1e-12);
        // A floor probe under the first row (its wall particle l0/2 below the floor).
        assert!((t.connected_top(0.15, -0.05, l0).unwrap() - 0.5).abs() < 1e-12);
    }

    #[test]
    fn a_submerged_wet_probe_reading_low_drops_out_a_dry_one_does_not() {
        let l0 = 0.01;
        let rho_g = 1000.0 * 9.81;
        // 10 rows of fluid (surface at 0.1 m), still level 0.1 m; a left-wall probe at
        // y = 0.05 is 5 l0 under it: hydrostatic 490.5 Pa, a dropout below 245.25 Pa.
        let mut pos = block(l0, 20, 10, 0.0);
        let probe = Vec2::new(-0.5 * l0, 0.05);
        let t = ColumnTops::new(&pos, l0);
        assert!(!probe_drops_out(&t, probe, 0.1, 250.0, rho_g));
        assert!(probe_drops_out(&t, probe, 0.1, 240.0, rho_g));
        // The fluid held 0.2 l0 off the wall (its first column 0.7 l0 from the face): the
        // probe is as wet and is still checked.
        let off: Vec<Vec2> = pos.iter().map(|q| q + Vec2::new(0.2 * l0, 0.0)).collect();
        let t_off = ColumnTops::new(&off, l0);
        assert!(probe_drops_out(&t_off, probe, 0.1, 240.0, rho_g));
        // The still level caps the depth: with it at 0.065 m, 1.5 l0 over the probe, the
        // probe is not checked at all.
        assert!(!probe_drops_out(&t, probe, 0.065, 0.0, rho_g));
        // The water has run down to 3 rows at the wall (the left five columns), spray hangs
        // above the probe: the probe is dry, a reading of 0 is right.
        pos.retain(|q| q.x > 5.0 * l0 || q.y < 0.03);
        pos.push(Vec2::new(0.5 * l0, 0.12));
        pos.push(Vec2::new(1.5 * l0, 0.115));
        let t = ColumnTops::new(&pos, l0);
        assert!(!probe_drops_out(&t, probe, 0.1, 0.0, rho_g));
        // The same run-down with the probe lower, at y = 0.005 inside the three rows: wet,
        // 2.5 l0 under their surface (0.03 m): 0 Pa is a dropout, 123 Pa is not.
        let low = Vec2::new(-0.5 * l0, 0.005);
        assert!(probe_drops_out(&t, low, 0.1, 0.0, rho_g));
        assert!(!probe_drops_out(&t, low, 0.1, 123.0, rho_g));
    }
}
