//! The filter-module names of a design's banks, known from the design alone. The pipeline
//! names its banks with these functions, and validation ([`check`]) refuses, before any
//! model is built, a design whose names would collide or exceed foton's limit, naming the
//! field that sets the offending name.

use super::{Design, DesignError};
use crate::foton::MAX_MODULE_NAME_CHARS;

/// Estimator bank of mode `mode` (0-based) fed by sensor `input`, or by actuator `input`'s
/// drive when `drive`.
pub fn estimator(prefix: &str, mode: usize, input: &str, drive: bool) -> String {
    let infix = if drive { "DRV_" } else { "" };
    format!("{prefix}_EST_MODE{}_{infix}{input}", mode + 1)
}

/// Modal controller bank of mode `mode` (0-based).
pub fn controller(prefix: &str, mode: usize) -> String {
    format!("{prefix}_CTRL_MODE{}", mode + 1)
}

/// Classic baseline bank from sensor `sensor` to actuator `actuator`.
pub fn classic(prefix: &str, sensor: &str, actuator: &str) -> String {
    format!("{prefix}_CLASSIC_{sensor}_{actuator}")
}

/// Every bank name of `d`, in the pipeline's order, with the field whose value ends it
/// (what to shorten or rename).
fn all(d: &Design) -> Vec<(String, String)> {
    let prefix = &d.output.module_prefix;
    let modes = d.control.modes.len();
    let mut names = Vec::new();
    for i in 0..modes {
        for (j, s) in d.sensors.iter().enumerate() {
            names.push((
                estimator(prefix, i, &s.name, false),
                format!("sensors[{j}].name"),
            ));
        }
        for (l, a) in d.actuators.iter().enumerate() {
            names.push((
                estimator(prefix, i, &a.name, true),
                format!("actuators[{l}].name"),
            ));
        }
    }
    for i in 0..modes {
        names.push((controller(prefix, i), "output.module_prefix".to_string()));
    }
    for (k, c) in d.classic.iter().enumerate() {
        let (s, a) = (&d.sensors[c.sensor].name, &d.actuators[c.actuator].name);
        names.push((classic(prefix, s, a), format!("classic[{k}]")));
    }
    names
}

/// Every bank name unique and at most [`MAX_MODULE_NAME_CHARS`] characters (RCG's limit).
pub(super) fn check(d: &Design, file: &str) -> Result<(), DesignError> {
    let names = all(d);
    for (name, field) in &names {
        if name.len() > MAX_MODULE_NAME_CHARS {
            return Err(DesignError::value(
                file,
                field.clone(),
                format!(
                    "makes the bank name {name} of {} characters; RCG module names are limited \
                     to {MAX_MODULE_NAME_CHARS}: shorten output.module_prefix or the \
                     sensor/actuator names",
                    name.len()
                ),
            ));
        }
    }
    let mut sorted: Vec<&(String, String)> = names.iter().collect();
    sorted.sort_by(|a, b| a.0.cmp(&b.0));
    if let Some(w) = sorted.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(DesignError::value(
            file,
            w[1].1.clone(),
            format!(
                "two banks would both be named {} (from {} and {}): rename a sensor or \
                 actuator (a sensor named `DRV_<actuator>` collides with that actuator's drive \
                 bank) or remove a duplicate classic entry",
                w[0].0, w[0].1, w[1].1
            ),
        ));
    }
    Ok(())
}
