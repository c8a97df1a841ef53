//! Recorders observe a run: after every solver step, at every output time, and at the end.
//! They see a [`StepView`] of the state, never the solver itself. The CSV writer is one; the
//! Rerun recorder (crate `slosh-rerun`) is another.

use crate::diagnostics::Diagnostics;
use crate::sim::StepView;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

/// Result of a recorder call; the error is a message saying what failed.
pub type RecResult = Result<(), String>;

/// An observer of a run. All methods default to doing nothing.
pub trait Recorder {
    /// Once, before the first step (the initial state).
    fn on_start(&mut self, _view: &StepView) -> RecResult {
        Ok(())
    }
    /// After every solver step.
    fn on_step(&mut self, _view: &StepView) -> RecResult {
        Ok(())
    }
    /// At every output time (and at the start).
    fn on_output(&mut self, _view: &StepView) -> RecResult {
        Ok(())
    }
    /// Once, when the run ends (normally or not).
    fn on_finish(&mut self, _view: &StepView) -> RecResult {
        Ok(())
    }
}

/// Records nothing.
pub struct NoRecorder;
impl Recorder for NoRecorder {}

/// Fans out to several recorders in order.
#[derive(Default)]
pub struct Recorders(pub Vec<Box<dyn Recorder>>);

impl Recorder for Recorders {
    fn on_start(&mut self, sim: &StepView) -> RecResult {
        self.0.iter_mut().try_for_each(|r| r.on_start(sim))
    }
    fn on_step(&mut self, sim: &StepView) -> RecResult {
        self.0.iter_mut().try_for_each(|r| r.on_step(sim))
    }
    fn on_output(&mut self, sim: &StepView) -> RecResult {
        self.0.iter_mut().try_for_each(|r| r.on_output(sim))
    }
    fn on_finish(&mut self, sim: &StepView) -> RecResult {
        self.0.iter_mut().try_for_each(|r| r.on_finish(sim))
    }
}

/// Header of probes.csv for a simulation: `t, p_<probe>..., fx, fy, mz`.
pub fn csv_header(sim: &StepView) -> Vec<String> {
    let mut h = vec!["t".to_string()];
    h.extend(sim.probe_names().iter().map(|n| format!("p_{n}")));
    h.extend(["fx", "fy", "mz"].map(String::from));
    h
}

/// A CSV file written row by row and flushed after each, so that a run that stops early keeps
/// every row written so far; one that continues an earlier run's file writes no header.
struct CsvFile {
    out: BufWriter<File>,
    appending: bool,
}

impl CsvFile {
    fn create(path: &Path) -> Result<CsvFile, String> {
        let f = File::create(path).map_err(|e| format!("cannot create {}: {e}", path.display()))?;
        Ok(CsvFile {
            out: BufWriter::new(f),
            appending: false,
        })
    }
    fn header(&mut self, header: &str) -> RecResult {
        if self.appending {
            return Ok(());
        }
        writeln!(self.out, "{header}").map_err(|e| e.to_string())
    }
    fn row(&mut self, row: &str) -> RecResult {
        writeln!(self.out, "{row}").map_err(|e| e.to_string())?;
        self.flush()
    }
    fn flush(&mut self) -> RecResult {
        self.out.flush().map_err(|e| e.to_string())
    }
}

/// Writes `probes.csv`: one row per output time, flushed as it goes.
pub struct CsvRecorder(CsvFile);

impl CsvRecorder {
    /// Creates (or truncates) the CSV file at `path`.
    pub fn create(path: &Path) -> Result<CsvRecorder, String> {
        CsvFile::create(path).map(CsvRecorder)
    }
}

/// The CSV files of a run resumed from a checkpoint at the view's time: `probes.csv` and
/// `diagnostics.csv` in `dir`, both checked before either is touched ([`check_continuation`]),
/// then cut back to the checkpoint and opened for appending.
pub fn resume_csv(
    dir: &Path,
    view: &StepView,
) -> Result<(CsvRecorder, DiagnosticsCsvRecorder), String> {
    let t = view.time();
    let probes = check_continuation(&dir.join("probes.csv"), &csv_header(view).join(","), t)?;
    let diagnostics = check_continuation(&dir.join("diagnostics.csv"), Diagnostics::CSV_HEADER, t)?;
    let append = |c: Continuation| {
        c.open().map(|out| CsvFile {
            out,
            appending: true,
        })
    };
    Ok((
        CsvRecorder(append(probes)?),
        DiagnosticsCsvRecorder(append(diagnostics)?),
    ))
}

/// A CSV file of an earlier part of a run, checked and cut back to a checkpoint's time.
pub struct Continuation {
    path: std::path::PathBuf,
    /// Bytes of the file up to and including the checkpoint's row.
    kept: u64,
}

impl Continuation {
    /// Cuts the file after the checkpoint's row and opens it for appending. The rows kept
    /// are a prefix of the file, so cutting is one truncation: a stop meanwhile cannot lose
    /// them.
    pub fn open(self) -> Result<BufWriter<File>, String> {
        let name = self.path.display();
        let f = std::fs::OpenOptions::new()
            .append(true)
            .open(&self.path)
            .map_err(|e| format!("cannot open {name}: {e}"))?;
        f.set_len(self.kept)
            .map_err(|e| format!("cannot cut {name} back to the checkpoint: {e}"))?;
        Ok(BufWriter::new(f))
    }
}

