//! The `modalgen` command line: parse arguments, call the library, print errors, exit code.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};

/// Generate modal damping filter banks from design files.
#[derive(Parser, Debug)]
#[command(
    name = "modalgen",
    version,
    about,
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true
)]
struct Command {
    #[command(subcommand)]
    tool: Option<Tool>,
    #[command(flatten)]
    generate: Cli,
}

#[derive(Subcommand, Debug)]
enum Tool {
    /// Merge a design's filter modules into an existing foton filter file: replaces only the
    /// modules the design owns, adds missing ones in sorted order, keeps every other byte,
    /// keeps a backup (PATH.bak) and writes atomically.
    Install {
        /// The design file.
        design: PathBuf,
        /// The site's foton filter file (e.g. chans/L1SUSMC1.txt).
        #[arg(long)]
        filter_file: PathBuf,
        /// Install even when the closed loop is unstable.
        #[arg(long)]
        allow_unstable: bool,
    },
    /// foton filter-file tools.
    Foton {
        #[command(subcommand)]
        tool: FotonTool,
    },
}

#[derive(Subcommand, Debug)]
enum FotonTool {
    /// Parse a filter file, check it against the RCG limits and recompute every zpk/gain
    /// DESIGN with modalgen's discretisation; exit 1 on a parse error or a section that does
    /// not match its DESIGN.
    Check {
        path: PathBuf,
        /// The model's sample rate, if the file's `# SAMPLING RATE` is to be checked.
        #[arg(long)]
        sample_rate_hz: Option<f64>,
        /// Relative tolerance of a match.
        #[arg(long, default_value_t = 1e-12)]
        tolerance: f64,
    },
}

#[derive(Args, Debug)]
struct Cli {
    /// Design files (JSON, schema v1).
    #[arg(required = true)]
    designs: Vec<PathBuf>,
    /// Output directory; each design's files go to <OUT>/<design name>/.
    #[arg(long, default_value = "generated")]
    out: PathBuf,
    /// Write the outputs even when the closed loop is unstable.
    #[arg(long)]
    allow_unstable: bool,
    /// Write nothing; fail if the files in <OUT>/<design name>/ differ from what each design
    /// generates (CI: generated/ must be up to date).
    #[arg(long)]
    check: bool,
}

/// Generate (or check) one design; errors that are not about the design file itself get the
/// file's name in front.
fn run_one(cli: &Cli, path: &Path) -> Result<String, modalgen::Error> {
    let design = modalgen::design::load(path)?;
    let shown = path.to_string_lossy().into_owned();
    let with_file = |e: modalgen::Error| match e {
        modalgen::Error::Design(_) | modalgen::Error::Io { .. } => e,
        other => modalgen::Error::Io {
            path: shown.clone(),
            message: other.to_string(),
        },
    };
    let options = modalgen::Options {
        allow_unstable: cli.allow_unstable,
    };
    let generated = modalgen::generate(&design, options).map_err(with_file)?;
    let checks = modalgen::checks::run(&generated);
    let settling = modalgen::analysis::settling(&generated);
    let files = modalgen::emit::render_all(&generated, &checks, Some(&settling), &shown)
        .map_err(with_file)?;
    let files: Vec<(&str, String)> = files.iter().map(|(n, c)| (n.as_str(), c.clone())).collect();
    let dir = cli.out.join(&design.name);
    if cli.check {
        let stale = modalgen::output::stale_files(&dir, &files);
        if stale.is_empty() {
            return Ok(format!("{}: up to date", dir.display()));
        }
        return Err(modalgen::Error::Io {
            path: dir.display().to_string(),
            message: format!(
                "stale or missing: {}; regenerate with `{}` and commit the result",
                stale.join(", "),
                modalgen::emit::regenerate_command(&shown)
            ),
        });
    }
    let written = modalgen::output::write_all(&dir, &files)?;
    Ok(format!(
        "{}: {} modes, {} banks, closed-loop spectral radius {:.12}; {} ({} file(s) changed)",
        design.name,
        generated.modes.len(),
        generated.controller.banks.len(),
        generated.closed_loop_spectral_radius(),
        dir.display(),
        written.len()
    ))
}

