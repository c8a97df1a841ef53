//! The clap front ends of `slosh stress` and `slosh study` (the lab crate takes plain options).

#[derive(clap::Args, Debug)]
pub struct StressArgsCli {
    /// The coarse, short versions the tests run.
    #[arg(long)]
    pub quick: bool,
    /// Parallel runs (default: all cores); each run is single-threaded.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Only these cases (comma-separated names).
    #[arg(long)]
    pub only: Option<String>,
    /// Markdown report to write.
    #[arg(long, default_value = "docs/STRESS.md")]
    pub out: std::path::PathBuf,
}

impl From<StressArgsCli> for slosh_lab::stress::StressArgs {
    fn from(a: StressArgsCli) -> Self {
        slosh_lab::stress::StressArgs {
            quick: a.quick,
            jobs: a.jobs,
            only: a.only,
            out: a.out,
        }
    }
}

#[derive(clap::Args, Debug)]
pub struct StudyArgsCli {
    /// A small sweep (two coarsest l0, both variants, one tolerance and one Courant
    /// variation): a few minutes in release.
    #[arg(long)]
    pub quick: bool,
    /// Three tiny runs (for smoke tests, e.g. of the Dask path).
    #[arg(long, conflicts_with = "quick")]
    pub smoke: bool,
    /// Only these reference scenes (case1, hydrostatic, linear, dambreak, forced-sway).
    #[arg(long, value_delimiter = ',')]
    pub scenes: Vec<String>,
    /// Output directory of study.csv, study.md, study.json and the PNG plots.
    #[arg(long, default_value = "slosh-out/study")]
    pub out: std::path::PathBuf,
    /// Local parallel runs (default: all cores); each run is single-threaded.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Run the sweep on a Dask cluster (dask.distributed scheduler address, e.g.
    /// tcp://127.0.0.1:8786) through tools/dask_study.py, which calls this binary per run.
    #[arg(long)]
    pub dask: Option<String>,
    /// Python interpreter for --dask (default: $SLOSH_PYTHON, ./.venv/bin/python, python3).
    #[arg(long)]
    pub python: Option<String>,
    /// Print the sweep's run specs as JSON and exit.
    #[arg(long)]
    pub list: bool,
    /// Run one spec (JSON, as printed by --list) and print its result as JSON (Dask workers).
    #[arg(long)]
    pub run_one: Option<String>,
    /// Write the reports from a results file (JSON array of results) instead of running.
    #[arg(long)]
    pub from_results: Option<std::path::PathBuf>,
    /// Also write the case 1 and case 2 probe time series of both variants (PNG, CSV).
    #[arg(long)]
    pub figures: bool,
    /// Only the figures, no sweep.
    #[arg(long)]
    pub figures_only: bool,
    /// l0 of the case 2 figure run [m] (the paper's 3 mm by default).
    #[arg(long, default_value_t = 0.003)]
    pub case2_l0: f64,
    /// End time of the case 2 figure run [s].
    #[arg(long, default_value_t = 10.0)]
    pub case2_end: f64,
}

impl From<StudyArgsCli> for slosh_lab::study::StudyArgs {
    fn from(a: StudyArgsCli) -> Self {
        slosh_lab::study::StudyArgs {
            quick: a.quick,
            smoke: a.smoke,
            scenes: a.scenes,
            out: a.out,
            jobs: a.jobs,
            dask: a.dask,
            python: a.python,
            list: a.list,
            run_one: a.run_one,
            from_results: a.from_results,
            figures: a.figures,
            figures_only: a.figures_only,
            case2_l0: a.case2_l0,
            case2_end: a.case2_end,
        }
    }
}
