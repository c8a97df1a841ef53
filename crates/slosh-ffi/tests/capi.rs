//! The C ABI (src/capi.rs): header freshness, errors instead of crashes, many instances on
//! several threads, state round trip. The functions are called as exported (extern "C").

use slosh_ffi::capi::*;
use std::ffi::{c_char, CStr, CString};
use std::ptr::{null, null_mut};

/// The packaged FMU scene at a coarse resolution (fast in tests).
fn coarse() -> SloshOverrides {
    SloshOverrides {
        l0: 0.02,
        ..slosh_overrides_default()
    }
}

fn create(name: &str, ov: &SloshOverrides) -> *mut SloshSim {
    let n = CString::new(name).unwrap();
    let mut out = null_mut();
    let mut err = [0 as c_char; 256];
    let rc = unsafe { slosh_create_bundled(n.as_ptr(), ov, &mut out, err.as_mut_ptr(), err.len()) };
    assert_eq!(rc, SloshStatus::SloshOk, "{:?}", unsafe {
        CStr::from_ptr(err.as_ptr())
    });
    assert!(!out.is_null());
    out
}

fn last_error(s: *mut SloshSim) -> String {
    unsafe {
        CStr::from_ptr(slosh_last_error(s))
            .to_string_lossy()
            .into_owned()
    }
}

fn sway(t: f64) -> SloshKinematics {
    // x = A sin(2πt/T) ramped in over one period (A = 0.05 m, T = 1.5 s).
    let k = slosh::motion::Motion::Sinusoidal {
        dof: slosh::scene::Dof::Sway,
        amplitude: 0.05,
        period: 1.5,
        phase: 0.0,
        ramp: 1.5,
    }
    .at(t);
    SloshKinematics {
        x: k.x,
        vx: k.vx,
        ax: k.ax,
        ..Default::default()
    }
}

/// Steps `n` communication steps of `h` with the sway motion; returns probe B after each.
fn run(s: *mut SloshSim, n: usize, h: f64) -> Vec<f64> {
    let mut out = Vec::new();
    let mut t = 0.0;
    unsafe { slosh_get_time(s, &mut t) };
    for _ in 0..n {
        unsafe {
            assert_eq!(slosh_set_kinematics(s, &sway(t)), SloshStatus::SloshOk);
            assert_eq!(
                slosh_advance(s, h),
                SloshStatus::SloshOk,
                "{}",
                last_error(s)
            );
            slosh_get_time(s, &mut t);
            let mut p = [0.0; 1];
            assert_eq!(slosh_get_probes(s, p.as_mut_ptr(), 1), SloshStatus::SloshOk);
            let mut f = [0.0; 2];
            let mut m = 0.0;
            assert_eq!(
                slosh_get_load(s, f.as_mut_ptr(), &mut m),
                SloshStatus::SloshOk
            );
            let mut f_mean = [0.0; 2];
            let mut m_mean = 0.0;
            assert_eq!(
                slosh_get_load_mean(s, f_mean.as_mut_ptr(), &mut m_mean),
                SloshStatus::SloshOk
            );
            out.extend([p[0], f[0], f[1], m, f_mean[0], f_mean[1], m_mean]);
        }
    }
    out
}

#[test]
fn header_is_fresh() {
    let dir = env!("CARGO_MANIFEST_DIR");
    let config = cbindgen::Config::from_file(format!("{dir}/cbindgen.toml")).unwrap();
    let bindings = cbindgen::Builder::new()
        .with_config(config)
        .with_src(format!("{dir}/src/capi.rs"))
        .generate()
        .expect("cbindgen");
    let mut now = Vec::new();
    bindings.write(&mut now);
    let path = format!("{dir}/include/slosh.h");
    let committed = std::fs::read(&path).unwrap_or_default();
    if std::env::var_os("SLOSH_BLESS").is_some() {
        std::fs::write(&path, &now).unwrap();
        return;
    }
    assert!(
        committed == now,
        "include/slosh.h is stale: regenerate with `SLOSH_BLESS=1 cargo test -p slosh-ffi --test capi header`"
    );
}

