//! Streams a run to Rerun (<https://rerun.io>): an `.rrd` file or a live viewer.
//!
//! This is the only crate of the workspace that depends on `rerun` (pinned to `=0.36.3`); the
//! CLI and the FMU use it behind their cargo feature `rerun`. Users' notes: docs/RERUN.md.
//!
//! # What is logged
//!
//! Two timelines on every row: `step` (sequence: solver steps since the start) and `sim_time`
//! (duration: simulated seconds). Wall-clock `log_time` is off, so two identical runs write
//! the same data.
//!
//! | entity | what | when |
//! |---|---|---|
//! | `tank/outline` | `LineStrips2D` of the tank walls, tank coordinates | static |
//! | `tank/outline`, `tank/walls` | `Transform3D`: tank motion (tank → inertial) | every cloud frame |
//! | `tank/walls` | `Points2D` of wall (darker) and dummy particles, tank coordinates | static |
//! | `tank/fluid` | `Points2D` of the fluid, inertial coordinates, radius l0/2, coloured by pressure; raw pressure [Pa] as the untyped `pressure` field (f64) | every cloud frame |
//! | `probes/<name>` | `Scalars`: probe pressure [Pa] | every solver step |
//! | `force/x`, `force/y`, `moment/z` | `Scalars`: wall load [N/m], moment [N] | every solver step |
//! | `solver/dt`, `solver/ppe_iterations`, `solver/residual` | `Scalars` | every solver step |
//! | `diagnostics/*` (bulk density and spread, holes, unflagged tops, volume error, dropouts) | `Scalars` | every output time |
//!
//! Scalars are buffered and sent as columns (`send_columns`, one chunk per entity) with every
//! cloud, every 256 steps and at the end: every step is in the file, at a fraction of the cost
//! of one `log` call per value.
//!
//! Clouds: at the start, at the first step at or after every multiple of the cloud interval,
//! and at the end.
//!
//! Geometry is logged **y-down** ([`view_y`]: every y negated, the motion transform mirrored):
//! Rerun's 2D views are y-down, and a flip transform on a parent entity is not applied by a
//! view whose origin is at or below that parent (the viewer's heuristic layout puts one at
//! `/tank`), so only data logged y-down shows the tank the right way up in every layout.
//! Per-particle values (`pressure`, the colour-scale bounds) are untyped arrow fields, not
//! `Scalar` components, so the viewer's time-series heuristics leave them alone.
//!
//! The blueprint ([`default_blueprint`]) is sent as the *active* and the default one
//! (`with_blueprint`): a default-only blueprint loses to the heuristic layout the viewer has
//! already made (or persisted) for the application.
//!
//! Colour scale ([`PressureScale`]): Turbo, from p = 0 (dark blue) to p = ρ g H (dark red),
//! H the tank height, clamped at both ends (suction shows as the lowest colour).

use slosh::sim::StepView;

/// Default interval between particle clouds [s of simulated time]: 30 frames per simulated
/// second, which replays smoothly at real-time speed.
pub const DEFAULT_CLOUD_INTERVAL: f64 = 1.0 / 30.0;

/// Options of a Rerun recorder.
#[derive(Debug, Clone, PartialEq)]
pub struct RerunOptions {
    /// Simulated time between particle clouds [s]; 0 logs a cloud after every step.
    pub cloud_interval: f64,
    /// Upper end of the colour scale [Pa]; None: ρ g H of the scene.
    pub pressure_max: Option<f64>,
}

impl Default for RerunOptions {
    fn default() -> Self {
        RerunOptions {
            cloud_interval: DEFAULT_CLOUD_INTERVAL,
            pressure_max: None,
        }
    }
}

impl RerunOptions {
    pub fn check(&self) -> Result<(), String> {
        if !(self.cloud_interval.is_finite() && self.cloud_interval >= 0.0) {
            return Err(format!(
                "cloud interval must be a time ≥ 0 s, got {}",
                self.cloud_interval
            ));
        }
        if let Some(p) = self.pressure_max {
            if !(p.is_finite() && p > 0.0) {
                return Err(format!("pressure_max must be > 0 Pa, got {p}"));
            }
        }
        Ok(())
    }
}

