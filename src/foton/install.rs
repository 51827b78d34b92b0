//! Merge generated modules into an existing filter file (`modalgen install`).
//!
//! Rules:
//! 1. Both files must state a `# SAMPLING RATE`, and the same one: the RCG cannot detect a
//!    file designed for another rate (foton-format.md §1.2), so a mismatch is refused.
//! 2. A module of `ours` replaces the block of the same name in `existing` (banner to the
//!    next banner, or to the end of the file for the last block), byte for byte; a module
//!    `existing` lacks is inserted before the first block whose name sorts after it (byte
//!    order, as foton sorts), and its name is added to the `# MODULES` list at its sorted
//!    place. The list is then rewritten with foton's wrapping (§1.3); it is left alone when
//!    no name is added.
//! 3. Nothing else changes: every other element is written back from the parsed file, which
//!    reproduces its bytes (parse → write is the identity).
//! 4. Refused, with nothing changed: a module of `ours` that has two blocks in `existing`,
//!    or coefficient or DESIGN lines outside its own block (they would survive the
//!    replacement and still be applied by the RCG or foton); several separate `# MODULES`
//!    groups, or none, when a name must be added.
//! 5. Installing the same file twice changes nothing the second time: every module is then
//!    `Unchanged` and the output equals the input.

use super::error::FotonError;
use super::model::{FilterFile, Item, ModuleBlock, write, write_block};
use super::parse::parse;

/// What [`install`] did to one module.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ChangeKind {
    Added,
    Replaced,
    Unchanged,
}

/// One module of the generated file and what installing it changed.
#[derive(Clone, Debug, PartialEq)]
pub struct ModuleChange {
    pub module: String,
    pub kind: ChangeKind,
    /// Largest relative change `|old − new| / max(|old|, |new|)` of a gain or coefficient,
    /// section by section (index to index, row to row; a section or row present on one side
    /// only counts as a change of 1). Relative, because estimator gains are ~1e-10 while
    /// a1, a2 are ~1. `None` for an added module; 0 when only comments or DESIGN lines changed.
    pub max_relative_change: Option<f64>,
}

/// Install the modules of `ours` (a file from [`super::render()`]) into `existing`: returns
/// the new text of the filter file and one [`ModuleChange`] per module of `ours`, in the
/// order of `ours`. See the module documentation for the rules.
pub fn install(existing: &str, ours: &str) -> Result<(String, Vec<ModuleChange>), FotonError> {
    let within = |which: &'static str| {
        move |e: FotonError| FotonError::In {
            which,
            source: Box::new(e),
        }
    };
    let mut file = parse(existing).map_err(within("the filter file"))?;
    let ours = parse(ours).map_err(within("the generated file"))?;
    let existing_hz = file.sample_rate_hz().ok_or(FotonError::NoSampleRate {
        which: "the filter file",
    })?;
    let ours_hz = ours.sample_rate_hz().ok_or(FotonError::NoSampleRate {
        which: "the generated file",
    })?;
    if existing_hz != ours_hz {
        return Err(FotonError::SampleRateMismatch {
            existing_hz,
            ours_hz,
        });
    }
    for block in &ours.modules {
        check_owned(&ours, &block.name).map_err(within("the generated file"))?;
        check_owned(&file, &block.name)?;
    }

    let mut changes = Vec::new();
    let mut added_names = Vec::new();
    for block in &ours.modules {
        let name = &block.name;
        match file.modules.iter().position(|m| &m.name == name) {
            Some(at) => {
                let old = &file.modules[at];
                let (kind, change) = if write_block(old) == write_block(block) {
                    (ChangeKind::Unchanged, 0.0)
                } else {
                    (ChangeKind::Replaced, coefficient_change(old, block))
                };
                changes.push(ModuleChange {
                    module: name.clone(),
                    kind,
                    max_relative_change: Some(change),
                });
                if kind == ChangeKind::Replaced {
                    file.modules[at] = block.clone();
                }
            }
            None => {
                let at = file
                    .modules
                    .iter()
                    .position(|m| m.name.as_bytes() > name.as_bytes())
                    .unwrap_or(file.modules.len());
                file.modules.insert(at, block.clone());
                changes.push(ModuleChange {
                    module: name.clone(),
                    kind: ChangeKind::Added,
                    max_relative_change: None,
                });
            }
        }
        if !file.listed_modules().contains(&name.as_str()) {
            added_names.push(name.clone());
        }
    }
    if !added_names.is_empty() {
        add_to_modules_list(&mut file, &added_names)?;
    }
    Ok((write(&file), changes))
}

