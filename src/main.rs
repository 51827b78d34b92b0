//! The `modalgen` command line: parse arguments, call the library, print errors, exit code.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;

/// Generate modal damping filter banks from design files.
#[derive(Parser, Debug)]
#[command(name = "modalgen", version, about)]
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    let mut failed = false;
    for path in &cli.designs {
        match run_one(&cli, path) {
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
