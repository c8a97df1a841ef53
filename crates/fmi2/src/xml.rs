//! `modelDescription.xml` of a co-simulation FMU, written from a table of variables. Element
//! order follows the FMI 2.0 schema: CoSimulation, UnitDefinitions, LogCategories,
//! DefaultExperiment, ModelVariables, ModelStructure. The binary dispatches fmi2Get*/Set*
//! through the same table, so the two cannot disagree.

use std::fmt::Write;

/// The type of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarType {
    /// fmi2Real.
    Real,
    /// fmi2Integer.
    Integer,
    /// fmi2Boolean.
    Boolean,
    /// fmi2String.
    String,
}

impl VarType {
    /// The XML element name.
    pub fn tag(self) -> &'static str {
        match self {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::Boolean => "Boolean",
            VarType::String => "String",
        }
    }
}

/// The causality of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// Set before initialization ends (`initial="exact"`).
    Parameter,
    /// Set by the host between steps.
    Input,
    /// Computed by the model.
    Output,
}

impl Causality {
    /// The attribute value.
    pub fn as_str(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::Input => "input",
            Causality::Output => "output",
        }
    }
}

/// The variability of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    /// Fixed after initialization.
    Fixed,
    /// Changes at communication points only.
    Discrete,
    /// Changes continuously.
    Continuous,
}

impl Variability {
    /// The attribute value.
    pub fn as_str(self) -> &'static str {
        match self {
            Variability::Fixed => "fixed",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

/// A start value as written to the XML and used by the binary after instantiation/reset.
#[derive(Debug, Clone, PartialEq)]
pub enum Start {
    /// Of a Real.
    Real(f64),
    /// Of an Integer.
    Integer(i32),
    /// Of a Boolean.
    Boolean(bool),
    /// Of a String.
    String(String),
}

/// One `<ScalarVariable>`.
#[derive(Debug, Clone, PartialEq)]
pub struct ScalarVariable {
    /// Name.
    pub name: String,
    /// Value reference.
    pub vr: u32,
    /// Type.
    pub ty: VarType,
    /// Causality.
    pub causality: Causality,
    /// Variability.
    pub variability: Variability,
    /// Start value (parameters and inputs; outputs are calculated and have none).
    pub start: Option<Start>,
    /// Unit, one of the description's units.
    pub unit: Option<String>,
    /// What it is.
    pub description: String,
    /// Declared `min` (inclusive).
    pub min: Option<f64>,
    /// Declared `max` (inclusive).
    pub max: Option<f64>,
}

/// What the model description says besides its variables.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelDescription<'a> {
    /// `modelName`.
    pub model_name: &'a str,
    /// `description`.
    pub description: &'a str,
    /// `version` of the model.
    pub version: &'a str,
    /// `generationTool`.
    pub generation_tool: &'a str,
    /// `modelIdentifier`: the binary is `binaries/linux64/<identifier>.so`.
    pub identifier: &'a str,
    /// `guid`.
    pub guid: &'a str,
    /// `generationDateAndTime`, omitted when None (a build is reproducible only with a
    /// fixed date).
    pub generated: Option<&'a str>,
    /// Units with their SI base-unit exponents (kg, m, s, rad).
    pub units: &'a [(&'a str, [i32; 4])],
    /// Log categories (name, description).
    pub log_categories: &'a [(&'a str, &'a str)],
    /// `DefaultExperiment` stop time and step size [s].
    pub stop_time: f64,
    /// `DefaultExperiment` step size [s].
    pub step_size: f64,
    /// Whether the model can get, set and serialize its state.
    pub can_handle_state: bool,
    /// The variables (index i + 1 in the XML).
    pub variables: &'a [ScalarVariable],
    /// The 1-based indices of the knowns every initial unknown depends on.
    pub initial_knowns: &'a [usize],
}

/// XML-escapes `s` (control characters other than tab and newline become spaces).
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

/// A Real as an xs:double in Rust's shortest round-trip form ("0.006", "1", "1e-7").
pub fn real(v: f64) -> String {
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

impl ModelDescription<'_> {
    /// The XML text. Outputs are declared as depending directly on no input (a model whose
    /// outputs are computed at the end of a step from the inputs at its start) and every
    /// initial unknown on [`ModelDescription::initial_knowns`].
    pub fn to_xml(&self) -> String {
        let mut x = String::new();
        let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
        let date = self
            .generated
            .map(|d| format!(r#" generationDateAndTime="{}""#, escape(d)))
            .unwrap_or_default();
        let _ = writeln!(
            x,
            r#"<fmiModelDescription fmiVersion="2.0" modelName="{}" guid="{}" description="{}" author="slosh" version="{}" generationTool="{}"{date} variableNamingConvention="structured" numberOfEventIndicators="0">"#,
            escape(self.model_name),
            escape(self.guid),
            escape(self.description),
            escape(self.version),
            escape(self.generation_tool),
        );
        let state = self.can_handle_state;
        let _ = writeln!(
            x,
            r#"  <CoSimulation modelIdentifier="{}" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="{state}" canSerializeFMUstate="{state}" providesDirectionalDerivative="false"/>"#,
            escape(self.identifier)
        );
        x.push_str("  <UnitDefinitions>\n");
        for (name, [kg, m, s, rad]) in self.units {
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
        for (name, desc) in self.log_categories {
            let _ = writeln!(
                x,
                r#"    <Category name="{}" description="{}"/>"#,
                escape(name),
                escape(desc)
            );
        }
        x.push_str("  </LogCategories>\n");
        let _ = writeln!(
            x,
            r#"  <DefaultExperiment startTime="0" stopTime="{}" stepSize="{}"/>"#,
            real(self.stop_time),
            real(self.step_size)
        );
        x.push_str("  <ModelVariables>\n");
        for (i, v) in self.variables.iter().enumerate() {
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
                let text = match s {
                    Start::Real(r) => real(*r),
                    Start::Integer(n) => n.to_string(),
                    Start::Boolean(b) => b.to_string(),
                    Start::String(t) => escape(t),
                };
                let _ = write!(inner, r#" start="{text}""#);
            }
            if let Some(u) = &v.unit {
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
            let _ = writeln!(
                x,
                "    <!-- index {} -->\n    <ScalarVariable {attrs}><{}{inner}/></ScalarVariable>",
                i + 1,
                v.ty.tag()
            );
        }
        x.push_str("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n");
        let outputs: Vec<usize> = self
            .variables
            .iter()
            .enumerate()
            .filter(|(_, v)| v.causality == Causality::Output)
            .map(|(i, _)| i + 1)
            .collect();
        for i in &outputs {
            let _ = writeln!(x, r#"      <Unknown index="{i}" dependencies=""/>"#);
        }
        // FMI 2.0 §2.2.8: InitialUnknowns lists every output with initial calculated (all
        // outputs here) and may name the knowns of Initialization Mode they depend on.
        let knowns: Vec<String> = self.initial_knowns.iter().map(|i| i.to_string()).collect();
        let knowns = knowns.join(" ");
        x.push_str("    </Outputs>\n    <InitialUnknowns>\n");
        for i in &outputs {
            let _ = writeln!(x, r#"      <Unknown index="{i}" dependencies="{knowns}"/>"#);
        }
        x.push_str("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n");
        x
    }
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

    #[test]
    fn reals_and_text_are_written_as_xml_reads_them() {
        assert_eq!(real(1.0), "1");
        assert_eq!(real(0.006), "0.006");
        assert_eq!(real(1e-7), "1e-7");
        assert_eq!(escape("a<b & \"c\"\u{1}"), "a&lt;b &amp; &quot;c&quot; ");
    }
}
