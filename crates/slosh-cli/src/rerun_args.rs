//! `slosh run … --rrd/--connect/--cloud-interval` and `slosh replay`. The recorder itself is
//! the `slosh-rerun` crate, compiled in with the cargo feature `rerun`; without it these flags
//! give an error that names the feature.

use slosh::recorder::Recorder;
use slosh::sim::StepView;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The viewer version that reads files of this build (`pip install rerun-sdk==…`).
pub const VIEWER_VERSION: &str = "0.36.3";

#[derive(clap::Args, Debug, Clone, Default)]
pub struct RerunArgs {
    /// Record the run to this Rerun file (.rrd); needs the `rerun` feature.
    #[arg(long, value_name = "PATH")]
    pub rrd: Option<PathBuf>,
    /// Stream the run to a live Rerun viewer, e.g. rerun+http://127.0.0.1:9876/proxy.
    #[arg(long, value_name = "URL")]
    pub connect: Option<String>,
    /// Simulated time between Rerun particle clouds [s] (default 1/30 s; 0 = every step).
    /// Scalars are logged every step regardless.
    #[arg(long, value_name = "S")]
    pub cloud_interval: Option<f64>,
}

impl RerunArgs {
    /// The recorders these flags ask for (none, file, viewer or both).
    pub fn recorders(&self, sim: &StepView) -> Result<Vec<Box<dyn Recorder>>, String> {
        let mut out: Vec<Box<dyn Recorder>> = Vec::new();
        if self.rrd.is_none() && self.connect.is_none() {
            if self.cloud_interval.is_some() {
                return Err("--cloud-interval needs --rrd or --connect".into());
            }
            return Ok(out);
        }
        let opts = options(self.cloud_interval)?;
        let rrd = self.rrd.as_ref().map(|p| p.to_string_lossy().into_owned());
        if let Some(s) = &rrd {
            if !s.to_ascii_lowercase().ends_with(".rrd") {
                return Err(format!("--rrd: `{s}` must end in .rrd"));
            }
        }
        match (&rrd, &self.connect) {
            // Both: one recording with two sinks, so the file is what the viewer shows (same
            // recording id and blueprint views).
            (Some(s), Some(url)) => out.push(
                open(&[s.as_str(), url.as_str()], sim, &opts)
                    .map_err(|e| format!("--rrd/--connect: {e}"))?,
            ),
            (Some(s), None) => {
                out.push(open(&[s.as_str()], sim, &opts).map_err(|e| format!("--rrd: {e}"))?)
            }
            (None, Some(url)) => {
                out.push(open(&[url.as_str()], sim, &opts).map_err(|e| format!("--connect: {e}"))?)
            }
            (None, None) => unreachable!(),
        }
        if let Some(s) = &rrd {
            eprintln!("slosh: recording to {s} (replay: slosh replay {s})");
        }
        if let Some(url) = &self.connect {
            eprintln!("slosh: streaming to the Rerun viewer at {url}");
        }
        Ok(out)
    }
}

/// A `rerun` executable: `$RERUN` if set, else on PATH, else in ./.venv/bin.
pub fn find_viewer() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("RERUN").map(PathBuf::from) {
        return Some(p);
    }
    let exe = if cfg!(windows) { "rerun.exe" } else { "rerun" };
    let mut dirs: Vec<PathBuf> = std::env::var_os("PATH")
        .map(|p| std::env::split_paths(&p).collect())
        .unwrap_or_default();
    dirs.push(PathBuf::from(".venv").join(if cfg!(windows) { "Scripts" } else { "bin" }));
    dirs.into_iter().map(|d| d.join(exe)).find(|p| p.is_file())
}

/// `slosh replay FILE.rrd`: opens the viewer on the file, or prints how to.
pub fn replay(file: &Path) -> Result<(), String> {
    if !file.is_file() {
        return Err(format!("{}: no such file", file.display()));
    }
    let install = format!("pip install rerun-sdk=={VIEWER_VERSION}");
    let Some(viewer) = find_viewer() else {
        println!(
            "No Rerun viewer found (looked for $RERUN, `rerun` on PATH and .venv/bin/rerun).\n\
             Install the matching viewer and open the file with:\n\n    {install}\n    rerun {}",
            shell_quote(&file.to_string_lossy())
        );
        return Ok(());
    };
    if let Ok(out) = Command::new(&viewer).arg("--version").output() {
        let v = String::from_utf8_lossy(&out.stdout);
        let minor = |s: &str| s.split('.').take(2).collect::<Vec<_>>().join(".");
        if !v.contains(&minor(VIEWER_VERSION)) {
            eprintln!(
                "slosh: warning: {} reports `{}`; files of this build need viewer {VIEWER_VERSION} ({install})",
                viewer.display(),
                v.trim()
            );
        }
    }
    eprintln!("slosh: {} {}", viewer.display(), file.display());
    let status = Command::new(&viewer)
        .arg(file)
        .status()
        .map_err(|e| format!("cannot start {}: {e}", viewer.display()))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("{} exited with {status}", viewer.display()))
    }
}

fn shell_quote(s: &str) -> String {
    if s.chars()
        .all(|c| c.is_ascii_alphanumeric() || "/._-+:=".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

#[cfg(feature = "rerun")]
type Options = slosh_rerun::RerunOptions;
#[cfg(not(feature = "rerun"))]
type Options = ();

/// The error of a build without Rerun support.
#[cfg(not(feature = "rerun"))]
const FEATURE_HINT: &str = "this build of slosh has no Rerun support: rebuild with `--features rerun` (cargo feature `rerun` of slosh-cli)";

#[cfg(feature = "rerun")]
fn options(cloud_interval: Option<f64>) -> Result<Options, String> {
    let opts = slosh_rerun::RerunOptions {
        cloud_interval: cloud_interval.unwrap_or(slosh_rerun::DEFAULT_CLOUD_INTERVAL),
        ..Default::default()
    };
    opts.check().map_err(|e| format!("--cloud-interval: {e}"))?;
    Ok(opts)
}
#[cfg(not(feature = "rerun"))]
fn options(_cloud_interval: Option<f64>) -> Result<Options, String> {
    Err(FEATURE_HINT.into())
}

#[cfg(feature = "rerun")]
fn open(targets: &[&str], sim: &StepView, opts: &Options) -> Result<Box<dyn Recorder>, String> {
    Ok(slosh_rerun::open_recorder_on(targets, sim, opts)?)
}
#[cfg(not(feature = "rerun"))]
fn open(_targets: &[&str], _sim: &StepView, _opts: &Options) -> Result<Box<dyn Recorder>, String> {
    Err(FEATURE_HINT.into())
}
