//! `modelDescription.xml`, generated from the variable table ([`super::vars`]). Element
//! order follows the FMI 2.0 schema: CoSimulation, UnitDefinitions, LogCategories,
//! DefaultExperiment, ModelVariables, ModelStructure.

use super::vars::{Causality, Start, Var, VarType, UNITS};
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

/// The XML for an FMU whose packaged scene is `scene`, with `guid`.
pub fn model_description(scene: &Scene, vars: &[Var], guid: &str) -> String {
    let mut x = String::new();
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<fmiModelDescription fmiVersion="2.0" modelName="slosh" guid="{guid}" description="{}" author="slosh" version="{}" generationTool="slosh {}" variableNamingConvention="structured" numberOfEventIndicators="0">"#,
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
    for i in &outputs {
        let _ = writeln!(x, r#"      <Unknown index="{i}"/>"#);
    }
    x.push_str("    </Outputs>\n    <InitialUnknowns>\n");
    for i in &outputs {
        let _ = writeln!(x, r#"      <Unknown index="{i}"/>"#);
    }
    x.push_str("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n");
    x
}