/// Refuse when `module` has several blocks or lines outside its own block in `file`.
fn check_owned(file: &FilterFile, module: &str) -> Result<(), FotonError> {
    let lines: Vec<usize> = file
        .modules
        .iter()
        .filter(|m| m.name == module)
        .map(|m| m.line)
        .collect();
    if lines.len() > 1 {
        return Err(FotonError::DuplicateBlock {
            module: module.to_string(),
            count: lines.len(),
            lines,
        });
    }
    for (block, item) in file.items() {
        let (what, line, owner) = match item {
            Item::Section(s) => ("a coefficient line", s.line, &s.module),
            Item::Design(d) => ("a DESIGN line", d.line, &d.module),
            _ => continue,
        };
        if owner == module && block != Some(module) {
            return Err(FotonError::StrayModuleLine {
                module: module.to_string(),
                what,
                line,
                place: match block {
                    Some(b) => format!("in the block of {b}"),
                    None => "before the first module block".to_string(),
                },
            });
        }
    }
    Ok(())
}

/// Insert `names` into the single `# MODULES` list, each before the first name that sorts
/// after it, and let the writer wrap the list as foton does.
fn add_to_modules_list(file: &mut FilterFile, names: &[String]) -> Result<(), FotonError> {
    let lists: Vec<usize> = file
        .items()
        .filter_map(|(_, i)| match i {
            Item::Modules(m) => Some(m.line),
            _ => None,
        })
        .collect();
    if lists.len() > 1 {
        return Err(FotonError::SeveralModulesLists {
            count: lists.len(),
            first_line: lists[0],
        });
    }
    let list = file
        .header
        .iter_mut()
        .chain(file.modules.iter_mut().flat_map(|m| m.items.iter_mut()))
        .find_map(|i| match i {
            Item::Modules(m) => Some(m),
            _ => None,
        })
        .ok_or(FotonError::NoModulesList)?;
    for name in names {
        let at = list
            .names
            .iter()
            .position(|n| n.as_bytes() > name.as_bytes())
            .unwrap_or(list.names.len());
        list.names.insert(at, name.clone());
    }
    list.verbatim = None;
    Ok(())
}

/// Relative change of one value: `|x − y| / max(|x|, |y|)`, 0 when both are 0.
fn relative_change(x: f64, y: f64) -> f64 {
    let scale = x.abs().max(y.abs());
    if scale == 0.0 {
        0.0
    } else {
        (x - y).abs() / scale
    }
}

/// Largest relative gain or coefficient change between two blocks, section by section (see
/// [`ModuleChange::max_relative_change`]).
fn coefficient_change(old: &ModuleBlock, new: &ModuleBlock) -> f64 {
    let sections = |b: &ModuleBlock| {
        let mut v: Vec<(u8, f64, Vec<[f64; 4]>)> = b
            .items
            .iter()
            .filter_map(|i| match i {
                Item::Section(s) => Some((
                    s.index,
                    s.gain,
                    s.rows.iter().map(|r| [r.a1, r.a2, r.b1, r.b2]).collect(),
                )),
                _ => None,
            })
            .collect();
        v.sort_by_key(|s| s.0);
        v
    };
    let (a, b) = (sections(old), sections(new));
    let mut worst: f64 = 0.0;
    for index in 0..10u8 {
        let x = a.iter().find(|s| s.0 == index);
        let y = b.iter().find(|s| s.0 == index);
        let (gx, gy) = (x.map_or(0.0, |s| s.1), y.map_or(0.0, |s| s.1));
        if x.is_some() || y.is_some() {
            worst = worst.max(relative_change(gx, gy));
        }
        let rows_x = x.map_or(&[][..], |s| &s.2[..]);
        let rows_y = y.map_or(&[][..], |s| &s.2[..]);
        for k in 0..rows_x.len().max(rows_y.len()) {
            match (rows_x.get(k), rows_y.get(k)) {
                (Some(rx), Some(ry)) => {
                    for j in 0..4 {
                        worst = worst.max(relative_change(rx[j], ry[j]));
                    }
                }
                _ => worst = worst.max(1.0),
            }
        }
    }
    worst
}
