//! FMU state as self-contained, versioned bytes. fmi2GetFMUstate stores these bytes in a
//! handle, fmi2SerializeFMUstate copies them out: rollback and restore in a new process go
//! through the same checked path. Layout (little endian):
//! magic `SLOSHFMU`, format version u32, guid length u32, guid, payload length u64, payload,
//! checksum u64 (64-bit FNV-1a of every byte before it). Payload = mode u8, terminated u8,
//! t_start f64, last successful time f64, 9 inputs f64, the parameters the simulation was
//! built with (l0 f64, tank.breadth f64, solver.threads i32, solver.dtMax f64, then scene,
//! variant and frame as u32 length + UTF-8), simulation state length u64, simulation state
//! ([`slosh::Simulation::save_state`], which carries its own magic, version and scene
//! fingerprint). The Rerun parameters are not part of the state: they say where a run is
//! recorded, not what is simulated.

use super::instance::{error, FmiResult, Instance, Params};
use slosh::sim::state::{fnv1a, ByteReader, FNV_BASIS};
use slosh_fmi2::Fmi2Status;
use slosh_fmi2::Mode;

const MAGIC: &[u8; 8] = b"SLOSHFMU";
/// 2: parameters in the payload, modes before initialization, the checksum; 3: the
/// parameter solver.dtMax.
const VERSION: u32 = 3;

/// What fmi2GetFMUstate allocates.
pub struct FmuState {
    pub bytes: Vec<u8>,
}

fn mode_code(m: Mode) -> u8 {
    match m {
        Mode::StepComplete => 0,
        Mode::StepFailed => 1,
        Mode::Terminated => 2,
        Mode::Instantiated => 3,
        Mode::InitializationMode => 4,
        Mode::Fatal => 255,
    }
}

fn push_str(p: &mut Vec<u8>, s: &str) {
    p.extend_from_slice(&(s.len() as u32).to_le_bytes());
    p.extend_from_slice(s.as_bytes());
}

/// Bytes from a state as text safe for any logger: letters, digits, `{`, `}` and `-` as
/// they are, every other byte as `\xNN` (FMI Library hosts expand `#…#` in messages,
/// control characters garble logs); at most 64 bytes.
pub fn printable(b: &[u8]) -> String {
    let mut o: String = b
        .iter()
        .take(64)
        .map(|&c| {
            if c.is_ascii_alphanumeric() || matches!(c, b'{' | b'}' | b'-') {
                (c as char).to_string()
            } else {
                format!("\\x{c:02x}")
            }
        })
        .collect();
    if b.len() > 64 {
        o.push_str("...");
    }
    o
}

impl Instance {
    pub fn save_fmu_state(&mut self) -> FmiResult<Vec<u8>> {
        let sim_state = self.current_session()?.save_state();
        let mut p = Vec::with_capacity(sim_state.len() + 256);
        p.push(mode_code(self.host.mode));
        p.push(self.terminated as u8);
        p.extend_from_slice(&self.t_start.to_le_bytes());
        p.extend_from_slice(&self.last_successful_time.to_le_bytes());
        for v in self.inputs {
            p.extend_from_slice(&v.to_le_bytes());
        }
        let q = &self.params;
        p.extend_from_slice(&q.l0.to_le_bytes());
        p.extend_from_slice(&q.breadth.to_le_bytes());
        p.extend_from_slice(&q.threads.to_le_bytes());
        p.extend_from_slice(&q.dt_max.to_le_bytes());
        push_str(&mut p, &q.scene);
        push_str(&mut p, &q.variant);
        push_str(&mut p, &q.frame);
        p.extend_from_slice(&(sim_state.len() as u64).to_le_bytes());
        p.extend_from_slice(&sim_state);
        let g = self.guid.as_bytes();
        let mut out = Vec::with_capacity(p.len() + 40 + g.len());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        out.extend_from_slice(&(g.len() as u32).to_le_bytes());
        out.extend_from_slice(g);
        out.extend_from_slice(&(p.len() as u64).to_le_bytes());
        out.extend(p);
        let sum = fnv1a(FNV_BASIS, &out);
        out.extend_from_slice(&sum.to_le_bytes());
        Ok(out)
    }