/// Where a recording goes, parsed from a target string.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target {
    /// An `.rrd` file.
    File(std::path::PathBuf),
    /// A live viewer's gRPC proxy, `rerun+http://host:port/proxy`.
    Viewer(String),
}

impl Target {
    /// `rerun+http://…` / `rerun+https://…` is a viewer; a path ending in `.rrd` is a file.
    pub fn parse(target: &str) -> Result<Target, String> {
        let t = target.trim();
        if t.starts_with("rerun+http://") || t.starts_with("rerun+https://") {
            Ok(Target::Viewer(t.to_string()))
        } else if t.to_ascii_lowercase().ends_with(".rrd") {
            Ok(Target::File(t.into()))
        } else {
            Err(format!(
                "Rerun target `{target}` is neither an .rrd path nor a rerun+http:// URL"
            ))
        }
    }
}

/// Opens a Rerun recorder with default options on `target`: a path ending in `.rrd`, or the
/// `rerun+http://…/proxy` URL of a running viewer. Nothing is logged until `on_start`.
/// Without the `rerun` feature this returns an error naming the feature.
pub fn open_recorder(
    target: &str,
    sim: &StepView,
) -> Result<Box<dyn slosh::Recorder + Send>, String> {
    open_recorder_with(target, sim, &RerunOptions::default())
}

/// [`open_recorder`] with options.
pub fn open_recorder_with(
    target: &str,
    sim: &StepView,
    options: &RerunOptions,
) -> Result<Box<dyn slosh::Recorder + Send>, String> {
    open_recorder_on(&[target], sim, options)
}

/// One recorder on several targets (e.g. an `.rrd` file and a live viewer): one recording
/// stream with a sink per target, so the file and the viewer hold the same recording (same
/// recording id, same blueprint with the same view ids) and the run is logged once.
pub fn open_recorder_on(
    targets: &[&str],
    sim: &StepView,
    options: &RerunOptions,
) -> Result<Box<dyn slosh::Recorder + Send>, String> {
    let targets = targets
        .iter()
        .map(|t| Target::parse(t))
        .collect::<Result<Vec<_>, _>>()?;
    options.check()?;
    Ok(Box::new(imp::RerunRecorder::open_on(
        &targets, sim, options,
    )?))
}

/// The fixed colour scale of the fluid particles: Turbo over [p_min, p_max], clamped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PressureScale {
    pub p_min: f64,
    pub p_max: f64,
}

impl PressureScale {
    /// 0 to ρ g H (H the tank height), or to `pressure_max` when given.
    pub fn of(sim: &StepView, pressure_max: Option<f64>) -> PressureScale {
        let s = sim.scene();
        let p_max = pressure_max.unwrap_or(s.fluid.density * s.gravity.g.abs() * s.tank.height);
        PressureScale {
            p_min: 0.0,
            p_max: if p_max.is_finite() && p_max > 0.0 {
                p_max
            } else {
                1.0
            },
        }
    }
    /// Position of p on the scale, in [0, 1] (NaN maps to 0).
    pub fn unit(&self, p: f64) -> f64 {
        let u = (p - self.p_min) / (self.p_max - self.p_min);
        if u.is_nan() {
            0.0
        } else {
            u.clamp(0.0, 1.0)
        }
    }
    /// RGB of pressure p.
    pub fn rgb(&self, p: f64) -> [u8; 3] {
        let c = colorous::TURBO.eval_continuous(self.unit(p));
        [c.r, c.g, c.b]
    }
}

/// The 2D view's coordinates of a point [m]: x, −y (Rerun's 2D views are y-down).
pub fn view_y(x: f64, y: f64) -> [f32; 2] {
    [x as f32, -y as f32]
}

pub use imp::{default_blueprint, recording_builder, RerunRecorder, APP_ID};