fn io_error(path: &Path, e: std::io::Error) -> modalgen::Error {
    modalgen::Error::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// `modalgen install`: generate, render our filter file, merge it into the site's file.
fn install(
    design_path: &Path,
    filter_file: &Path,
    allow_unstable: bool,
) -> Result<(), modalgen::Error> {
    let design = modalgen::design::load(design_path)?;
    let shown = design_path.to_string_lossy().into_owned();
    let generated =
        modalgen::generate(&design, modalgen::Options { allow_unstable }).map_err(|e| {
            modalgen::Error::Io {
                path: shown.clone(),
                message: e.to_string(),
            }
        })?;
    let ours = modalgen::foton::render(&generated, &shown)?;
    let existing = std::fs::read_to_string(filter_file).map_err(|e| io_error(filter_file, e))?;
    let (merged, changes) =
        modalgen::foton::install(&existing, &ours).map_err(|e| modalgen::Error::Io {
            path: filter_file.display().to_string(),
            message: e.to_string(),
        })?;
    for c in &changes {
        let delta = c
            .max_coefficient_change
            .map(|d| format!(", max coefficient change {d:.3e}"))
            .unwrap_or_default();
        println!("{}: {:?}{delta}", c.module, c.kind);
    }
    if merged == existing {
        println!("{}: unchanged", filter_file.display());
        return Ok(());
    }
    let dir = filter_file
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = filter_file
        .file_name()
        .and_then(|n| n.to_str())
        .ok_or_else(|| modalgen::Error::Io {
            path: filter_file.display().to_string(),
            message: "not a file name".into(),
        })?;
    let backup = format!("{name}.bak");
    // The backup first, then the merged file; both by temporary file + rename.
    modalgen::output::write_all(dir, &[(backup.as_str(), existing)])?;
    modalgen::output::write_all(dir, &[(name, merged)])?;
    println!(
        "{}: installed {} module(s); previous version in {}",
        filter_file.display(),
        changes.len(),
        dir.join(&backup).display()
    );
    Ok(())
}

/// `modalgen foton check`.
fn foton_check(
    path: &Path,
    sample_rate_hz: Option<f64>,
    tolerance: f64,
) -> Result<bool, modalgen::Error> {
    let text = std::fs::read_to_string(path).map_err(|e| io_error(path, e))?;
    let options = modalgen::foton::CheckOptions {
        expected_sample_rate_hz: sample_rate_hz,
        tolerance,
    };
    let report = modalgen::foton::check(&text, &options).map_err(|e| modalgen::Error::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    print!("{}", report.summary());
    let mismatched = report.sections.iter().any(|s| match &s.outcome {
        modalgen::foton::SectionOutcome::Compared(_, d) => !d.matches(tolerance),
        _ => false,
    });
    Ok(!mismatched)
}

fn main() -> ExitCode {
    let command = Command::parse();
    let result = match &command.tool {
        Some(Tool::Install {
            design,
            filter_file,
            allow_unstable,
        }) => install(design, filter_file, *allow_unstable).map(|()| true),
        Some(Tool::Foton {
            tool:
                FotonTool::Check {
                    path,
                    sample_rate_hz,
                    tolerance,
                },
        }) => foton_check(path, *sample_rate_hz, *tolerance),
        None => return generate_all(&command.generate),
    };
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn generate_all(cli: &Cli) -> ExitCode {
    let mut failed = false;
    for path in &cli.designs {
        match run_one(cli, path) {
            Ok(line) => println!("{line}"),
            Err(e) => {
                eprintln!("error: {e}");
                failed = true;
            }
        }
    }
    if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}
