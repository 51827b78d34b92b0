//! The `modalgen` command line: parse arguments, call the library, print errors, exit code.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;

/// Generate modal damping filter banks from a design file.
#[derive(Parser, Debug)]
#[command(name = "modalgen", version, about)]
struct Cli {
    /// The design file (JSON, schema v1).
    design: PathBuf,
    /// Output directory; files go to <OUT>/<design name>/.
    #[arg(long, default_value = "generated")]
    out: PathBuf,
    /// Write the outputs even when the closed loop is unstable.
    #[arg(long)]
    allow_unstable: bool,
    /// Write nothing; fail if the files in <OUT>/<design name>/ differ from what this
    /// design generates (for CI: generated/ must be up to date).
    #[arg(long)]
    check: bool,
}

fn run(cli: &Cli) -> Result<(), modalgen::Error> {
    let design = modalgen::design::load(&cli.design)?;
    run_design(cli, design).map_err(|e| match e {
        // Design errors already name the file; the others get it here.
        modalgen::Error::Design(_) | modalgen::Error::Io { .. } => e,
        other => modalgen::Error::Io {
            path: cli.design.display().to_string(),
            message: other.to_string(),
        },
    })
}

fn run_design(cli: &Cli, design: modalgen::design::Design) -> Result<(), modalgen::Error> {
    let options = modalgen::Options {
        allow_unstable: cli.allow_unstable,
    };
    let generated = modalgen::generate(&design, options)?;
    let checks = modalgen::checks::run(&generated);
    let settling = modalgen::analysis::settling(&generated);
    let shown = cli.design.to_string_lossy().into_owned();
    let files = [
        (
            "coefficients.json",
            modalgen::emit::coefficients_json(&generated, &shown)?,
        ),
        (
            "report.md",
            modalgen::emit::report_markdown(&generated, &checks, Some(&settling), &shown),
        ),
    ];
    let dir = cli.out.join(&design.name);
    if cli.check {
        let stale = modalgen::output::stale_files(&dir, &files);
        if stale.is_empty() {
            println!("{}: up to date", dir.display());
            return Ok(());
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
    println!(
        "{}: {} modes, {} banks, closed-loop spectral radius {:.12}; {} ({} file(s) changed)",
        design.name,
        generated.modes.len(),
        generated.controller.banks.len(),
        generated.closed_loop_spectral_radius(),
        dir.display(),
        written.len()
    );
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
