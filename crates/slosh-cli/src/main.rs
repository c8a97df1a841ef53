//! The `slosh` command line: run scene files, benchmark, list the bundled scenes.

mod fmu;
mod host_logger;
mod lab_args;
mod rerun_args;

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use slosh::checkpoint::{self, Checkpoint, CheckpointPolicy};
use slosh::recorder::{resume_csv, CsvRecorder, DiagnosticsCsvRecorder, Recorder, Recorders};
use slosh::runner::{run_with, RunOptions, Summary};
use slosh::scene::{Overrides, PpeMethod, Scene, Variant, BUNDLED};
use slosh::Simulation;
use slosh_lab::bench::{self, BenchCase, ScalingOptions as BenchScaling};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Counts heap bytes so `slosh bench --scaling` can report memory per particle (a relaxed
/// atomic add per allocation; the step allocates little).
#[global_allocator]
static ALLOC: slosh_lab::alloc::CountingAlloc = slosh_lab::alloc::CountingAlloc;

#[derive(Parser)]
#[command(
    name = "slosh",
    version,
    about = "2D MPS (CMPS-HS, SL-SV / HL-HV) sloshing solver. With no command, runs the embedded default scene."
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene: a TOML file, or the name of a bundled scene (see `slosh scenes`).
    Run(RunArgs),
    /// The dam-break benchmark: µs per particle-step at l0 = 0.01 and 0.005 m, one and two threads.
    Bench {
        /// Simulated time per case [s] (default: the scene's 0.5 s).
        #[arg(long)]
        until: Option<f64>,
        /// Also time the sparse-Cholesky PPE solver.
        #[arg(long)]
        cholesky: bool,
        /// Resolutions to run [m] (default 0.01,0.005; with --scaling 0.01 halved down to 0.0003125).
        #[arg(long, value_delimiter = ',')]
        l0: Option<Vec<f64>>,
        /// Scaling: each resolution for a fixed number of steps; prints µs per particle-step,
        /// PPE iterations and heap bytes per particle against N, writes scaling.csv and
        /// scaling.png to --out.
        #[arg(long)]
        scaling: bool,
        /// Timed steps per case (--scaling; at least these: whole runs of about eleven steps).
        #[arg(long, default_value_t = 10)]
        steps: u64,
        /// Untimed steps before them (--scaling; at least these).
        #[arg(long, default_value_t = 2)]
        warmup: u64,
        /// Thread counts (--scaling).
        #[arg(long, value_delimiter = ',', default_values_t = vec![1, 2])]
        threads: Vec<usize>,
        /// Output folder of --scaling.
        #[arg(long, default_value = "slosh-out/bench")]
        out: PathBuf,
        /// CG preconditioners to run each case with: amg-carried (the default: the hierarchy
        /// carried over between steps, `solver.amg_carry_over`), amg (a fresh hierarchy every
        /// step), ic0, jacobi (e.g. ic0,amg-carried).
        #[arg(long, value_delimiter = ',', default_values_t = vec![String::from("amg-carried")])]
        preconditioner: Vec<String>,
        /// With --scaling: fit and plot the rows of this scaling.csv (to --out) instead of
        /// running; the other run options are not used.
        #[arg(long)]
        from_csv: Option<PathBuf>,
    },
    /// List the bundled scenes.
    Scenes,
    /// Open a Rerun recording (.rrd) in the Rerun viewer (see docs/RERUN.md).
    Replay {
        /// The .rrd file written by `slosh run … --rrd`.
        file: PathBuf,
    },
    /// The FMI 2.0 co-simulation FMU: `fmu build`, `fmu bench`.
    #[command(subcommand)]
    Fmu(fmu::FmuCommand),
    /// Extreme but legal scenes, full length, with a health check; writes docs/STRESS.md.
    Stress(lab_args::StressArgsCli),
    /// Speed against accuracy: sweep l0, variant, PPE tolerance, Courant (docs/ACCURACY.md).
    Study(lab_args::StudyArgsCli),
}

