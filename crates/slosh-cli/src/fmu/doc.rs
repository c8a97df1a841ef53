//! The FMU's `documentation/` folder (FMI 2.0 §2.1): `index.html`, a plain page without
//! links, scripts or external style, written from the same variable table as
//! `modelDescription.xml`, and `licenses/license.txt`.

use slosh::scene::{Scene, Wall};
use slosh_ffi::fmi2::vars::{Causality, Start, Var, VarType, MAX_ROLL_RATE, MAX_TANK_SPEED};
use slosh_ffi::fmi2::xml::escape;
use slosh_ffi::fmi2::MODEL_IDENTIFIER;
use std::fmt::Write;

/// Entry point of the documentation, as FMI 2.0 names it.
pub const INDEX: &str = "documentation/index.html";
/// The licence of the FMU (the folder name FMPy and FMI 3.0 use).
pub const LICENSE: &str = "documentation/licenses/license.txt";

/// A number as the model description writes it (`0.006`, `1`, `1e-7`).
fn num(v: f64) -> String {
    format!("{v:?}").trim_end_matches(".0").to_string()
}

/// A number for reading: as [`num`] when that is short, else to 6 decimals (`1.570796`).
fn short(v: f64) -> String {
    let exact = num(v);
    if exact.len() <= 8 {
        return exact;
    }
    let s = format!("{v:.6}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

fn type_name(t: VarType) -> &'static str {
    t.tag()
}

fn wall_name(w: Wall) -> &'static str {
    match w {
        Wall::Left => "left wall",
        Wall::Right => "right wall",
        Wall::Bottom => "floor",
        Wall::Roof => "roof",
    }
}

/// One table of the variables of one causality: name, type, unit, range, start and the
/// description of the model description.
fn table(out: &mut String, vars: &[Var], causality: Causality, with_start: bool) {
    out.push_str("<table>\n<tr><th>name</th><th>type</th><th>unit</th><th>range</th>");
    if with_start {
        out.push_str("<th>start</th>");
    }
    out.push_str("<th>meaning</th></tr>\n");
    for v in vars.iter().filter(|v| v.causality == causality) {
        let range = match (v.min, v.max) {
            (Some(lo), Some(hi)) if lo == -hi => format!("±{}", short(hi)),
            (Some(lo), Some(hi)) => format!("{} … {}", short(lo), short(hi)),
            (Some(lo), None) => format!("≥ {}", short(lo)),
            (None, Some(hi)) => format!("≤ {}", short(hi)),
            (None, None) => "–".into(),
        };
        let _ = write!(
            out,
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td>",
            escape(&v.name),
            type_name(v.ty),
            escape(v.unit.unwrap_or("–")),
            escape(&range)
        );
        if with_start {
            let start = match &v.start {
                Some(Start::Real(r)) => short(*r),
                Some(Start::Integer(n)) => n.to_string(),
                Some(Start::Boolean(b)) => b.to_string(),
                Some(Start::String(s)) if s.is_empty() => "(empty)".into(),
                Some(Start::String(s)) => format!("<code>{}</code>", escape(s)),
                None => "–".into(),
            };
            let _ = write!(out, "<td>{start}</td>");
        }
        let _ = writeln!(out, "<td>{}</td></tr>", escape(&v.description));
    }
    out.push_str("</table>\n");
}

