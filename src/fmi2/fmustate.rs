//! FMU state as self-contained, versioned bytes. fmi2GetFMUstate stores these bytes in a
//! handle, fmi2SerializeFMUstate copies them out: rollback and restore in a new process go
//! through the same checked path. Layout (little endian):
//! magic `SLOSHFMU`, format version u32, guid length u32, guid, payload length u64, payload =
//! mode u8, terminated u8, t_start f64, last successful time f64, 9 inputs f64,
//! simulation state length u64, simulation state ([`crate::Simulation::save_state`], which
//! carries its own magic, version and scene fingerprint).

use super::instance::{error, FmiResult, Instance};
use super::machine::Mode;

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
        let sim = match &self.sim {
            Some(s) => s,
            None => return error("no simulation to save (not initialized)"),
        };
        let sim_state = sim.save_state();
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
        let mut at = 0usize;
        let mut take = |n: usize| -> FmiResult<&[u8]> {
            let end = at.checked_add(n).filter(|&e| e <= b.len()).ok_or((
                super::types::Fmi2Status::Error,
                "FMU state is truncated".to_string(),
            ))?;
            let s = &b[at..end];
            at = end;
            Ok(s)
        };
        if take(8)? != MAGIC {
            return error("not a slosh FMU state (bad magic)");
        }
        let version = u32::from_le_bytes(take(4)?.try_into().unwrap());
        if version != VERSION {
            return error(format!(
                "FMU state format version {version}, this FMU reads {VERSION}"
            ));
        }
        let glen = u32::from_le_bytes(take(4)?.try_into().unwrap()) as usize;
        let guid = take(glen)?;
        if guid != self.guid.as_bytes() {
            return error(format!(
                "FMU state belongs to the FMU with guid {}, this one is {}",
                String::from_utf8_lossy(guid),
                self.guid
            ));
        }
        let plen = u64::from_le_bytes(take(8)?.try_into().unwrap()) as usize;
        let f64_at = |s: &[u8]| f64::from_le_bytes(s.try_into().unwrap());
        let mode = take(1)?[0];
        let terminated = take(1)?[0] != 0;
        let t_start = f64_at(take(8)?);
        let last_ok = f64_at(take(8)?);
        let mut inputs = [0.0; 9];
        for v in inputs.iter_mut() {
            *v = f64_at(take(8)?);
        }
        let slen = u64::from_le_bytes(take(8)?.try_into().unwrap()) as usize;
        let sim_bytes = take(slen)?;
        let header = 8 + 4 + 4 + glen + 8;
        if b.len() != header + plen || at != b.len() {
            return error(format!(
                "FMU state is {} bytes, its header says {}",
                b.len(),
                header + plen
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
        let sim = match self.sim.as_mut() {
            Some(s) => s,
            None => return error("no simulation to restore into (not initialized)"),
        };
        sim.restore_state(sim_bytes)
            .map_err(|e| (super::types::Fmi2Status::Error, e.to_string()))?;
        self.mode = mode;
        self.terminated = terminated;
        self.t_start = t_start;
        self.last_successful_time = last_ok;
        self.inputs = inputs;
        Ok(())
    }
}