#[derive(clap::Args)]
struct RunArgs {
    /// The scene: a TOML file or a bundled scene's name (optional with --resume).
    #[arg(required_unless_present = "resume")]
    scene: Option<String>,
    /// Output directory (default: slosh-out/<scene name>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Continue the run whose output folder this is, from its checkpoint.slosh: the rows
    /// after the checkpoint are written again, the same as without the stop. Give --until to
    /// run past the first run's end (default: to the end the first run was going to).
    #[arg(long, value_name = "DIR")]
    resume: Option<PathBuf>,
    /// Wall-clock seconds between checkpoints (at output times; 0 = only at the end).
    #[arg(long, value_name = "S", default_value_t = 300.0)]
    checkpoint_every: f64,
    /// Override the scene's variant.
    #[arg(long, value_parser = ["sl-sv", "hl-hv"])]
    variant: Option<String>,
    /// Override the particle spacing l0 [m].
    #[arg(long)]
    l0: Option<f64>,
    /// Stop at this time [s] instead of the scene's end.
    #[arg(long)]
    until: Option<f64>,
    /// Worker threads (0 = all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// PPE solver.
    #[arg(long, value_parser = ["cg", "cholesky"])]
    solver: Option<String>,
    /// Override the scene's step cap `time.dt_max` [s]; the Courant, acceleration, pressure
    /// and forcing-period limits still apply (e.g. 0.01 lets a coarse coupling run take the
    /// steps its flow allows)
    #[arg(long, value_name = "S")]
    dt_max: Option<f64>,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
    #[command(flatten)]
    rerun: rerun_args::RerunArgs,
}

fn load_scene(arg: &str) -> Result<Scene, String> {
    let path = Path::new(arg);
    if path.is_file() {
        return Scene::from_file(path).map_err(|e| e.to_string());
    }
    if BUNDLED.iter().any(|(n, _)| *n == arg) {
        return Scene::bundled(arg).map_err(|e| e.to_string());
    }
    Err(format!(
        "`{arg}` is neither a scene file nor a bundled scene (bundled: {})",
        BUNDLED
            .iter()
            .map(|(n, _)| *n)
            .collect::<Vec<_>>()
            .join(", ")
    ))
}

fn apply_overrides(scene: &mut Scene, a: &RunArgs) -> Result<(), String> {
    let variant = match &a.variant {
        Some(v) => Some(Variant::parse(v).ok_or_else(|| format!("--variant: unknown `{v}`"))?),
        None => None,
    };
    let method = a.solver.as_deref().map(|s| {
        if s == "cholesky" {
            PpeMethod::Cholesky
        } else {
            PpeMethod::Cg
        }
    });
    if let Some(u) = a.until {
        if !(u.is_finite() && u > 0.0) {
            return Err(format!("--until: must be a positive time, got {u}"));
        }
    }
    Overrides {
        l0: a.l0,
        variant,
        threads: a.threads,
        method,
        dt_max: a.dt_max,
        ..Overrides::default()
    }
    .apply(scene)
    .map_err(|e| format!("with the command-line overrides: {e}"))
}

