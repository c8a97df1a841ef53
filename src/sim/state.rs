//! Saved state: self-contained, versioned bytes that restore bit-exactly, also in a new process.
//! Layout (little endian): magic `SLOSHST1`, format version u32, scene fingerprint u64,
//! payload length u64, payload. The fingerprint ties the bytes to the scene they came from.

use crate::error::SloshError;
use crate::motion::{Kinematics, Motion};
use crate::neighbours;
use crate::particles::Vec2;
use crate::ppe::CarriedHierarchy;
use crate::sim::{Simulation, Status};
use crate::sparse::Csr;

const MAGIC: &[u8; 8] = b"SLOSHST1";
/// 2: the counters `rejected_steps`, `wall_clamps` and `last_substeps` are saved too;
/// 4: the interval means; 5: the positions the neighbour list was built from; 6: the
/// fingerprint is of the resolved scene ([`crate::scene::Scene::resolved`]), so a state saved
/// before the defaults of `time.courant` and `solver.amg_carry_over` changed is refused
/// instead of continued with other settings; 7: the multigrid hierarchy carried from step to
/// step ([`crate::ppe::CarriedHierarchy`]), which now goes on across output times.
const VERSION: u32 = 7;
/// The oldest version that restores: a version 6 state carries no hierarchy, so the run
/// builds a fresh one at its next solve.
const OLDEST_READABLE: u32 = 6;

/// The offset basis of 64-bit FNV-1a.
pub const FNV_BASIS: u64 = 0xcbf29ce484222325;

/// 64-bit FNV-1a of `bytes`, starting from `basis` ([`FNV_BASIS`] for the standard hash).
pub fn fnv1a(basis: u64, bytes: &[u8]) -> u64 {
    bytes
        .iter()
        .fold(basis, |h, &b| (h ^ b as u64).wrapping_mul(0x100000001b3))
}

/// FNV-1a of the resolved scene's canonical TOML: two simulations that run the same share it
/// (a key given at its default value or left out alike).
pub fn scene_fingerprint(sim: &Simulation) -> u64 {
    let text = toml::to_string(&sim.scene().resolved()).unwrap_or_default();
    fnv1a(FNV_BASIS, text.as_bytes())
}

/// A little-endian reader over saved bytes that never reads past the end (None there).
#[derive(Debug, Clone)]
pub struct ByteReader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> ByteReader<'a> {
    /// Reads `bytes` from the start.
    pub fn new(bytes: &'a [u8]) -> Self {
        ByteReader { bytes, at: 0 }
    }
    /// The next `n` bytes.
    pub fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len())?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Some(s)
    }
    /// The next byte.
    pub fn u8(&mut self) -> Option<u8> {
        Some(self.take(1)?[0])
    }
    /// The next u32.
    pub fn u32(&mut self) -> Option<u32> {
        Some(u32::from_le_bytes(self.take(4)?.try_into().ok()?))
    }
    /// The next u64.
    pub fn u64(&mut self) -> Option<u64> {
        Some(u64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }
    /// The next f64 (bit pattern as written).
    pub fn f64(&mut self) -> Option<f64> {
        Some(f64::from_bits(self.u64()?))
    }
    /// Bytes read so far.
    pub fn position(&self) -> usize {
        self.at
    }
    /// Bytes left.
    pub fn remaining(&self) -> usize {
        self.bytes.len() - self.at
    }
}

/// The state reader: a [`ByteReader`] whose running out is a [`SloshError::BadState`].
struct Reader<'a>(ByteReader<'a>);

