//! `modelDescription.xml`, generated from the variable table ([`super::vars`]). Element
//! order follows the FMI 2.0 schema: CoSimulation, UnitDefinitions, LogCategories,
//! DefaultExperiment, ModelVariables, ModelStructure.

use super::vars::{Causality, Slot, Start, Var, VarType, UNITS};
use super::{LOG_CATEGORIES, MODEL_IDENTIFIER};
use slosh::scene::Scene;
use std::fmt::Write;

pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c if (c as u32) < 0x20 && c != '\t' && c != '\n' => o.push(' '),
            c => o.push(c),
        }
    }
    o
}

fn real(v: f64) -> String {
    // Rust's shortest round-trip form is a valid xs:double ("0.006", "1", "1e-7").
    format!("{v:?}").trim_end_matches(".0").to_string()
}

/// `seconds` since 1970-01-01T00:00:00Z as an xs:dateTime in UTC (`2023-11-14T22:13:20Z`).
pub fn date_time_utc(seconds: i64) -> String {
    let (days, rem) = (seconds.div_euclid(86_400), seconds.rem_euclid(86_400));
    // Days to the proleptic Gregorian date (H. Hinnant's civil_from_days).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + (m <= 2) as i64;
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// The parameters the simulation is built from: the initial unknowns depend on them (the
/// Rerun parameters only choose where the run is recorded).
fn shapes_simulation(slot: &Slot) -> bool {
    matches!(
        slot,
        Slot::Scene | Slot::L0 | Slot::Variant | Slot::Frame | Slot::Breadth | Slot::Threads
    )
}

/// The XML for an FMU whose packaged scene is `scene`, with `guid`; `generated` is the
/// `generationDateAndTime` (omitted when None: a build is reproducible only with a fixed
/// date, see `slosh fmu build` and SOURCE_DATE_EPOCH).
pub fn model_description(
    scene: &Scene,
    vars: &[Var],
    guid: &str,
    generated: Option<&str>,
) -> String {
    let mut x = String::new();
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let date = generated
        .map(|d| format!(r#" generationDateAndTime="{}""#, escape(d)))
        .unwrap_or_default();
    let _ = writeln!(
        x,
        r#"<fmiModelDescription fmiVersion="2.0" modelName="slosh" guid="{guid}" description="{}" author="slosh" version="{}" generationTool="slosh {}"{date} variableNamingConvention="structured" numberOfEventIndicators="0">"#,
        escape(&format!(
            "2D MPS sloshing tank (CMPS-HS, SL-SV / HL-HV), packaged scene `{}`: {}",
            scene.name, scene.description
        )),
        env!("CARGO_PKG_VERSION"),
        env!("CARGO_PKG_VERSION"),
    );
    let _ = writeln!(
        x,
        r#"  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>"#
    );
    x.push_str("  <UnitDefinitions>\n");
    for (name, [kg, m, s, rad]) in UNITS {
        let mut attrs = String::new();
        for (k, e) in [("kg", kg), ("m", m), ("s", s), ("rad", rad)] {
            if *e != 0 {
                let _ = write!(attrs, r#" {k}="{e}""#);
            }
        }
        let _ = writeln!(
            x,
            r#"    <Unit name="{}"><BaseUnit{attrs}/></Unit>"#,
            escape(name)
        );
    }
    x.push_str("  </UnitDefinitions>\n  <LogCategories>\n");
    for (name, desc) in LOG_CATEGORIES {
        let _ = writeln!(
            x,
            r#"    <Category name="{name}" description="{}"/>"#,
            escape(desc)
        );
    }
    x.push_str("  </LogCategories>\n");
    let _ = writeln!(
        x,
        r#"  <DefaultExperiment startTime="0" stopTime="{}" stepSize="0.01"/>"#,
        real(scene.time.end)
    );
    x.push_str("  <ModelVariables>\n");
    for (i, v) in vars.iter().enumerate() {
        let mut attrs = format!(
            r#"name="{}" valueReference="{}" description="{}" causality="{}" variability="{}""#,
            escape(&v.name),
            v.vr,
            escape(&v.description),
            v.causality.as_str(),
            v.variability.as_str()
        );
        if v.causality == Causality::Parameter {
            attrs.push_str(r#" initial="exact""#);
        }
        let mut inner = String::new();
        if let Some(s) = &v.start {
            match s {
                Start::Real(r) => {
                    let _ = write!(inner, r#" start="{}""#, real(*r));
                }
                Start::Integer(n) => {
                    let _ = write!(inner, r#" start="{n}""#);
                }
                Start::String(t) => {
                    let _ = write!(inner, r#" start="{}""#, escape(t));
                }
            }
        }
        if let Some(u) = v.unit {
            let _ = write!(inner, r#" unit="{}""#, escape(u));
        }
        for (key, bound) in [("min", v.min), ("max", v.max)] {
            if let Some(b) = bound {
                let text = match v.ty {
                    VarType::Integer => format!("{}", b as i64),
                    _ => real(b),
                };
                let _ = write!(inner, r#" {key}="{text}""#);
            }
        }
        let tag = match v.ty {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::String => "String",
        };
        let _ = writeln!(
            x,
            "    <!-- index {} -->\n    <ScalarVariable {attrs}><{tag}{inner}/></ScalarVariable>",
            i + 1
        );
    }
    x.push_str("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n");
    let outputs: Vec<usize> = vars
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(i, _)| i + 1)
        .collect();
    // The outputs are computed at the end of each step from the inputs at its start: an
    // input set between steps changes no output until the next fmi2DoStep (measured in
    // crates/slosh-cli/tests/fmu_rust_host.rs), so they depend directly on no input.
    for i in &outputs {
        let _ = writeln!(x, r#"      <Unknown index="{i}" dependencies=""/>"#);
    }
    // FMI 2.0 §2.2.8: InitialUnknowns lists every output with initial calculated (all of
    // ours) and may name the knowns of Initialization Mode they depend on: inputs and
    // initial="exact" parameters. The initial outputs are the loads of the initial state,
    // built from the parameters and placed by the tank inputs (all of them: the tank's
    // position, velocity and acceleration set the starting walls and fluid).
    let knowns: Vec<String> = vars
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Input || shapes_simulation(&v.slot))
        .map(|(i, _)| (i + 1).to_string())
        .collect();
    let knowns = knowns.join(" ");
    x.push_str("    </Outputs>\n    <InitialUnknowns>\n");
    for i in &outputs {
        let _ = writeln!(x, r#"      <Unknown index="{i}" dependencies="{knowns}"/>"#);
    }
    x.push_str("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n");
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn date_time_utc_matches_known_instants() {
        // Reference values from `date -u -d @N +%Y-%m-%dT%H:%M:%SZ`.
        assert_eq!(date_time_utc(0), "1970-01-01T00:00:00Z");
        assert_eq!(date_time_utc(951_825_600), "2000-02-29T12:00:00Z");
        assert_eq!(date_time_utc(1_700_000_000), "2023-11-14T22:13:20Z");
        assert_eq!(date_time_utc(4_107_542_399), "2100-02-28T23:59:59Z");
        assert_eq!(date_time_utc(-1), "1969-12-31T23:59:59Z");
    }
}