mod imp {
    use super::{view_y, PressureScale, RerunOptions, Target};
    use rerun::blueprint::{
        Blueprint, Horizontal, Spatial2DView, TimePanel, TimeSeriesView, Vertical,
    };
    use rerun::external::arrow::array::{ArrayRef, Float64Array};
    use rerun::{AsComponents, RecordingStream};
    use slosh::recorder::{RecResult, Recorder};
    use slosh::sim::StepView;
    use std::sync::Arc;

    /// Application id of slosh recordings (the viewer keys blueprints by it).
    pub const APP_ID: &str = "slosh";

    /// Logs a run to a Rerun recording stream (see the module docs for the entities).
    pub struct RerunRecorder {
        rec: RecordingStream,
        options: RerunOptions,
        scale: PressureScale,
        probe_paths: Vec<String>,
        /// Simulated time of the last cloud (None before the first).
        last_cloud: Option<f64>,
        /// Step of the last cloud.
        last_cloud_step: Option<u64>,
        positions: Vec<[f32; 2]>,
        colors: Vec<rerun::Color>,
        pressures: Vec<f64>,
        clouds: u64,
        /// Scalars of the steps since the last flush, sent as columns (one chunk per entity).
        scalars: ScalarBuffer,
        solver: ScalarBuffer,
    }

    /// Per-step scalar rows waiting to be sent with `send_columns`.
    #[derive(Default)]
    struct ScalarBuffer {
        steps: Vec<i64>,
        times: Vec<f64>,
        /// (entity path, values), one value per buffered step.
        series: Vec<(String, Vec<f64>)>,
    }

    impl ScalarBuffer {
        fn new(paths: impl IntoIterator<Item = String>) -> Self {
            ScalarBuffer {
                series: paths.into_iter().map(|p| (p, Vec::new())).collect(),
                ..Default::default()
            }
        }
        fn push(&mut self, step: u64, t: f64, values: impl IntoIterator<Item = f64>) {
            self.steps.push(step as i64);
            self.times.push(t);
            for ((_, v), x) in self.series.iter_mut().zip(values) {
                v.push(x);
            }
        }
        fn len(&self) -> usize {
            self.steps.len()
        }
        fn flush(&mut self, rec: &RecordingStream) -> RecResult {
            if self.steps.is_empty() {
                return Ok(());
            }
            for (path, values) in &mut self.series {
                let columns = rerun::Scalars::new(values.drain(..))
                    .columns_of_unit_batches()
                    .map_err(err)?;
                rec.send_columns(
                    path.as_str(),
                    [
                        rerun::TimeColumn::new_sequence("step", self.steps.iter().copied()),
                        rerun::TimeColumn::new_duration_secs(
                            "sim_time",
                            self.times.iter().copied(),
                        ),
                    ],
                    columns,
                )
                .map_err(err)?;
            }
            self.steps.clear();
            self.times.clear();
            Ok(())
        }
    }

    /// Scalar rows are sent at least this often (and with every cloud, and at the end).
    const MAX_BUFFERED_STEPS: usize = 256;

    /// An untyped f64 arrow array (logged with `with_component_from_data`).
    fn f64_array(values: impl IntoIterator<Item = f64>) -> ArrayRef {
        Arc::new(Float64Array::from_iter_values(values))
    }