fn run_scene(a: RunArgs) -> Result<Summary, String> {
    if let Some(u) = a.until {
        if !(u.is_finite() && u > 0.0) {
            return Err(format!("--until: must be a positive time, got {u}"));
        }
    }
    if !(a.checkpoint_every.is_finite() && a.checkpoint_every >= 0.0) {
        return Err(format!(
            "--checkpoint-every: must be a number of seconds >= 0, got {}",
            a.checkpoint_every
        ));
    }
    let (mut sim, resume, out) = match &a.resume {
        Some(dir) => {
            let (sim, meta) = resume_point(dir, &a)?;
            (sim, Some(meta), dir.clone())
        }
        None => {
            let mut scene = load_scene(a.scene.as_deref().unwrap_or("default"))?;
            apply_overrides(&mut scene, &a)?;
            let out = a
                .out
                .clone()
                .unwrap_or_else(|| PathBuf::from("slosh-out").join(&scene.name));
            (
                Simulation::new(scene).map_err(|e| e.to_string())?,
                None,
                out,
            )
        }
    };
    std::fs::create_dir_all(&out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    if resume.is_none() {
        // A checkpoint left by an earlier run in this folder belongs to that run: resuming
        // from it would splice its rows onto this run's.
        let stale = out.join(checkpoint::FILE_NAME);
        if stale.exists() {
            std::fs::remove_file(&stale)
                .map_err(|e| format!("cannot remove the old {}: {e}", stale.display()))?;
        }
    }
    let end = a
        .until
        .or(resume.as_ref().map(|m| m.end))
        .unwrap_or(sim.scene().time.end);
    if !a.quiet {
        let (fluid, total) = sim.scene().particle_counts();
        let from = match &resume {
            Some(_) => format!(", resumed at t = {} s", sim.time()),
            None => String::new(),
        };
        eprintln!(
            "slosh: {} ({}), l0 = {} m, {} fluid / {} particles, to t = {} s{from}",
            sim.scene().name,
            sim.scene().physics.variant.as_str(),
            sim.l0(),
            fluid,
            total,
            end
        );
    }
    let mut recorders = match &resume {
        Some(_) => {
            let (probes, diagnostics) = resume_csv(&out, &sim.view())?;
            Recorders(vec![
                Box::new(probes) as Box<dyn Recorder>,
                Box::new(diagnostics),
            ])
        }
        None => Recorders(vec![
            Box::new(CsvRecorder::create(&out.join("probes.csv"))?) as Box<dyn Recorder>,
            Box::new(DiagnosticsCsvRecorder::create(
                &out.join("diagnostics.csv"),
            )?),
        ]),
    };
    recorders.0.extend(a.rerun.recorders(&sim.view())?);
    let bar = if a.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(1000)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:40} {percent:>3}% t = {msg} s  [{elapsed_precise} < {eta_precise}]",
        )
        .unwrap(),
    );
    let options = RunOptions {
        until: a.until,
        checkpoint: Some(CheckpointPolicy {
            path: out.join(checkpoint::FILE_NAME),
            every: a.checkpoint_every,
        }),
        resume: resume.as_ref(),
    };
    let summary = run_with(&mut sim, &options, &mut recorders, |t, end| {
        bar.set_position((1000.0 * t / end) as u64);
        bar.set_message(format!("{t:.3}"));
    });
    bar.finish_and_clear();
    let json = serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?;
    std::fs::write(out.join("summary.json"), json + "\n")
        .map_err(|e| format!("cannot write summary.json: {e}"))?;
    eprintln!(
        "slosh: {} after {} steps, t = {:.4} s, {:.1} s wall ({:.3} µs per particle-step)\nslosh: wrote {}/probes.csv, diagnostics.csv, summary.json and checkpoint.slosh",
        summary.status,
        summary.steps,
        summary.t_end,
        summary.wall_seconds,
        summary.us_per_particle_step,
        out.display(),
    );
    Ok(summary)
}

/// The simulation, checkpoint header and output folder of `--resume DIR`. With a scene
/// argument the scene (and its overrides) must be the checkpoint's; without one, the
/// checkpoint's own scene is used and the flags that would change it are refused.
fn resume_point(
    dir: &Path,
    a: &RunArgs,
) -> Result<(Simulation, slosh::checkpoint::CheckpointMeta), String> {
    if let Some(out) = &a.out {
        if out != dir {
            return Err(format!(
                "--out {} with --resume {}: a resumed run continues in its own folder",
                out.display(),
                dir.display()
            ));
        }
    }
    if a.rerun.rrd.as_ref().is_some_and(|p| p.exists()) {
        return Err(format!(
            "--rrd {}: the file exists, and a recording cannot be continued; record the resumed \
             part to a new file",
            a.rerun
                .rrd
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_default()
        ));
    }
    let ck = Checkpoint::read(&dir.join(checkpoint::FILE_NAME)).map_err(|e| {
        format!(
            "--resume {}: {e} (checkpoints are written by `slosh run`)",
            dir.display()
        )
    })?;
    let scene = match &a.scene {
        Some(arg) => {
            let mut scene = load_scene(arg)?;
            apply_overrides(&mut scene, a)?;
            Some(scene)
        }
        None => {
            let fixed = [
                ("--l0", a.l0.is_some()),
                ("--variant", a.variant.is_some()),
                ("--threads", a.threads.is_some()),
                ("--solver", a.solver.is_some()),
                ("--dt-max", a.dt_max.is_some()),
            ];
            if let Some((flag, _)) = fixed.iter().find(|(_, given)| *given) {
                return Err(format!(
                    "{flag} with --resume: the checkpoint fixes the scene, and {flag} would \
                     change it"
                ));
            }
            None
        }
    };
    let sim = ck
        .restore(scene)
        .map_err(|e| format!("--resume {}: {e}", dir.display()))?;
    match a.until {
        Some(u) if u <= ck.meta.t => {
            return Err(format!(
                "--until {u}: the checkpoint in {} is already at t = {} s",
                dir.display(),
                ck.meta.t
            ))
        }
        None if ck.meta.t >= ck.meta.end - 1e-12 => {
            return Err(format!(
                "the run in {} has reached its end, t = {} s: give --until to continue it",
                dir.display(),
                ck.meta.t
            ))
        }
        _ => {}
    }
    Ok((sim, ck.meta))
}

