//! Saved state: self-contained, versioned bytes that restore bit-exactly, also in a new process.
//! Layout (little endian): magic `SLOSHST1`, format version u32, scene fingerprint u64,
//! payload length u64, payload. The fingerprint ties the bytes to the scene they came from.

use crate::error::SloshError;
use crate::motion::{Kinematics, Motion};
use crate::particles::Vec2;
use crate::simulation::{Simulation, Status};

const MAGIC: &[u8; 8] = b"SLOSHST1";
const VERSION: u32 = 1;

/// FNV-1a of the scene's canonical TOML: two simulations of the same scene share it.
pub fn scene_fingerprint(sim: &Simulation) -> u64 {
    let text = toml::to_string(sim.scene()).unwrap_or_default();
    let mut h: u64 = 0xcbf29ce484222325;
    for b in text.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    h
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], SloshError> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.b.len());
        let end = end.ok_or_else(|| SloshError::BadState("truncated state".into()))?;
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u64(&mut self) -> Result<u64, SloshError> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    fn f64(&mut self) -> Result<f64, SloshError> {
        Ok(f64::from_bits(self.u64()?))
    }
}

impl Simulation {
    /// Serialises the dynamic state (time, particles, motion input, counters).
    pub fn save_state(&self) -> Vec<u8> {
        let mut p = Vec::new();
        let put = |p: &mut Vec<u8>, v: f64| p.extend_from_slice(&v.to_bits().to_le_bytes());
        put(&mut p, self.t);
        p.extend_from_slice(&self.stats.steps.to_le_bytes());
        p.extend_from_slice(&self.stats.ppe_iterations_total.to_le_bytes());
        put(&mut p, self.stats.dt_sum);
        for v in self.kin.to_array() {
            put(&mut p, v);
        }
        let (t0, ext) = match &self.motion {
            Motion::External { t0, at_t0 } => (*t0, at_t0.to_array()),
            _ => (0.0, [0.0; 9]),
        };
        put(&mut p, t0);
        for v in ext {
            put(&mut p, v);
        }
        let n = self.particles.len() as u64;
        p.extend_from_slice(&n.to_le_bytes());
        for v in self.particles.pos.iter().chain(&self.particles.vel) {
            put(&mut p, v.x);
            put(&mut p, v.y);
        }
        for &v in &self.particles.pressure {
            put(&mut p, v);
        }
        let mut out = Vec::with_capacity(p.len() + 28);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        out.extend_from_slice(&scene_fingerprint(self).to_le_bytes());
        out.extend_from_slice(&(p.len() as u64).to_le_bytes());
        out.extend(p);
        out
    }

    /// Restores bytes from [`Simulation::save_state`] of a simulation of the same scene.
    /// Checks the header first; a rejected state leaves this simulation untouched.
    pub fn restore_state(&mut self, bytes: &[u8]) -> Result<(), SloshError> {
        let mut r = Reader { b: bytes, at: 0 };
        if r.take(8)? != MAGIC {
            return Err(SloshError::BadState("not a slosh state (bad magic)".into()));
        }
        let version = u32::from_le_bytes(r.take(4)?.try_into().unwrap());
        if version != VERSION {
            return Err(SloshError::BadState(format!(
                "state format version {version}, expected {VERSION}"
            )));
        }
        if r.u64()? != scene_fingerprint(self) {
            return Err(SloshError::BadState(
                "state was saved from a different scene".into(),
            ));
        }
        let len = r.u64()? as usize;
        if bytes.len() - r.at != len {
            return Err(SloshError::BadState(format!(
                "payload is {} bytes, header says {len}",
                bytes.len() - r.at
            )));
        }
        let t = r.f64()?;
        let steps = r.u64()?;
        let iters = r.u64()?;
        let dt_sum = r.f64()?;
        let mut k = [0.0; 9];
        for v in k.iter_mut() {
            *v = r.f64()?;
        }
        let t0 = r.f64()?;
        let mut ext = [0.0; 9];
        for v in ext.iter_mut() {
            *v = r.f64()?;
        }
        let n = r.u64()? as usize;
        if n != self.particles.len() {
            return Err(SloshError::BadState(format!(
                "{n} particles, this simulation has {}",
                self.particles.len()
            )));
        }
        let mut vecs = Vec::with_capacity(2 * n);
        for _ in 0..2 * n {
            vecs.push(Vec2::new(r.f64()?, r.f64()?));
        }
        let mut pressure = Vec::with_capacity(n);
        for _ in 0..n {
            pressure.push(r.f64()?);
        }
        if !t.is_finite() || vecs.iter().any(|v| !v.x.is_finite() || !v.y.is_finite()) {
            return Err(SloshError::BadState("state holds non-finite values".into()));
        }
        // Everything checked: apply.
        self.t = t;
        self.stats.steps = steps;
        self.stats.ppe_iterations_total = iters;
        self.stats.dt_sum = dt_sum;
        self.kin = Kinematics::from_array(k);
        if let Motion::External { .. } = self.motion {
            self.motion = Motion::External {
                t0,
                at_t0: Kinematics::from_array(ext),
            };
        }
        let vel = vecs.split_off(n);
        self.particles.pos = vecs;
        self.particles.vel = vel;
        self.particles.pressure = pressure;
        self.status = Status::Ok;
        self.rebuild_neighbours()?;
        self.compute_outputs();
        Ok(())
    }
}