/// Checks a CSV file written by the earlier part of a run. Its header must be `header`; rows
/// after time `t` (written after the checkpoint was taken) are to be dropped, since the
/// resumed run writes them again, bit for bit; the last row kept must be the one at `t`, or
/// the file is not the output of that run. Nothing is written here.
pub fn check_continuation(path: &Path, header: &str, t: f64) -> Result<Continuation, String> {
    let name = path.display();
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {name}: {e}"))?;
    let mut lines = text.lines();
    let found = lines.next().unwrap_or("");
    if found != header {
        return Err(format!(
            "{name} has the header `{found}`, this run writes `{header}`: not the output of \
             the run the checkpoint belongs to"
        ));
    }
    // Rows up to and including the one at `t`; the scan stops there, so a torn row after
    // it (a stop while writing) is never kept.
    let mut kept = found.len() + 1;
    let mut last = f64::NEG_INFINITY;
    let mut reached = false;
    for (i, line) in lines.enumerate() {
        let time: f64 = line
            .split(',')
            .next()
            .and_then(|v| v.trim().parse().ok())
            .ok_or_else(|| format!("{name}, row {}: no time in `{line}`", i + 2))?;
        // Rows carry the time to 9 decimals.
        if time > t + 1e-9 {
            break;
        }
        last = time;
        kept += line.len() + 1;
        if (time - t).abs() <= 1e-9 {
            reached = true;
            break;
        }
    }
    if !reached {
        return Err(format!(
            "{name} ends at t = {last} s, the checkpoint is at t = {t} s: the rows between are \
             missing"
        ));
    }
    if text.as_bytes().get(kept - 1) != Some(&b'\n') {
        return Err(format!(
            "{name}: the row at t = {t} s is not a whole line (the file was cut while it was written)"
        ));
    }
    Ok(Continuation {
        path: path.to_path_buf(),
        kept: kept as u64,
    })
}

impl Recorder for CsvRecorder {
    fn on_start(&mut self, sim: &StepView) -> RecResult {
        self.0.header(&csv_header(sim).join(","))
    }
    fn on_output(&mut self, sim: &StepView) -> RecResult {
        let o = sim.reported_outputs();
        let mut row = format!("{:.9}", sim.time());
        for p in &o.probes {
            row += &format!(",{p:.6}");
        }
        row += &format!(",{:.6},{:.6},{:.6}", o.force[0], o.force[1], o.moment);
        self.0.row(&row)
    }
    fn on_finish(&mut self, _view: &StepView) -> RecResult {
        self.0.flush()
    }
}

/// Keeps the output-time series in memory (for tests, studies and hosts): what an output row
/// reports (`StepView::reported_outputs`), or every step's outputs.
#[derive(Default, Debug, Clone)]
pub struct SeriesRecorder {
    /// Times of the records [s].
    pub t: Vec<f64>,
    /// Probe pressures of each record, in scene order [Pa].
    pub probes: Vec<Vec<f64>>,
    /// Force (fx, fy) of the fluid on the tank, inertial axes [N/m; N with `tank.breadth`].
    pub force: Vec<[f64; 2]>,
    /// Moment mz of the fluid on the tank [N·m/m; N·m with `tank.breadth`].
    pub moment: Vec<f64>,
    /// Record after every solver step instead of at output times.
    pub every_step: bool,
}

impl SeriesRecorder {
    /// A recorder that records after every solver step.
    pub fn every_step() -> Self {
        SeriesRecorder {
            every_step: true,
            ..Default::default()
        }
    }
    fn push(&mut self, sim: &StepView, o: &crate::probes::Outputs) {
        self.t.push(sim.time());
        self.probes.push(o.probes.clone());
        self.force.push(o.force);
        self.moment.push(o.moment);
    }
    /// The series of probe k.
    pub fn probe(&self, k: usize) -> Vec<f64> {
        self.probes.iter().map(|p| p[k]).collect()
    }
}

impl Recorder for SeriesRecorder {
    fn on_step(&mut self, sim: &StepView) -> RecResult {
        if self.every_step {
            self.push(sim, sim.outputs());
        }
        Ok(())
    }
    fn on_output(&mut self, sim: &StepView) -> RecResult {
        if !self.every_step {
            self.push(sim, sim.reported_outputs());
        }
        Ok(())
    }
}

/// Writes `diagnostics.csv` (src/diagnostics.rs): one row per output time, flushed as it goes.
pub struct DiagnosticsCsvRecorder(CsvFile);

impl DiagnosticsCsvRecorder {
    /// Creates (truncates) the file.
    pub fn create(path: &Path) -> Result<DiagnosticsCsvRecorder, String> {
        CsvFile::create(path).map(DiagnosticsCsvRecorder)
    }
}

impl Recorder for DiagnosticsCsvRecorder {
    fn on_start(&mut self, _view: &StepView) -> RecResult {
        self.0.header(Diagnostics::CSV_HEADER)
    }
    fn on_output(&mut self, view: &StepView) -> RecResult {
        self.0.row(&view.diagnostics().csv_row())
    }
    fn on_finish(&mut self, _view: &StepView) -> RecResult {
        self.0.flush()
    }
}