/// `--preconditioner` names, in the order given.
fn parse_preconditioners(names: &[String]) -> Result<Vec<bench::PpeChoice>, String> {
    names.iter().map(|n| bench::PpeChoice::parse(n)).collect()
}

fn bench(
    until: Option<f64>,
    cholesky: bool,
    l0s: Vec<f64>,
    preconditioners: &[bench::PpeChoice],
) -> Result<(), String> {
    let base = Scene::bundled("dambreak_2d").map_err(|e| e.to_string())?;
    println!(
        "dam break (cases/dambreak_2d.toml) to t = {} s",
        until.unwrap_or(base.time.end)
    );
    bench::print_header();
    let mut methods: Vec<(PpeMethod, bench::PpeChoice)> = preconditioners
        .iter()
        .map(|&p| (PpeMethod::Cg, p))
        .collect();
    if cholesky {
        methods.push((PpeMethod::Cholesky, bench::PpeChoice::AMG));
    }
    for &l0 in &l0s {
        for &(method, preconditioner) in &methods {
            for threads in [1, 2] {
                let case = BenchCase {
                    l0,
                    threads,
                    variant: Variant::HlHv,
                    method,
                    preconditioner,
                };
                let s = bench::run_case(&base, &case, until)?;
                bench::print_row(&case, &s);
            }
        }
    }
    Ok(())
}

fn bench_scaling(opts: BenchScaling, out: &Path) -> Result<(), String> {
    if opts.steps == 0 {
        return Err("--steps must be at least 1".into());
    }
    if let Some(bad) = opts.l0s.iter().find(|l| !(l.is_finite() && **l > 0.0)) {
        return Err(format!(
            "--l0 {bad}: a spacing must be a positive number of metres"
        ));
    }
    if opts.threads.is_empty() || opts.threads.contains(&0) {
        return Err("--threads: give thread counts of at least 1, e.g. 1,2".into());
    }
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let base = Scene::bundled("dambreak_2d").map_err(|e| e.to_string())?;
    bench::check_scaling(&base, &opts)?;
    let (load1, _, _) = load_average();
    println!(
        "dam break scaling: at least {} untimed + {} timed steps per case (whole runs of about eleven), load average {load1:.2} at the start",
        opts.warmup_steps, opts.steps
    );
    bench::print_scaling_header();
    let mut rows = Vec::new();
    for &l0 in &opts.l0s {
        for (&pre, &threads) in opts
            .preconditioners
            .iter()
            .flat_map(|p| opts.threads.iter().map(move |t| (p, t)))
        {
            let row = bench::scaling_case(&base, l0, threads, pre, opts.warmup_steps, opts.steps)?;
            bench::print_scaling_row(&row);
            rows.push(row);
            // Written after every case: a long ladder stopped early keeps what it measured.
            let csv = out.join("scaling.csv");
            std::fs::write(&csv, bench::scaling_csv(&rows))
                .map_err(|e| format!("{}: {e}", csv.display()))?;
        }
    }
    let (load1, _, _) = load_average();
    println!(
        "wrote {}; load average {load1:.2} at the end",
        out.join("scaling.csv").display()
    );
    report_scaling(&rows, out)
}