/// `documentation/index.html` of an FMU whose packaged scene is `scene`, with these
/// variables and guid; `glibc` is the newest glibc symbol version the packaged binary needs
/// (see [`glibc_requirement`]), `bundled` the names of the scenes in `resources/scenes/`.
pub fn index_html(
    scene: &Scene,
    vars: &[Var],
    guid: &str,
    glibc: Option<&str>,
    bundled: &[&str],
) -> String {
    let mut h = String::new();
    let version = env!("CARGO_PKG_VERSION");
    h.push_str(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>slosh FMU: 2D MPS sloshing tank (FMI 2.0 co-simulation)</title>\n\
         <style>body{font-family:sans-serif;max-width:60em;margin:1em auto;padding:0 1em;line-height:1.4}\
         table{border-collapse:collapse;margin:0.5em 0}th,td{border:1px solid #999;padding:0.2em 0.5em;text-align:left;vertical-align:top}\
         code{font-family:monospace}</style>\n</head>\n<body>\n",
    );
    let _ = writeln!(
        h,
        "<h1>slosh {version}: 2D MPS sloshing tank, FMI 2.0 co-simulation FMU</h1>"
    );
    let _ = writeln!(
        h,
        "<p>GUID <code>{}</code>, model identifier <code>{MODEL_IDENTIFIER}</code>.</p>",
        escape(guid)
    );

    h.push_str("<h2>What it does</h2>\n");
    h.push_str(
        "<p>The FMU is the slosh particle solver (MPS: CMPS-HS with the standard or the \
         higher-order Laplacian, gradient correction, a physical free-surface condition and \
         particle shifting) for one liquid-filled tank in two dimensions. The co-simulation \
         host owns time and the tank motion (from a ship-motion model, a measured record, a \
         test rig): each communication step it sets the tank's displacement, velocity and \
         acceleration; the FMU moves the tank walls accordingly, advances the fluid and returns \
         the wall pressures at the probes and the force and moment of the fluid on the tank.</p>\n",
    );
    let fill = match (scene.fluid.depth, &scene.fluid.column) {
        (Some(d), _) => format!("filled to {} m over its whole length", num(d)),
        (None, Some(c)) => format!(
            "with a liquid column {} m wide and {} m high at the left wall",
            num(c.width),
            num(c.height)
        ),
        (None, None) => "with no fill given".into(),
    };
    let _ = writeln!(
        h,
        "<p>Packaged scene <code>{}</code> (<code>resources/scene.toml</code>): {}. Tank {} m long \
         and {} m high ({}), {fill}; liquid density {} kg/m³, kinematic viscosity {} m²/s; \
         particle spacing l0 = {} m ({} fluid particles).</p>",
        escape(&scene.name),
        escape(&scene.description),
        num(scene.tank.length),
        num(scene.tank.height),
        if scene.tank.closed {
            "closed by a roof"
        } else {
            "open at the top"
        },
        num(scene.fluid.density),
        num(scene.fluid.viscosity),
        num(scene.l0),
        scene.particle_counts().0,
    );
    if !scene.probes.is_empty() {
        h.push_str("<p>Pressure probes (the outputs <code>p.&lt;name&gt;</code>):</p>\n<ul>\n");
        for p in &scene.probes {
            let _ = writeln!(
                h,
                "<li><code>p.{}</code>: {}, {} m along it</li>",
                escape(&p.name),
                wall_name(p.wall),
                num(p.position)
            );
        }
        h.push_str("</ul>\n");
    }
    let roll = scene
        .tank
        .roll_axis
        .map(|[x, y]| format!("({}, {}) m in tank coordinates", num(x), num(y)))
        .unwrap_or_else(|| "the bottom centre of the tank".into());
    let _ = writeln!(
        h,
        "<p>Axes: x along the tank, y up, angles counter-clockwise. Forces are in inertial \
         axes and for the breadth <code>tank.breadth</code>; the roll axis is {roll}, and the \
         moment is taken about the moment reference point ({}).</p>",
        scene
            .output
            .moment_reference
            .map(|[x, y]| format!("({}, {}) m in tank coordinates", num(x), num(y)))
            .unwrap_or_else(|| "by default the roll axis".into())
    );

    h.push_str("<h2>Inputs</h2>\n");
    h.push_str(
        "<p>The tank kinematics at the start of each communication step. Any input left \
         unconnected stays 0; give velocities and accelerations consistent with the positions \
         (a position that moves unlike them is reported once as a warning).</p>\n",
    );
    table(&mut h, vars, Causality::Input, false);
    h.push_str("<h2>Outputs</h2>\n");
    h.push_str(
        "<p>Computed at the end of each step from the inputs at its start: they depend directly \
         on no input (no algebraic loop when a ship model closes force → motion → tank \
         input). In Initialization Mode they are the loads of the still-water initial state the \
         inputs and parameters place.</p>\n",
    );
    table(&mut h, vars, Causality::Output, false);
    h.push_str("<h2>Parameters</h2>\n");
    h.push_str(
        "<p>Fixed: set them before <code>fmi2ExitInitializationMode</code>. A parameter \
         outside its range, or an l0 that does not divide the tank size, is refused with \
         fmi2Error naming it.</p>\n",
    );
    table(&mut h, vars, Causality::Parameter, true);
    if !bundled.is_empty() {
        let names: Vec<String> = bundled
            .iter()
            .map(|n| format!("<code>{}</code>", escape(n)))
            .collect();
        let _ = writeln!(
            h,
            "<p>Scenes the parameter <code>scene</code> can name (<code>resources/scenes/</code>; \
             their probes must include the packaged scene's): {}.</p>",
            names.join(", ")
        );
    }

    h.push_str("<h2>Communication steps</h2>\n<ul>\n");
    let _ = writeln!(
        h,
        "<li>Default experiment: 0 to {} s with a step of 0.01 s. Any communication step size is \
         allowed and it may change from step to step \
         (<code>canHandleVariableCommunicationStepSize</code>).</li>",
        num(scene.time.end)
    );
    let _ = writeln!(
        h,
        "<li><code>fmi2DoStep(t, h)</code> moves the tank over the step as x(t + s) = x + v·s + \
         a·s²/2 (the same for y and θ) from the inputs set before it, and sub-steps the solver in \
         equal steps that end exactly on t + h: each at most <code>solver.dtMax</code> (default \
         {} s) and within the Courant limit {} l0/|u|, the acceleration and the pressure limit \
         (<code>solver.substeps</code> counts them). The inputs are not interpolated.</li>",
        num(scene.time.dt_max),
        num(scene.courant())
    );
    h.push_str(
        "<li>A step shorter than half the solver's previous sub-step (a remainder or an event \
         alignment) keeps the pressure field of that sub-step instead of solving for the sliver, \
         so the loads do not depend on how short a step is.</li>\n\
         <li>With <code>stopTimeDefined</code> in <code>fmi2SetupExperiment</code>, a step past \
         the stop time is refused with fmi2Error (a step ending on it up to round-off is \
         fine).</li>\n",
    );
    let _ = writeln!(
        h,
        "<li>Inputs are checked when set: NaN or infinite values, |tank.theta| above π/2, \
         |tank.vx|, |tank.vy| above {} m/s, |tank.omega| above {} rad/s and accelerations \
         above 1000 g are refused with fmi2Error.</li>",
        num(MAX_TANK_SPEED),
        num(MAX_ROLL_RATE)
    );
    h.push_str(
        "<li>If the solver diverges, the step returns fmi2Discard, the status \
         <code>fmi2Terminated</code> becomes true and <code>fmi2LastSuccessfulTime</code> is the \
         time of the last good state.</li>\n\
         <li>FMU state can be got, set (bit-exact) and serialized in every mode, including \
         before initialization (a warm start from a settled tank).</li>\n</ul>\n",
    );

    h.push_str("<h2>Platforms</h2>\n");
    let glibc = match glibc {
        Some(v) => format!(
            "the binary needs glibc {v} or newer (its newest versioned C-library symbol is \
             <code>GLIBC_{v}</code>)"
        ),
        None => "the glibc version the binary needs could not be read from it".into(),
    };
    let _ = writeln!(
        h,
        "<p><code>binaries/linux64/{MODEL_IDENTIFIER}.so</code>: Linux on x86-64; {glibc}. The \
         FMU carries no binary for Windows or macOS. The Rust code, the solver included, is \
         linked into it statically: it needs no library beyond those every glibc system has. \
         At <code>fmi2Instantiate</code> it checks that the resources were packaged with \
         it.</p>"
    );

    h.push_str("<h2>Licence</h2>\n");
    h.push_str(
        "<p>slosh is licensed under the MIT licence or the Apache License 2.0, at your option \
         (<code>documentation/licenses/license.txt</code>).</p>\n",
    );
    h.push_str("</body>\n</html>\n");
    h
}

/// `documentation/licenses/license.txt`.
pub fn license_txt() -> String {
    format!(
        "slosh {} (FMI 2.0 co-simulation FMU)\n\
         SPDX-License-Identifier: {}\n\n\
         slosh is dual-licensed: you may use it under the terms of the MIT licence or of the\n\
         Apache License, Version 2.0, at your option.\n\n\
         The binary in binaries/ also contains, linked statically, the Rust standard library\n\
         and the Rust crates slosh depends on (among them nalgebra, faer and rayon), each\n\
         under its own licence: MIT, Apache-2.0 or both, or another licence of the same kind;\n\
         the exact list is the dependency tree of the slosh-ffi crate.\n\n\
         The MIT licence:\n\n\
         Permission is hereby granted, free of charge, to any person obtaining a copy of this\n\
         software and associated documentation files (the \"Software\"), to deal in the Software\n\
         without restriction, including without limitation the rights to use, copy, modify,\n\
         merge, publish, distribute, sublicense, and/or sell copies of the Software, and to\n\
         permit persons to whom the Software is furnished to do so, subject to the following\n\
         conditions:\n\n\
         The above copyright notice and this permission notice shall be included in all copies\n\
         or substantial portions of the Software.\n\n\
         THE SOFTWARE IS PROVIDED \"AS IS\", WITHOUT WARRANTY OF ANY KIND, EXPRESS OR IMPLIED,\n\
         INCLUDING BUT NOT LIMITED TO THE WARRANTIES OF MERCHANTABILITY, FITNESS FOR A\n\
         PARTICULAR PURPOSE AND NONINFRINGEMENT. IN NO EVENT SHALL THE AUTHORS OR COPYRIGHT\n\
         HOLDERS BE LIABLE FOR ANY CLAIM, DAMAGES OR OTHER LIABILITY, WHETHER IN AN ACTION OF\n\
         CONTRACT, TORT OR OTHERWISE, ARISING FROM, OUT OF OR IN CONNECTION WITH THE SOFTWARE\n\
         OR THE USE OR OTHER DEALINGS IN THE SOFTWARE.\n",
        env!("CARGO_PKG_VERSION"),
        env!("CARGO_PKG_LICENSE"),
    )
}

/// The newest `GLIBC_x.y[.z]` version the ELF64 (little-endian) binary `elf` requires, read
/// from its version-needs section (`SHT_GNU_verneed`, what the dynamic loader checks when it
/// loads the library), e.g. `"2.17"`; None when it is not such a binary or needs no glibc
/// version.
pub fn glibc_requirement(elf: &[u8]) -> Option<String> {
    const SHT_GNU_VERNEED: u32 = 0x6fff_fffe;
    let u16_at = |o: usize| -> Option<u64> {
        Some(u16::from_le_bytes(elf.get(o..o + 2)?.try_into().ok()?) as u64)
    };
    let u32_at = |o: usize| -> Option<u64> {
        Some(u32::from_le_bytes(elf.get(o..o + 4)?.try_into().ok()?) as u64)
    };
    let u64_at =
        |o: usize| -> Option<u64> { Some(u64::from_le_bytes(elf.get(o..o + 8)?.try_into().ok()?)) };
    // ELF64 (class 2), little-endian (data 1).
    if elf.get(..4)? != b"\x7fELF" || elf.get(4)? != &2 || elf.get(5)? != &1 {
        return None;
    }
    let shoff = u64_at(0x28)? as usize;
    let shentsize = u16_at(0x3a)? as usize;
    let shnum = u16_at(0x3c)? as usize;
    let section = |i: usize| shoff.checked_add(i.checked_mul(shentsize)?);
    let mut best: Option<(Vec<u32>, String)> = None;
    for i in 0..shnum {
        let s = section(i)?;
        if u32_at(s + 4)? as u32 != SHT_GNU_VERNEED {
            continue;
        }
        let off = u64_at(s + 24)? as usize;
        let count = u32_at(s + 44)? as usize; // sh_info: number of Verneed entries
        let strtab = u64_at(section(u32_at(s + 40)? as usize)? + 24)? as usize;
        let name_at = |o: u64| -> Option<&str> {
            let start = strtab.checked_add(o as usize)?;
            let rest = elf.get(start..)?;
            std::str::from_utf8(&rest[..rest.iter().position(|&b| b == 0)?]).ok()
        };
        let mut need = off;
        for _ in 0..count {
            let cnt = u16_at(need + 2)? as usize;
            let mut aux = need.checked_add(u32_at(need + 8)? as usize)?;
            for _ in 0..cnt {
                if let Some(v) = name_at(u32_at(aux + 8)?).and_then(|n| n.strip_prefix("GLIBC_")) {
                    let parts: Option<Vec<u32>> = v.split('.').map(|p| p.parse().ok()).collect();
                    if let Some(parts) = parts {
                        if best.as_ref().is_none_or(|(b, _)| parts > *b) {
                            best = Some((parts, v.to_string()));
                        }
                    }
                }
                let next = u32_at(aux + 12)? as usize;
                if next == 0 {
                    break;
                }
                aux = aux.checked_add(next)?;
            }
            let next = u32_at(need + 12)? as usize;
            if next == 0 {
                break;
            }
            need = need.checked_add(next)?;
        }
    }
    best.map(|(_, v)| v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn glibc_requirement_of_this_test_binary_is_a_glibc_version() {
        let exe = std::fs::read(std::env::current_exe().unwrap()).unwrap();
        let v = glibc_requirement(&exe).expect("a glibc-linked test binary needs GLIBC_*");
        assert!(v.starts_with("2."), "{v}");
        assert_eq!(glibc_requirement(b"not an ELF file"), None);
        assert_eq!(
            glibc_requirement(&exe[..64]),
            None,
            "truncated: no panic, None"
        );
    }
}