    /// Restores bytes of [`Instance::save_fmu_state`]; everything is checked before anything
    /// changes, so rejected bytes leave the instance as it was.
    ///
    /// Before initialization ended (Instantiated, Initialization Mode) the instance takes
    /// the state's parameters, builds its simulation from them and restores the state into
    /// it; it stays in its mode, and ending initialization (fmi2ExitInitializationMode, or
    /// the first fmi2DoStep of a host that skips initialization) keeps the restored
    /// simulation and enters the state's mode. Afterwards the parameters are fixed: the
    /// simulation refuses a state of other parameters (its scene fingerprint), and the
    /// instance takes the state's mode.
    pub fn restore_fmu_state(&mut self, b: &[u8]) -> FmiResult<()> {
        let p = parse(b, &self.guid)?;
        let after_init = match p.mode {
            Mode::StepFailed => Mode::StepFailed,
            Mode::Terminated => Mode::Terminated,
            _ => Mode::StepComplete,
        };
        if matches!(
            self.host.mode,
            Mode::Instantiated | Mode::InitializationMode
        ) {
            let params = Params {
                scene: p.scene.to_string(),
                l0: p.l0,
                breadth: p.breadth,
                variant: p.variant.to_string(),
                frame: p.frame.to_string(),
                threads: p.threads,
                dt_max: p.dt_max,
                ..self.params.clone()
            };
            let (mut session, index) = self
                .build_session(&params)
                .map_err(|(s, e)| (s, format!("the parameters of the FMU state: {e}")))?;
            // Of the initial fill, before the state replaces it.
            let rigid = session.sim().fluid_mass_properties();
            session
                .restore_state(p.sim_bytes)
                .map_err(|e| (Fmi2Status::Error, e.to_string()))?;
            self.params = params;
            self.rigid = rigid;
            self.session = Some(session);
            self.probe_index = index;
            self.dirty = false;
            self.applied_inputs = None;
            self.restored = Some(after_init);
        } else {
            let session = match self.session.as_mut() {
                Some(s) => s,
                None => return error("no simulation to restore into (not initialized)"),
            };
            session
                .restore_state(p.sim_bytes)
                .map_err(|e| (Fmi2Status::Error, e.to_string()))?;
            self.host.mode = after_init;
        }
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
    l0: f64,
    breadth: f64,
    threads: i32,
    dt_max: f64,
    scene: &'a str,
    variant: &'a str,
    frame: &'a str,
    sim_bytes: &'a [u8],
}

/// Checks magic, version, guid, sizes, checksum, mode, parameters and finiteness of FMU
/// state bytes. Messages never quote the bytes raw (see [`printable`]).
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
            printable(guid),
        ));
    }
    let plen = r.u64().ok_or_else(truncated)? as usize;
    let header = r.position();
    let total = header.checked_add(plen).and_then(|n| n.checked_add(8));
    match total {
        Some(n) if n == b.len() => {}
        Some(n) if n > b.len() => return Err(truncated()),
        _ => {
            return error(format!(
                "FMU state is {} bytes, its header says {}",
                b.len(),
                header.saturating_add(plen).saturating_add(8)
            ))
        }
    }
    let (body, sum) = b.split_at(b.len() - 8);
    let sum = u64::from_le_bytes(sum.try_into().expect("8 bytes"));
    if fnv1a(FNV_BASIS, body) != sum {
        return error("FMU state fails its checksum: the bytes were changed or damaged after fmi2SerializeFMUstate");
    }
    let mut r = ByteReader::new(&body[header..]);
    let mode = r.u8().ok_or_else(truncated)?;
    let terminated = r.u8().ok_or_else(truncated)? != 0;
    let t_start = r.f64().ok_or_else(truncated)?;
    let last_ok = r.f64().ok_or_else(truncated)?;
    let mut inputs = [0.0; 9];
    for v in inputs.iter_mut() {
        *v = r.f64().ok_or_else(truncated)?;
    }
    let l0 = r.f64().ok_or_else(truncated)?;
    let breadth = r.f64().ok_or_else(truncated)?;
    let threads = r.u32().ok_or_else(truncated)? as i32;
    let dt_max = r.f64().ok_or_else(truncated)?;
    let mut text = |what: &str| -> FmiResult<&'a str> {
        let n = r.u32().ok_or_else(truncated)? as usize;
        let raw = r.take(n).ok_or_else(truncated)?;
        std::str::from_utf8(raw).map_err(|_| {
            (
                Fmi2Status::Error,
                format!("FMU state: parameter `{what}` is not UTF-8"),
            )
        })
    };
    let (scene, variant, frame) = (text("scene")?, text("variant")?, text("frame")?);
    let slen = r.u64().ok_or_else(truncated)? as usize;
    let sim_bytes = r.take(slen).ok_or_else(truncated)?;
    if r.remaining() != 0 {
        return error(format!(
            "FMU state has {} bytes after its simulation state",
            r.remaining()
        ));
    }
    let mode = match mode {
        0 => Mode::StepComplete,
        1 => Mode::StepFailed,
        2 => Mode::Terminated,
        3 => Mode::Instantiated,
        4 => Mode::InitializationMode,
        m => return error(format!("FMU state holds an unknown mode {m}")),
    };
    let finite = [t_start, last_ok, l0, breadth, dt_max]
        .iter()
        .chain(inputs.iter())
        .all(|v| v.is_finite());
    if !finite {
        return error("FMU state holds non-finite values");
    }
    Ok(Parsed {
        mode,
        terminated,
        t_start,
        last_ok,
        inputs,
        l0,
        breadth,
        threads,
        dt_max,
        scene,
        variant,
        frame,
        sim_bytes,
    })
}

#[cfg(test)]
mod tests {
    use super::printable;

    #[test]
    fn printable_escapes_everything_a_logger_could_expand() {
        let p = printable(b"{ab-12}#r3#\x07\n\xff");
        assert_eq!(p, "{ab-12}\\x23r3\\x23\\x07\\x0a\\xff");
        assert!(!p.contains('#') && !p.chars().any(|c| c.is_control()));
        assert!(printable(&[b'a'; 100]).ends_with("..."));
    }
}