/// The fitted exponents and the PNG of a ladder's rows.
fn report_scaling(rows: &[bench::ScalingRow], out: &Path) -> Result<(), String> {
    for (solver, threads, cost, iters, n) in bench::scaling_exponents(rows, 10_000) {
        println!(
            "N >= 1e4, {solver}, {threads} thread(s), {n} cases: cost per particle-step ~ N^{cost:.3}, PPE iterations ~ N^{iters:.3}"
        );
    }
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let png = out.join("scaling.png");
    bench::plot_scaling(rows, &png)?;
    println!("wrote {}", png.display());
    Ok(())
}

/// The 1, 5 and 15 minute load averages (zeros where /proc/loadavg cannot be read).
fn load_average() -> (f64, f64, f64) {
    let text = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let mut v = text.split_whitespace().map(|w| w.parse().unwrap_or(0.0));
    (
        v.next().unwrap_or(0.0),
        v.next().unwrap_or(0.0),
        v.next().unwrap_or(0.0),
    )
}

/// The exit status of a run: ok, finished over unhealthy output, or stopped.
fn judge(s: Summary) -> Result<(), String> {
    if s.status == "ok" {
        Ok(())
    } else if let Some(why) = s.status.strip_prefix(slosh::runner::UNHEALTHY) {
        Err(format!(
            "the run finished, but its output failed the health check: {why}"
        ))
    } else {
        Err(format!("run stopped: {}", s.status))
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        None => run_scene(RunArgs {
            scene: Some("default".into()),
            out: None,
            resume: None,
            checkpoint_every: 300.0,
            variant: None,
            l0: None,
            until: None,
            threads: None,
            solver: None,
            dt_max: None,
            quiet: false,
            rerun: Default::default(),
        })
        .and_then(judge),
        Some(Command::Run(a)) => run_scene(a).and_then(judge),
        Some(Command::Bench {
            until,
            cholesky,
            l0,
            scaling: false,
            preconditioner,
            from_csv: None,
            ..
        }) => parse_preconditioners(&preconditioner).and_then(|pre| {
            bench(
                until,
                cholesky,
                l0.unwrap_or_else(|| vec![0.01, 0.005]),
                &pre,
            )
        }),
        Some(Command::Bench {
            scaling: false,
            from_csv: Some(_),
            ..
        }) => Err("--from-csv reads a scaling ladder: give --scaling with it".into()),
        Some(Command::Bench {
            scaling: true,
            out,
            from_csv: Some(csv),
            ..
        }) => {
            // The other run options are not used (the help says so).
            std::fs::read_to_string(&csv)
                .map_err(|e| format!("--from-csv {}: {e}", csv.display()))
                .and_then(|text| bench::parse_scaling_csv(&text))
                .and_then(|rows| report_scaling(&rows, &out))
        }
        Some(Command::Bench {
            until,
            cholesky,
            l0,
            scaling: true,
            steps,
            warmup,
            threads,
            out,
            preconditioner,
            from_csv: None,
        }) => {
            if until.is_some() || cholesky {
                Err("--scaling runs a fixed number of steps with CG: give --steps, not --until or --cholesky".into())
            } else {
                parse_preconditioners(&preconditioner).and_then(|preconditioners| {
                    bench_scaling(
                        BenchScaling {
                            l0s: l0.unwrap_or_else(|| bench::SCALING_L0S.to_vec()),
                            threads,
                            preconditioners,
                            warmup_steps: warmup,
                            steps,
                        },
                        &out,
                    )
                })
            }
        }
        Some(Command::Fmu(cmd)) => fmu::run_cli(cmd),
        Some(Command::Replay { file }) => rerun_args::replay(&file),
        Some(Command::Stress(a)) => slosh_lab::stress::run_cli(a.into()),
        Some(Command::Study(a)) => slosh_lab::study::run_cli(a.into()),
        Some(Command::Scenes) => {
            for (name, text) in BUNDLED {
                let desc = Scene::from_toml_str(text)
                    .map(|s| s.description)
                    .unwrap_or_default();
                println!("{name:<28} {desc}");
            }
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("slosh: error: {e}");
            ExitCode::FAILURE
        }
    }
}