impl<'a> Reader<'a> {
    fn truncated() -> SloshError {
        SloshError::BadState("truncated state".into())
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8], SloshError> {
        self.0.take(n).ok_or_else(Self::truncated)
    }
    fn u32(&mut self) -> Result<u32, SloshError> {
        self.0.u32().ok_or_else(Self::truncated)
    }
    fn u64(&mut self) -> Result<u64, SloshError> {
        self.0.u64().ok_or_else(Self::truncated)
    }
    fn f64(&mut self) -> Result<f64, SloshError> {
        self.0.f64().ok_or_else(Self::truncated)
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
        p.extend_from_slice(&self.stats.rejected_steps.to_le_bytes());
        p.extend_from_slice(&self.stats.wall_clamps.to_le_bytes());
        p.extend_from_slice(&self.stats.last_substeps.to_le_bytes());
        // The last sub-step decides whether a sliver of a step holds its pressure (v3).
        put(&mut p, self.stats.last_dt);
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
        // The list is kept across steps: a restored run rebuilds it from the same positions,
        // so that it continues bit for bit (v5).
        for v in &self.built_at {
            put(&mut p, v.x);
            put(&mut p, v.y);
        }
        // The mean outputs of the last interval, as a host reads them after a restore (v4).
        let m = &self.interval_mean;
        for &v in m.probes.iter().chain(&m.force).chain([&m.moment]) {
            put(&mut p, v);
        }
        // The carried multigrid hierarchy, as the record it is rebuilt from (v7).
        match self.solver.carried() {
            None => p.push(0),
            Some(c) => {
                p.push(1);
                for v in [c.fresh_iterations, c.last_iterations, c.carried] {
                    p.extend_from_slice(&(v as u64).to_le_bytes());
                }
                let m = &c.built_on;
                p.extend_from_slice(&(m.rows() as u64).to_le_bytes());
                p.extend_from_slice(&(m.nnz() as u64).to_le_bytes());
                for &id in &c.row_ids {
                    p.extend_from_slice(&id.to_le_bytes());
                }
                for &k in m.row_ptr() {
                    p.extend_from_slice(&(k as u64).to_le_bytes());
                }
                for &j in m.col() {
                    p.extend_from_slice(&j.to_le_bytes());
                }
                for &v in m.val() {
                    put(&mut p, v);
                }
            }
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
        let mut r = Reader(ByteReader::new(bytes));
        if r.take(8)? != MAGIC {
            return Err(SloshError::BadState("not a slosh state (bad magic)".into()));
        }
        let version = r.u32()?;
        if !(OLDEST_READABLE..=VERSION).contains(&version) {
            return Err(SloshError::BadState(format!(
                "state format version {version}, expected {OLDEST_READABLE} to {VERSION}"
            )));
        }
        if r.u64()? != scene_fingerprint(self) {
            return Err(SloshError::BadState(
                "state was saved from a different scene".into(),
            ));
        }
        let len = r.u64()? as usize;
        if r.0.remaining() != len {
            return Err(SloshError::BadState(format!(
                "payload is {} bytes, header says {len}",
                r.0.remaining()
            )));
        }
        let t = r.f64()?;
        let steps = r.u64()?;
        let iters = r.u64()?;
        let dt_sum = r.f64()?;
        let rejected_steps = r.u64()?;
        let wall_clamps = r.u64()?;
        let last_substeps = r.u64()?;
        let last_dt = r.f64()?;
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
        let mut built_at = Vec::with_capacity(n);
        for _ in 0..n {
            built_at.push(Vec2::new(r.f64()?, r.f64()?));
        }
        let mut mean = crate::probes::Outputs {
            probes: vec![0.0; self.probes.len()],
            ..Default::default()
        };
        for v in mean.probes.iter_mut().chain(&mut mean.force) {
            *v = r.f64()?;
        }
        mean.moment = r.f64()?;
        let carried = if version >= 7 {
            read_carried(&mut r, self.particles.n_pressure())?
        } else {
            None
        };
        if r.0.remaining() != 0 {
            return Err(SloshError::BadState(format!(
                "{} bytes after the state's end",
                r.0.remaining()
            )));
        }
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !(t.is_finite() && t0.is_finite() && dt_sum.is_finite() && last_dt.is_finite())
            || !finite(&k)
            || !finite(&ext)
            || !finite(&pressure)
            || !finite(&mean.probes)
            || !finite(&mean.force)
            || !mean.moment.is_finite()
            || vecs
                .iter()
                .chain(&built_at)
                .any(|v| !v.x.is_finite() || !v.y.is_finite())
        {
            return Err(SloshError::BadState("state holds non-finite values".into()));
        }
        let vel = vecs.split_off(n);
        let pos = vecs;
        // The neighbour search is the last thing that can refuse: run it before anything is
        // applied, so that a rejected state leaves this simulation untouched.
        let np = self.particles.n_pressure();
        let radius = self.cfg.search_radius;
        // Saved build positions that no longer cover the particles (not from save_state):
        // build from the particles themselves.
        if !super::search::within_half_skin(&pos, &built_at, self.cfg.skin) {
            built_at.clone_from(&pos);
        }
        let list = self
            .workers
            .install(|| neighbours::build(&built_at, np, radius))
            .ok_or_else(|| {
                SloshError::BadState("state positions are spread beyond any tank".into())
            })?;
        // The solver takes up the carried hierarchy last: it is unchanged if it refuses.
        let par = self.ppe_par();
        let solver = &mut self.solver;
        self.workers
            .install(|| solver.resume(carried, par))
            .map_err(|e| SloshError::BadState(format!("carried multigrid hierarchy: {e}")))?;
        // Everything checked: apply.
        self.t = t;
        self.stats.steps = steps;
        self.stats.ppe_iterations_total = iters;
        self.stats.dt_sum = dt_sum;
        self.stats.rejected_steps = rejected_steps;
        self.stats.wall_clamps = wall_clamps;
        self.stats.last_substeps = last_substeps;
        self.stats.last_dt = last_dt;
        self.kin = Kinematics::from_array(k);
        if let Motion::External { .. } = self.motion {
            self.motion = Motion::External {
                t0,
                at_t0: Kinematics::from_array(ext),
            };
        }
        self.particles.pos = pos;
        self.particles.vel = vel;
        self.particles.pressure = pressure;
        self.status = Status::Ok;
        self.neighbours = list;
        self.built_at = built_at;
        self.stats.neighbour_builds += 1;
        self.compute_outputs();
        self.interval_mean = mean;
        Ok(())
    }
}

/// The carried hierarchy of a version 7 state: a flag byte, then the record, whose rows must
/// be distinct particles below `n_pressure` (the ones that can be PPE unknowns).
fn read_carried(r: &mut Reader, n_pressure: usize) -> Result<Option<CarriedHierarchy>, SloshError> {
    let bad = |what: String| SloshError::BadState(format!("carried multigrid hierarchy: {what}"));
    match r.0.u8().ok_or_else(Reader::truncated)? {
        0 => return Ok(None),
        1 => {}
        flag => return Err(bad(format!("flag {flag}, expected 0 or 1"))),
    }
    let mut counts = [0usize; 3];
    for c in counts.iter_mut() {
        *c = usize::try_from(r.u64()?).map_err(|_| bad("a count beyond this machine".into()))?;
    }
    let [fresh_iterations, last_iterations, carried] = counts;
    let (rows, nnz) = (r.u64()?, r.u64()?);
    // Sizes are checked against the bytes before anything is allocated for them.
    let sized = |count: u64, width: u64| {
        count
            .checked_mul(width)
            .and_then(|b| usize::try_from(b).ok())
            .ok_or_else(Reader::truncated)
    };
    let ids = r.take(sized(rows, 4)?)?;
    let ptr = r.take(sized(rows.saturating_add(1), 8)?)?;
    let col = r.take(sized(nnz, 4)?)?;
    let val = r.take(sized(nnz, 8)?)?;
    let u32s = |b: &[u8]| -> Vec<u32> {
        b.chunks_exact(4)
            .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
            .collect()
    };
    let u64s = |b: &[u8]| -> Vec<u64> {
        b.chunks_exact(8)
            .map(|c| u64::from_le_bytes(c.try_into().unwrap()))
            .collect()
    };
    let row_ptr = u64s(ptr)
        .into_iter()
        .map(|k| usize::try_from(k).map_err(|_| bad("a row pointer beyond this machine".into())))
        .collect::<Result<Vec<usize>, _>>()?;
    let val: Vec<f64> = u64s(val).into_iter().map(f64::from_bits).collect();
    let n = rows as usize;
    let built_on = Csr::new(n, n, row_ptr, u32s(col), val).map_err(bad)?;
    let row_ids = u32s(ids);
    let mut seen = vec![false; n_pressure];
    for &id in &row_ids {
        match seen.get_mut(id as usize) {
            Some(s) if !*s => *s = true,
            Some(_) => return Err(bad(format!("particle {id} is two rows"))),
            None => {
                return Err(bad(format!(
                    "row of particle {id}, beyond the {n_pressure} that can be unknowns"
                )))
            }
        }
    }
    Ok(Some(CarriedHierarchy {
        built_on,
        row_ids,
        fresh_iterations,
        last_iterations,
        carried,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recorder::NoRecorder;
    use crate::scene::Scene;

    fn sim() -> Simulation {
        let mut scene = Scene::bundled("dambreak_2d").unwrap();
        scene.l0 = 0.02;
        Simulation::new(scene).unwrap()
    }

    /// Offsets in saved bytes: header, then t, 6 counters, kinematics, t0, external
    /// kinematics, particle count, positions and velocities, pressures.
    const HEADER: usize = 8 + 4 + 8 + 8;
    const POS: usize = HEADER + 8 * 7 + 9 * 8 + 8 + 9 * 8 + 8;

    fn put(bytes: &mut [u8], at: usize, v: f64) {
        bytes[at..at + 8].copy_from_slice(&v.to_bits().to_le_bytes());
    }

    #[test]
    fn counters_are_restored() {
        let mut a = sim();
        a.advance_to(0.05, &mut NoRecorder).unwrap();
        a.stats.rejected_steps = 7;
        a.stats.wall_clamps = 11;
        let bytes = a.save_state();
        let mut b = sim();
        b.restore_state(&bytes).unwrap();
        assert_eq!(b.stats.rejected_steps, 7);
        assert_eq!(b.stats.wall_clamps, 11);
        assert_eq!(b.stats.last_substeps, a.stats.last_substeps);
        assert_eq!(b.save_state(), bytes);
    }

    #[test]
    fn a_rejected_state_leaves_the_simulation_untouched() {
        let mut a = sim();
        a.advance_to(0.05, &mut NoRecorder).unwrap();
        let good = a.save_state();
        let n = a.particles.len();
        let mut b = sim();
        b.advance_to(0.02, &mut NoRecorder).unwrap();
        let before = b.save_state();
        let outputs = b.outputs.clone();
        // A NaN pressure, a NaN in the kinematics, and positions no neighbour search takes
        // (finite, but 1e300 m away: refused only when the list is built).
        let mut nan_p = good.clone();
        put(&mut nan_p, POS + 2 * n * 16, f64::NAN);
        let mut nan_k = good.clone();
        put(&mut nan_k, HEADER + 8 * 7, f64::NAN);
        let mut far = good.clone();
        put(&mut far, POS, 1e300);
        for (what, bytes) in [("pressure", nan_p), ("kinematics", nan_k), ("spread", far)] {
            let e = b.restore_state(&bytes).unwrap_err();
            assert!(matches!(e, SloshError::BadState(_)), "{what}: {e}");
            assert_eq!(b.save_state(), before, "{what}: state changed");
            assert_eq!(b.outputs, outputs, "{what}: outputs changed");
            assert_eq!(b.status, Status::Ok);
        }
        b.restore_state(&good).unwrap();
        assert_eq!(b.save_state(), good);
    }

    /// The carried hierarchy's record at the end of the payload: its offset in `bytes`.
    fn carried_offset(sim: &Simulation, bytes: &[u8]) -> usize {
        let c = sim.solver.carried().expect("a carried hierarchy");
        let (rows, nnz) = (c.built_on.rows(), c.built_on.nnz());
        bytes.len() - (1 + 3 * 8 + 2 * 8 + rows * 4 + (rows + 1) * 8 + nnz * 12)
    }

    #[test]
    fn the_carried_hierarchy_is_saved_checked_and_optional() {
        let mut a = sim();
        a.advance_to(0.05, &mut NoRecorder).unwrap();
        let good = a.save_state();
        let at = carried_offset(&a, &good);
        assert_eq!(good[at], 1);
        let mut b = sim();
        b.restore_state(&good).unwrap();
        assert_eq!(b.solver.carried(), a.solver.carried());
        assert_eq!(b.save_state(), good);
        // A flag that is neither 0 nor 1, a NaN in the matrix, a column out of range: refused,
        // the simulation untouched.
        let mut c = sim();
        c.advance_to(0.02, &mut NoRecorder).unwrap();
        let before = c.save_state();
        let mut flag = good.clone();
        flag[at] = 2;
        let mut nan = good.clone();
        let last = nan.len() - 8;
        put(&mut nan, last, f64::NAN);
        let mut column = good.clone();
        let rows = a.solver.carried().unwrap().built_on.rows();
        let col_at = at + 1 + 5 * 8 + rows * 4 + (rows + 1) * 8;
        column[col_at..col_at + 4].copy_from_slice(&(rows as u32).to_le_bytes());
        let ids_at = at + 1 + 5 * 8;
        let mut far_id = good.clone();
        far_id[ids_at..ids_at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
        let mut twice = good.clone();
        twice.copy_within(ids_at..ids_at + 4, ids_at + 4);
        let mut counter = good.clone();
        counter[at + 1..at + 9].copy_from_slice(&u64::MAX.to_le_bytes());
        let mut rows_huge = good.clone();
        rows_huge[at + 25..at + 33].copy_from_slice(&(u64::MAX / 2).to_le_bytes());
        for (what, bytes) in [
            ("flag", flag),
            ("NaN", nan),
            ("column", column),
            ("particle out of range", far_id),
            ("particle twice", twice),
            ("iteration counter", counter),
            ("row count", rows_huge),
        ] {
            let e = c.restore_state(&bytes).unwrap_err();
            assert!(
                matches!(&e, SloshError::BadState(m)
                    if m.contains("carried multigrid hierarchy") || m == "truncated state"),
                "{what}: {e}"
            );
            assert_eq!(c.save_state(), before, "{what}: state changed");
        }
        // A version 6 state (no hierarchy) restores, and the next solve builds afresh.
        let mut v6 = good[..at].to_vec();
        v6[8..12].copy_from_slice(&6u32.to_le_bytes());
        let payload = (v6.len() - HEADER) as u64;
        v6[20..28].copy_from_slice(&payload.to_le_bytes());
        c.restore_state(&v6).unwrap();
        assert_eq!(c.solver.carried(), None);
        assert_eq!(c.time(), a.time());
        let builds = c.hierarchy_counts().0;
        c.advance_to(0.06, &mut NoRecorder).unwrap();
        assert_eq!(c.hierarchy_counts().0, builds + 1);
    }
}
