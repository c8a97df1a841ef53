//! FMU state as self-contained, versioned bytes. fmi2GetFMUstate stores these bytes in a
//! handle, fmi2SerializeFMUstate copies them out: rollback and restore in a new process go
//! through the same checked path. Layout (little endian):
//! magic `SLOSHFMU`, format version u32, guid length u32, guid, payload length u64, payload =
//! mode u8, terminated u8, t_start f64, last successful time f64, 9 inputs f64,
//! simulation state length u64, simulation state ([`slosh::Simulation::save_state`], which
//! carries its own magic, version and scene fingerprint).

use super::instance::{error, FmiResult, Instance};
use super::machine::Mode;
use super::types::Fmi2Status;
use slosh::sim::state::ByteReader;

const MAGIC: &[u8; 8] = b"SLOSHFMU";
const VERSION: u32 = 1;

/// What fmi2GetFMUstate allocates.
pub struct FmuState {
    pub bytes: Vec<u8>,
}

fn mode_code(m: Mode) -> u8 {
    match m {
        Mode::StepComplete => 0,
        Mode::StepFailed => 1,
        Mode::Terminated => 2,
        _ => 255,
    }
}

impl Instance {
    pub fn save_fmu_state(&self) -> FmiResult<Vec<u8>> {
        let session = match &self.session {
            Some(s) => s,
            None => return error("no simulation to save (not initialized)"),
        };
        let sim_state = session.save_state();
        let mut p = Vec::with_capacity(sim_state.len() + 128);
        p.push(mode_code(self.mode));
        p.push(self.terminated as u8);
        p.extend_from_slice(&self.t_start.to_le_bytes());
        p.extend_from_slice(&self.last_successful_time.to_le_bytes());
        for v in self.inputs {
            p.extend_from_slice(&v.to_le_bytes());
        }
        p.extend_from_slice(&(sim_state.len() as u64).to_le_bytes());
        p.extend_from_slice(&sim_state);
        let g = self.guid.as_bytes();
        let mut out = Vec::with_capacity(p.len() + 32 + g.len());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        out.extend_from_slice(&(g.len() as u32).to_le_bytes());
        out.extend_from_slice(g);
        out.extend_from_slice(&(p.len() as u64).to_le_bytes());
        out.extend(p);
        Ok(out)
    }

    /// Restores bytes of [`Instance::save_fmu_state`]; everything is checked before anything
    /// changes, so rejected bytes leave the instance as it was.
    pub fn restore_fmu_state(&mut self, b: &[u8]) -> FmiResult<()> {
        let p = parse(b, &self.guid)?;
        let session = match self.session.as_mut() {
            Some(s) => s,
            None => return error("no simulation to restore into (not initialized)"),
        };
        session
            .restore_state(p.sim_bytes)
            .map_err(|e| (Fmi2Status::Error, e.to_string()))?;
        self.mode = p.mode;
        self.terminated = p.terminated;
        self.t_start = p.t_start;
        self.last_successful_time = p.last_ok;
        self.inputs = p.inputs;
        Ok(())
    }
}

/// The FMU-level fields of saved bytes, checked; the simulation state is checked by the
/// simulation when it is restored (its own magic, version and scene fingerprint).
pub struct Parsed<'a> {
    mode: Mode,
    terminated: bool,
    t_start: f64,
    last_ok: f64,
    inputs: [f64; 9],
    sim_bytes: &'a [u8],
}

/// Checks magic, version, guid, sizes, mode and finiteness of FMU state bytes.
pub fn parse<'a>(b: &'a [u8], our_guid: &str) -> FmiResult<Parsed<'a>> {
    let mut r = ByteReader::new(b);
    let truncated = || (Fmi2Status::Error, "FMU state is truncated".to_string());
    if r.take(8).ok_or_else(truncated)? != MAGIC {
        return error("not a slosh FMU state (bad magic)");
    }
    let version = r.u32().ok_or_else(truncated)?;
    if version != VERSION {
        return error(format!(
            "FMU state format version {version}, this FMU reads {VERSION}"
        ));
    }
    let glen = r.u32().ok_or_else(truncated)? as usize;
    let guid = r.take(glen).ok_or_else(truncated)?;
    if guid != our_guid.as_bytes() {
        return error(format!(
            "FMU state belongs to the FMU with guid {}, this one is {our_guid}",
            String::from_utf8_lossy(guid),
        ));
    }
    let plen = r.u64().ok_or_else(truncated)? as usize;
    let header = r.position();
    let mode = r.u8().ok_or_else(truncated)?;
    let terminated = r.u8().ok_or_else(truncated)? != 0;
    let t_start = r.f64().ok_or_else(truncated)?;
    let last_ok = r.f64().ok_or_else(truncated)?;
    let mut inputs = [0.0; 9];
    for v in inputs.iter_mut() {
        *v = r.f64().ok_or_else(truncated)?;
    }
    let slen = r.u64().ok_or_else(truncated)? as usize;
    let sim_bytes = r.take(slen).ok_or_else(truncated)?;
    if header.checked_add(plen) != Some(b.len()) || r.remaining() != 0 {
        return error(format!(
            "FMU state is {} bytes, its header says {}",
            b.len(),
            header.saturating_add(plen)
        ));
    }
    let mode = match mode {
        0 => Mode::StepComplete,
        1 => Mode::StepFailed,
        2 => Mode::Terminated,
        m => return error(format!("FMU state holds an unknown mode {m}")),
    };
    if !(t_start.is_finite() && last_ok.is_finite() && inputs.iter().all(|v| v.is_finite())) {
        return error("FMU state holds non-finite values");
    }
    Ok(Parsed {
        mode,
        terminated,
        t_start,
        last_ok,
        inputs,
        sim_bytes,
    })
}