    fn create_parent(path: &std::path::Path) -> Result<(), String> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        }
        Ok(())
    }

    fn err(e: impl std::fmt::Display) -> String {
        format!("rerun: {e}")
    }

    /// The layout: the tank view above the probe and force plots.
    pub fn default_blueprint() -> Blueprint {
        Blueprint::new(
            Vertical::new([
                Spatial2DView::new("Tank")
                    .with_origin("/tank")
                    .with_contents(["/tank/**"])
                    .into(),
                Horizontal::new([
                    TimeSeriesView::new("Probe pressure [Pa]")
                        .with_origin("/probes")
                        .into(),
                    TimeSeriesView::new("Wall load [N/m, N]")
                        .with_contents(["/force/**", "/moment/**"])
                        .into(),
                    TimeSeriesView::new("Solver")
                        .with_origin("/solver")
                        .with_visible(false)
                        .into(),
                ])
                .into(),
            ])
            .with_row_shares([3.0, 2.0]),
        )
        .with_time_panel(TimePanel::new().with_timeline("sim_time"))
    }

    /// The stream builder of every slosh recording: application id, recording name, and the
    /// blueprint sent as both the *active* and the default blueprint of the application.
    ///
    /// Rerun 0.36: `make_default` alone only becomes active when the viewer has no active
    /// blueprint for the app, and the viewer makes a heuristic one as soon as data arrive (or
    /// restores the one it persisted): the user then sees the heuristic grid. `make_active`
    /// activates ours when it has been fully received, for a file and a live stream alike;
    /// "Reset to default blueprint" still brings it back after edits.
    pub fn recording_builder(sim: &StepView) -> rerun::RecordingStreamBuilder {
        rerun::RecordingStreamBuilder::new(APP_ID)
            .recording_name(sim.scene().name.clone())
            .with_blueprint(default_blueprint())
    }

    impl RerunRecorder {
        /// A recorder on a file or a live viewer, with the blueprint made active.
        pub fn open(
            target: &Target,
            sim: &StepView,
            options: &RerunOptions,
        ) -> Result<RerunRecorder, String> {
            Self::open_on(std::slice::from_ref(target), sim, options)
        }

        /// A recorder on one stream with a sink per target (see [`super::open_recorder_on`]).
        pub fn open_on(
            targets: &[Target],
            sim: &StepView,
            options: &RerunOptions,
        ) -> Result<RerunRecorder, String> {
            options.check()?;
            let builder = recording_builder(sim);
            let target = match targets {
                [] => return Err("no Rerun target".into()),
                [one] => one,
                several => {
                    let mut sinks: Vec<Box<dyn rerun::sink::LogSink>> = Vec::new();
                    for t in several {
                        sinks.push(match t {
                            Target::File(path) => {
                                create_parent(path)?;
                                Box::new(
                                    rerun::sink::FileSink::new(path).map_err(|e| {
                                        format!("cannot write {}: {e}", path.display())
                                    })?,
                                )
                            }
                            Target::Viewer(url) => {
                                let uri: rerun::external::re_uri::ProxyUri = url
                                    .parse()
                                    .map_err(|e| format!("not a Rerun viewer URL `{url}`: {e}"))?;
                                Box::new(rerun::sink::GrpcSink::new(uri))
                            }
                        });
                    }
                    let rec = builder.set_sinks(sinks).map_err(err)?;
                    return Ok(Self::with_stream(rec, sim, options));
                }
            };
            let rec = match target {
                Target::File(path) => {
                    create_parent(path)?;
                    builder
                        .save(path)
                        .map_err(|e| format!("cannot write {}: {e}", path.display()))?
                }
                Target::Viewer(url) => builder
                    .connect_grpc_opts(url.clone())
                    .map_err(|e| format!("cannot connect to the Rerun viewer at {url}: {e}"))?,
            };
            Ok(Self::with_stream(rec, sim, options))
        }

        /// A recorder on an existing stream (e.g. `RecordingStreamBuilder::memory()` in tests).
        pub fn with_stream(
            rec: RecordingStream,
            sim: &StepView,
            options: &RerunOptions,
        ) -> RerunRecorder {
            rec.set_log_time_enabled(false);
            rec.set_log_tick_enabled(false);
            let probe_paths: Vec<String> = sim
                .probe_names()
                .iter()
                .map(|n| format!("probes/{n}"))
                .collect();
            let mut paths = probe_paths.clone();
            paths.extend(["force/x", "force/y", "moment/z"].map(String::from));
            RerunRecorder {
                scalars: ScalarBuffer::new(paths),
                solver: ScalarBuffer::new(
                    ["solver/dt", "solver/ppe_iterations", "solver/residual"].map(String::from),
                ),
                rec,
                options: options.clone(),
                scale: PressureScale::of(sim, options.pressure_max),
                probe_paths,
                last_cloud: None,
                last_cloud_step: None,
                positions: Vec::new(),
                colors: Vec::new(),
                pressures: Vec::new(),
                clouds: 0,
            }
        }

        /// The stream (for hosts that log more, or flush).
        pub fn stream(&self) -> &RecordingStream {
            &self.rec
        }

        /// Particle clouds logged so far.
        pub fn clouds(&self) -> u64 {
            self.clouds
        }

        fn set_time(&self, sim: &StepView) {
            self.rec.set_time_sequence("step", sim.stats().steps as i64);
            self.rec.set_duration_secs("sim_time", sim.time());
        }

        fn log_static(&self, sim: &StepView) -> RecResult {
            let r = &self.rec;
            let scene = sim.scene();
            // y up on screen: the data are logged y-down (see the module docs).
            let (l, h) = (scene.tank.length, scene.tank.height);
            let corners: Vec<(f64, f64)> = if scene.tank.closed {
                vec![(0.0, 0.0), (l, 0.0), (l, h), (0.0, h), (0.0, 0.0)]
            } else {
                vec![(0.0, h), (0.0, 0.0), (l, 0.0), (l, h)]
            };
            let strip: Vec<[f32; 2]> = corners.into_iter().map(|(x, y)| view_y(x, y)).collect();
            r.log_static(
                "tank/outline",
                &rerun::LineStrips2D::new([strip])
                    .with_colors([rerun::Color::from_rgb(40, 40, 40)])
                    .with_radii([rerun::Radius::new_ui_points(1.5)]),
            )
            .map_err(err)?;
            let p = sim.particles();
            let walls: Vec<[f32; 2]> = p.rest.iter().map(|q| view_y(q.x, q.y)).collect();
            let colors: Vec<rerun::Color> = (0..p.rest.len())
                .map(|k| {
                    if k < p.n_wall {
                        rerun::Color::from_rgb(110, 110, 110)
                    } else {
                        rerun::Color::from_rgb(185, 185, 185)
                    }
                })
                .collect();
            r.log_static(
                "tank/walls",
                &rerun::Points2D::new(walls)
                    .with_colors(colors)
                    .with_radii([(0.5 * sim.l0()) as f32]),
            )
            .map_err(err)?;
            r.log_static(
                "tank/fluid",
                &rerun::AnyValues::default()
                    .with_component_from_data("pressure_scale_min", f64_array([self.scale.p_min]))
                    .with_component_from_data("pressure_scale_max", f64_array([self.scale.p_max]))
                    .with_component::<rerun::components::Text>(
                        "colour_scale",
                        [format!(
                            "Turbo: p = {} Pa (dark blue) to {:.1} Pa (dark red), clamped",
                            self.scale.p_min, self.scale.p_max
                        )],
                    ),
            )
            .map_err(err)?;
            for path in &self.probe_paths {
                r.log_static(path.as_str(), &rerun::SeriesLines::new().with_widths([1.5]))
                    .map_err(err)?;
            }
            Ok(())
        }

        /// Buffers this step's scalars; sends them when the buffer is full.
        fn log_scalars(&mut self, sim: &StepView) -> RecResult {
            let o = sim.outputs();
            let st = sim.stats();
            let values = o
                .probes
                .iter()
                .copied()
                .chain([o.force[0], o.force[1], o.moment]);
            self.scalars.push(st.steps, sim.time(), values);
            if st.steps > 0 {
                self.solver.push(
                    st.steps,
                    sim.time(),
                    [st.last_dt, st.last_ppe_iterations as f64, st.last_residual],
                );
            }
            if self.scalars.len() >= MAX_BUFFERED_STEPS {
                self.flush_scalars()?;
            }
            Ok(())
        }

        fn flush_scalars(&mut self) -> RecResult {
            self.scalars.flush(&self.rec)?;
            self.solver.flush(&self.rec)
        }

        /// Clouds fall on the grid k·interval of simulated time (the first step at or after
        /// each grid time), so frames do not drift with the step size.
        fn cloud_due(&self, sim: &StepView) -> bool {
            let Some(last) = self.last_cloud else {
                return true;
            };
            let dt = self.options.cloud_interval;
            if dt <= 0.0 {
                return true;
            }
            let eps = 1e-9 * sim.time().abs().max(1.0);
            let next = ((last + eps) / dt).floor() * dt + dt;
            sim.time() >= next - eps
        }

        fn log_cloud(&mut self, sim: &StepView) -> RecResult {
            let p = sim.particles();
            let n = p.n_fluid;
            self.positions.clear();
            self.colors.clear();
            self.pressures.clear();
            for i in 0..n {
                let x = sim.inertial_position(i);
                self.positions.push(view_y(x.x, x.y));
                let pi = p.pressure[i];
                let [r, g, b] = self.scale.rgb(pi);
                self.colors.push(rerun::Color::from_rgb(r, g, b));
                self.pressures.push(pi);
            }
            let points = rerun::Points2D::new(self.positions.iter().copied())
                .with_colors(self.colors.iter().copied())
                .with_radii([(0.5 * sim.l0()) as f32]);
            // Untyped f64 (no `Scalar` type): one value per point, not a time series.
            let pressure = rerun::AnyValues::default()
                .with_component_from_data("pressure", f64_array(self.pressures.iter().copied()));
            self.rec
                .log("tank/fluid", &[&points as &dyn AsComponents, &pressure])
                .map_err(err)?;
            // Tank motion: the image of the tank origin, and the roll angle. In the y-down
            // view (mirror F: y -> -y) x = R(θ) q + o becomes F x = R(−θ) (F q) + F o.
            let k = sim.kinematics();
            let origin = k.to_inertial(slosh::particles::Vec2::zeros(), sim.roll_axis());
            let [ox, oy] = view_y(origin.x, origin.y);
            let motion = rerun::Transform3D::from_translation_rotation(
                [ox, oy, 0.0],
                rerun::RotationAxisAngle::new(
                    [0.0, 0.0, 1.0],
                    rerun::Angle::from_radians(-k.theta as f32),
                ),
            );
            self.rec.log("tank/walls", &motion).map_err(err)?;
            self.rec.log("tank/outline", &motion).map_err(err)?;
            self.last_cloud = Some(sim.time());
            self.last_cloud_step = Some(sim.stats().steps);
            self.clouds += 1;
            // A live viewer sees the plots advance with the clouds.
            self.flush_scalars()
        }
    }

    impl Recorder for RerunRecorder {
        fn on_start(&mut self, sim: &StepView) -> RecResult {
            self.log_static(sim)?;
            self.set_time(sim);
            self.log_scalars(sim)?;
            self.log_cloud(sim)
        }
        fn on_step(&mut self, sim: &StepView) -> RecResult {
            self.set_time(sim);
            self.log_scalars(sim)?;
            if self.cloud_due(sim) {
                self.log_cloud(sim)?;
            }
            Ok(())
        }
        fn on_output(&mut self, sim: &StepView) -> RecResult {
            // The health of the state at every output time (src/diagnostics.rs), beside the
            // per-step scalars: O(N) each, so not every step.
            self.set_time(sim);
            let d = sim.diagnostics();
            for (path, v) in [
                ("diagnostics/bulk_density", d.bulk_density),
                ("diagnostics/bulk_density_sd", d.bulk_density_sd),
                ("diagnostics/holes", d.holes as f64),
                ("diagnostics/unflagged_top", d.unflagged_top as f64),
                ("diagnostics/volume_error", d.volume_error),
                ("diagnostics/probe_dropouts", d.probe_dropouts as f64),
                ("diagnostics/weight_dropout", d.weight_dropout as u8 as f64),
            ] {
                self.rec.log(path, &rerun::Scalars::new([v])).map_err(err)?;
            }
            Ok(())
        }
        fn on_finish(&mut self, sim: &StepView) -> RecResult {
            // The final state is always a frame.
            if self.last_cloud_step != Some(sim.stats().steps) {
                self.set_time(sim);
                self.log_cloud(sim)?;
            }
            self.flush_scalars()?;
            self.rec.flush_blocking().map_err(err)
        }
    }
}