#[test]
fn create_errors_are_messages() {
    let mut out = null_mut();
    let mut err = [0 as c_char; 512];
    let bad = CString::new("l0 = 0.01\n[tank]\nlength = 1.0\n").unwrap();
    let rc = unsafe {
        slosh_create_from_toml(bad.as_ptr(), null(), &mut out, err.as_mut_ptr(), err.len())
    };
    assert_eq!(rc, SloshStatus::SloshErrScene);
    assert!(out.is_null());
    let msg = unsafe { CStr::from_ptr(err.as_ptr()) }.to_string_lossy();
    assert!(msg.contains("parse"), "{msg}");
    // NULL arguments and unknown names.
    assert_eq!(
        unsafe { slosh_create_from_toml(null(), null(), &mut out, null_mut(), 0) },
        SloshStatus::SloshErrNull
    );
    assert_eq!(
        unsafe { slosh_create_from_toml(bad.as_ptr(), null(), null_mut(), null_mut(), 0) },
        SloshStatus::SloshErrNull
    );
    let nope = CString::new("no_such_scene").unwrap();
    assert_eq!(
        unsafe { slosh_create_bundled(nope.as_ptr(), null(), &mut out, err.as_mut_ptr(), 8) },
        SloshStatus::SloshErrUnknownName
    );
    assert_eq!(
        unsafe { CStr::from_ptr(err.as_ptr()) }.to_bytes().len(),
        7,
        "truncated to the buffer"
    );
    let missing = CString::new("/no/such/scene.toml").unwrap();
    assert_eq!(
        unsafe { slosh_create_from_file(missing.as_ptr(), null(), &mut out, null_mut(), 0) },
        SloshStatus::SloshErrScene
    );
    // Overrides are validated: l0 that does not divide the tank, a bad variant.
    let name = CString::new("fmu_sway").unwrap();
    for ov in [
        SloshOverrides {
            l0: 0.007,
            ..slosh_overrides_default()
        },
        SloshOverrides {
            l0: f64::NAN,
            ..slosh_overrides_default()
        },
        SloshOverrides {
            variant: 7,
            ..slosh_overrides_default()
        },
        SloshOverrides {
            frame: 2,
            ..slosh_overrides_default()
        },
        SloshOverrides {
            breadth: -1.0,
            ..slosh_overrides_default()
        },
        SloshOverrides {
            threads: -5,
            ..slosh_overrides_default()
        },
    ] {
        let rc = unsafe {
            slosh_create_bundled(name.as_ptr(), &ov, &mut out, err.as_mut_ptr(), err.len())
        };
        assert_ne!(rc, SloshStatus::SloshOk, "{ov:?}");
        assert!(out.is_null());
    }
    // From a file and from text.
    let file = CString::new(format!(
        "{}/../../cases/fmu_sway.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let rc = unsafe { slosh_create_from_file(file.as_ptr(), &coarse(), &mut out, null_mut(), 0) };
    assert_eq!(rc, SloshStatus::SloshOk);
    unsafe { slosh_free(out) };
    let text = CString::new(
        slosh::scene::BUNDLED
            .iter()
            .find(|(n, _)| *n == "fmu_sway")
            .unwrap()
            .1,
    )
    .unwrap();
    let rc = unsafe { slosh_create_from_toml(text.as_ptr(), &coarse(), &mut out, null_mut(), 0) };
    assert_eq!(rc, SloshStatus::SloshOk);
    unsafe { slosh_free(out) };
}

#[test]
fn null_pointers_are_errors() {
    use SloshStatus::SloshErrNull as N;
    unsafe {
        assert_eq!(
            slosh_set_kinematics(null_mut(), &SloshKinematics::default()),
            N
        );
        assert_eq!(slosh_advance(null_mut(), 0.01), N);
        assert_eq!(slosh_advance_to(null_mut(), 0.01), N);
        assert_eq!(slosh_get_time(null_mut(), null_mut()), N);
        assert_eq!(slosh_get_probes(null_mut(), null_mut(), 0), N);
        assert_eq!(slosh_get_stats(null_mut(), null_mut()), N);
        assert_eq!(slosh_get_load_mean(null_mut(), null_mut(), null_mut()), N);
        assert_eq!(slosh_save_state(null_mut(), null_mut(), 0, null_mut()), N);
        assert_eq!(slosh_restore_state(null_mut(), null(), 0), N);
        assert!(slosh_last_error(null()).is_null());
        slosh_free(null_mut());
    }
    let s = create("fmu_sway", &coarse());
    unsafe {
        assert_eq!(slosh_set_kinematics(s, null()), N);
        assert!(last_error(s).contains("NULL"));
        assert_eq!(slosh_get_time(s, null_mut()), N);
        assert_eq!(slosh_get_probes(s, null_mut(), 1), N);
        assert_eq!(slosh_get_probe(s, 0, null_mut()), N);
        assert_eq!(slosh_get_stats(s, null_mut()), N);
        assert_eq!(slosh_probe_index(s, null(), null_mut()), N);
        assert_eq!(slosh_probe_name(s, 0, null_mut(), 10), N);
        assert_eq!(slosh_probe_count(s, null_mut()), N);
        assert_eq!(slosh_is_external(s, null_mut()), N);
        assert_eq!(slosh_save_state(s, null_mut(), 0, null_mut()), N);
        assert_eq!(slosh_restore_state(s, null(), 10), N);
        // NULL out-pointers that the call documents as optional are fine.
        assert_eq!(
            slosh_get_load(s, null_mut(), null_mut()),
            SloshStatus::SloshOk
        );
        assert_eq!(
            slosh_get_load_mean(s, null_mut(), null_mut()),
            SloshStatus::SloshOk
        );
        assert_eq!(
            slosh_get_status(s, null_mut(), null_mut()),
            SloshStatus::SloshOk
        );
        slosh_free(s);
    }
}

#[test]
fn bad_inputs_and_call_order() {
    let s = create("fmu_sway", &coarse());
    unsafe {
        let nan = SloshKinematics {
            vx: f64::NAN,
            ..Default::default()
        };
        assert_eq!(
            slosh_set_kinematics(s, &nan),
            SloshStatus::SloshErrInvalidArgument
        );
        assert!(last_error(s).contains("tank.vx"), "{}", last_error(s));
        let inf = SloshKinematics {
            ax: f64::INFINITY,
            ..Default::default()
        };
        assert_eq!(
            slosh_set_kinematics(s, &inf),
            SloshStatus::SloshErrInvalidArgument
        );
        for h in [-0.01, 0.0, f64::NAN, f64::INFINITY] {
            assert_eq!(
                slosh_advance(s, h),
                SloshStatus::SloshErrInvalidArgument,
                "{h}"
            );
        }
        assert_eq!(slosh_advance(s, 0.01), SloshStatus::SloshOk);
        assert_eq!(
            slosh_advance_to(s, 0.0),
            SloshStatus::SloshErrInvalidArgument,
            "back in time"
        );
        // Unknown names and indices.
        let mut i = 99;
        let b = CString::new("B").unwrap();
        assert_eq!(
            slosh_probe_index(s, b.as_ptr(), &mut i),
            SloshStatus::SloshOk
        );
        assert_eq!(i, 0);
        let z = CString::new("Z").unwrap();
        assert_eq!(
            slosh_probe_index(s, z.as_ptr(), &mut i),
            SloshStatus::SloshErrUnknownName
        );
        assert!(last_error(s).contains("`Z`"));
        let mut p = 0.0;
        assert_eq!(
            slosh_get_probe(s, 3, &mut p),
            SloshStatus::SloshErrUnknownName
        );
        let mut buf = [0 as c_char; 1];
        assert_eq!(
            slosh_probe_name(s, 0, buf.as_mut_ptr(), 1),
            SloshStatus::SloshErrBufferTooSmall
        );
        let mut buf = [0 as c_char; 8];
        assert_eq!(
            slosh_probe_name(s, 0, buf.as_mut_ptr(), 8),
            SloshStatus::SloshOk
        );
        assert_eq!(CStr::from_ptr(buf.as_ptr()).to_str().unwrap(), "B");
        assert_eq!(
            slosh_get_probes(s, [0.0; 0].as_mut_ptr(), 0),
            SloshStatus::SloshErrBufferTooSmall
        );
        slosh_free(s);
    }
    // Kinematics on a scene whose motion is prescribed: a call in the wrong state.
    let d = create("hydrostatic", &slosh_overrides_default());
    unsafe {
        let mut ext = 1;
        slosh_is_external(d, &mut ext);
        assert_eq!(ext, 0);
        assert_eq!(
            slosh_set_kinematics(d, &SloshKinematics::default()),
            SloshStatus::SloshErrInvalidCall
        );
        assert!(last_error(d).contains("external"));
        slosh_free(d);
    }
}

#[test]
fn divergence_keeps_the_last_good_state() {
    let s = create("fmu_sway", &coarse());
    unsafe {
        run(s, 2, 0.01);
        // An absurd tank speed: the Courant step collapses and the solver stops.
        let k = SloshKinematics {
            vx: 1e13,
            ..Default::default()
        };
        assert_eq!(slosh_set_kinematics(s, &k), SloshStatus::SloshOk);
        assert_eq!(slosh_advance(s, 0.01), SloshStatus::SloshErrDiverged);
        let (mut ok, mut t) = (7, 0.0);
        assert_eq!(slosh_get_status(s, &mut ok, &mut t), SloshStatus::SloshOk);
        assert_eq!(ok, 0);
        assert!((t - 0.02).abs() < 1e-12, "{t}");
        assert!(!last_error(s).is_empty());
        // Advancing again is refused, not a crash.
        assert_eq!(slosh_advance(s, 0.01), SloshStatus::SloshErrDiverged);
        slosh_free(s);
    }
}

#[test]
fn state_round_trip_is_bit_exact() {
    let s = create("fmu_sway", &coarse());
    unsafe {
        run(s, 5, 0.01);
        let mut size = 0;
        assert_eq!(
            slosh_save_state(s, null_mut(), 0, &mut size),
            SloshStatus::SloshOk
        );
        let mut small = vec![0u8; size - 1];
        assert_eq!(
            slosh_save_state(s, small.as_mut_ptr(), small.len(), &mut size),
            SloshStatus::SloshErrBufferTooSmall
        );
        let mut state = vec![0u8; size];
        assert_eq!(
            slosh_save_state(s, state.as_mut_ptr(), size, &mut size),
            SloshStatus::SloshOk
        );
        let a = run(s, 5, 0.01);
        assert_eq!(
            slosh_restore_state(s, state.as_ptr(), state.len()),
            SloshStatus::SloshOk
        );
        let b = run(s, 5, 0.01);
        assert_eq!(
            a.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            b.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        // Into a fresh instance of the same scene (as in another process): same again.
        let fresh = create("fmu_sway", &coarse());
        assert_eq!(
            slosh_restore_state(fresh, state.as_ptr(), state.len()),
            SloshStatus::SloshOk
        );
        assert_eq!(run(fresh, 5, 0.01), a);
        // Corrupt bytes and another scene's state are rejected and change nothing.
        let mut bad = state.clone();
        bad[0] ^= 0xff;
        assert_eq!(
            slosh_restore_state(fresh, bad.as_ptr(), bad.len()),
            SloshStatus::SloshErrBadState
        );
        assert_eq!(
            slosh_restore_state(fresh, state.as_ptr(), 20),
            SloshStatus::SloshErrBadState
        );
        let other = create(
            "fmu_sway",
            &SloshOverrides {
                l0: 0.015,
                ..slosh_overrides_default()
            },
        );
        assert_eq!(
            slosh_restore_state(other, state.as_ptr(), state.len()),
            SloshStatus::SloshErrBadState
        );
        assert!(
            last_error(other).contains("different scene"),
            "{}",
            last_error(other)
        );
        slosh_free(other);
        slosh_free(fresh);
        slosh_free(s);
    }
}

#[test]
fn many_instances_on_several_threads() {
    let reference = {
        let s = create("fmu_sway", &coarse());
        let r = run(s, 10, 0.01);
        unsafe { slosh_free(s) };
        r
    };
    let threads: Vec<_> = (0..4)
        .map(|_| {
            std::thread::spawn(|| {
                // Two instances per thread, stepped alternately.
                let a = create("fmu_sway", &coarse());
                let b = create("fmu_sway", &coarse());
                let mut ra = Vec::new();
                let mut rb = Vec::new();
                for _ in 0..10 {
                    ra.extend(run(a, 1, 0.01));
                    rb.extend(run(b, 1, 0.01));
                }
                unsafe {
                    slosh_free(a);
                    slosh_free(b);
                }
                (ra, rb)
            })
        })
        .collect();
    for t in threads {
        let (a, b) = t.join().unwrap();
        assert_eq!(a, reference);
        assert_eq!(b, reference);
    }
}

#[test]
fn stats_and_version() {
    let s = create("fmu_sway", &coarse());
    unsafe {
        run(s, 1, 0.01);
        let mut st = SloshStats::default();
        assert_eq!(slosh_get_stats(s, &mut st), SloshStatus::SloshOk);
        assert!(st.last_substeps >= 1);
        assert!(st.fluid_particles > 0 && st.total_particles > st.fluid_particles);
        assert!((st.time - 0.01).abs() < 1e-15);
        let mut n = 0;
        slosh_probe_count(s, &mut n);
        assert_eq!(n, 1);
        assert_eq!(
            CStr::from_ptr(slosh_version()).to_str().unwrap(),
            env!("CARGO_PKG_VERSION")
        );
        slosh_free(s);
    }
}
