//! Benchmark of one real-time controller step for `examples/designs/triple_xp.json` (a plain timing
//! harness: `cargo bench --bench step`), beside the budget of one sample period
//! (61.035 µs at 16384 Hz). Three implementations of the same arithmetic (bit-identical,
//! tests/emit_c.rs and tests/emit_rust.rs):
//! * the generator's model, `simulate::RtController::step_into`, in this process;
//! * the emitted C, compiled `cc -std=c99 -O2 -ffp-contract=off`, timed by a harness with
//!   `clock_gettime(CLOCK_MONOTONIC)`;
//! * the emitted `no_std` Rust, compiled `rustc -C opt-level=3`, timed with `Instant`.
//!
//! Each repetition runs one second of samples (fs steps of a seeded random input); the
//! figure is the median over repetitions of (elapsed / steps). The compilers must be on
//! PATH (`CC`, `RUSTC` override); a missing one is reported, not fatal.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use modalgen::simulate::{RtController, Stimulus};

const REPETITIONS: usize = 31;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn model_ns_per_step(g: &modalgen::Generated, y: &[f64]) -> f64 {
    let (ny, nu) = (g.controller.sensor_count, g.controller.actuator_count);
    let mut c = RtController::new(&g.controller);
    let mut u = vec![0.0; nu];
    let steps = y.len() / ny;
    let times = (0..REPETITIONS)
        .map(|_| {
            c.reset();
            let t = Instant::now();
            for yk in y.chunks_exact(ny) {
                c.step_into(std::hint::black_box(yk), &mut u);
                std::hint::black_box(&u);
            }
            t.elapsed().as_nanos() as f64 / steps as f64
        })
        .collect();
    median(times)
}

fn c_harness(name: &str, steps: usize) -> String {
    let upper = name.to_uppercase();
    format!(
        r#"#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "{name}.h"

static int cmp(const void *a, const void *b)
{{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}}

int main(int argc, char **argv)
{{
    static double y[{steps}][{upper}_N_SENSORS];
    double u[{upper}_N_ACTUATORS];
    double ns[{REPETITIONS}];
    volatile double sink = 0.0;
    {name}_state s;
    FILE *in;
    int r;
    unsigned int k, l;
    if (argc != 2 || (in = fopen(argv[1], "rb")) == NULL) return 2;
    if (fread(y, sizeof y[0], {steps}, in) != {steps}) return 3;
    fclose(in);
    for (r = 0; r < {REPETITIONS}; r++) {{
        struct timespec t0, t1;
        {name}_init(&s);
        clock_gettime(CLOCK_MONOTONIC, &t0);
        for (k = 0u; k < {steps}u; k++) {{
            {name}_step(&s, y[k], u);
            for (l = 0u; l < {upper}_N_ACTUATORS; l++) sink = u[l];
        }}
        clock_gettime(CLOCK_MONOTONIC, &t1);
        ns[r] = ((double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec)) / {steps}.0;
    }}
    (void)sink;
    qsort(ns, {REPETITIONS}, sizeof ns[0], cmp);
    printf("%.1f\n", ns[{REPETITIONS} / 2]);
    return 0;
}}
"#
    )
}

fn rust_harness(name: &str) -> String {
    format!(
        r#"use ctrl::{name}::{{Controller, N_SENSORS}};
use std::time::Instant;

fn main() {{
    let path = std::env::args().nth(1).expect("usage: harness INPUT");
    let bytes = std::fs::read(path).expect("read input");
    let y: Vec<[f64; N_SENSORS]> = bytes
        .chunks_exact(8 * N_SENSORS)
        .map(|s| {{
            let mut v = [0.0; N_SENSORS];
            for (x, b) in v.iter_mut().zip(s.chunks_exact(8)) {{
                *x = f64::from_ne_bytes(b.try_into().unwrap());
            }}
            v
        }})
        .collect();
    let mut c = Controller::new();
    let mut ns: Vec<f64> = (0..{REPETITIONS})
        .map(|_| {{
            c.reset();
            let t = Instant::now();
            for yk in &y {{
                std::hint::black_box(c.step(std::hint::black_box(yk)));
            }}
            t.elapsed().as_nanos() as f64 / y.len() as f64
        }})
        .collect();
    ns.sort_by(f64::total_cmp);
    println!("{{:.1}}", ns[ns.len() / 2]);
}}
"#
    )
}

/// Run a command; its stdout on success, or a message why not.
fn run(cmd: &mut Command) -> Result<String, String> {
    let out = cmd
        .output()
        .map_err(|e| format!("{:?}: {e}", cmd.get_program()))?;
    if !out.status.success() {
        return Err(format!(
            "{:?} failed: {}",
            cmd.get_program(),
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    Ok(String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn emitted_c(
    g: &modalgen::Generated,
    dir: &Path,
    input: &Path,
    steps: usize,
) -> Result<String, String> {
    let name = &g.design.name;
    let (h, c) = modalgen::emit::c::render_c(g, "examples/designs/triple_xp.json")
        .map_err(|e| e.to_string())?;
    std::fs::write(dir.join(format!("{name}.h")), h).map_err(|e| e.to_string())?;
    std::fs::write(dir.join(format!("{name}.c")), c).map_err(|e| e.to_string())?;
    std::fs::write(dir.join("bench.c"), c_harness(name, steps)).map_err(|e| e.to_string())?;
    let exe = dir.join("bench_c");
    run(
        Command::new(std::env::var("CC").unwrap_or_else(|_| "cc".into()))
            .args(["-std=c99", "-O2", "-ffp-contract=off", "-I"])
            .arg(dir)
            .arg(dir.join("bench.c"))
            .arg(dir.join(format!("{name}.c")))
            .arg("-o")
            .arg(&exe),
    )?;
    run(Command::new(&exe).arg(input))
}

fn emitted_rust(g: &modalgen::Generated, dir: &Path, input: &Path) -> Result<String, String> {
    let name = &g.design.name;
    let text = modalgen::emit::rust::render_rust(g, "examples/designs/triple_xp.json")
        .map_err(|e| e.to_string())?;
    std::fs::write(dir.join(format!("{name}.rs")), text).map_err(|e| e.to_string())?;
    std::fs::write(
        dir.join("lib.rs"),
        format!("#![no_std]\n#[path = \"{name}.rs\"]\npub mod {name};\n"),
    )
    .map_err(|e| e.to_string())?;
    std::fs::write(dir.join("bench.rs"), rust_harness(name)).map_err(|e| e.to_string())?;
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let lib = dir.join("libctrl.rlib");
    run(Command::new(&rustc)
        .args([
            "--edition",
            "2021",
            "--crate-type",
            "lib",
            "--crate-name",
            "ctrl",
        ])
        .args(["-C", "opt-level=3", "-o"])
        .arg(&lib)
        .arg(dir.join("lib.rs")))?;
    let exe = dir.join("bench_rust");
    run(Command::new(&rustc)
        .args(["--edition", "2021", "-C", "opt-level=3", "--extern"])
        .arg(format!("ctrl={}", lib.display()))
        .arg("-o")
        .arg(&exe)
        .arg(dir.join("bench.rs")))?;
    run(Command::new(&exe).arg(input))
}

fn main() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/designs/triple_xp.json"
    );
    let design = modalgen::design::load(Path::new(path)).expect("design");
    let g = modalgen::generate(&design, Default::default()).expect("generate");
    let fs = g.design.sample_rate_hz;
    let steps = fs as usize;
    let ny = g.controller.sensor_count;
    let y = Stimulus::Random { seed: 0x5eed_1234 }.samples(ny, steps);

    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("bench_step");
    std::fs::create_dir_all(&dir).expect("bench directory");
    let input = dir.join("random.bin");
    let bytes: Vec<u8> = y.iter().flat_map(|x| x.to_ne_bytes()).collect();
    std::fs::write(&input, bytes).expect("input file");

    let budget_ns = 1e9 / fs;
    let layout = modalgen::simulate::Layout::new(&g.controller);
    println!(
        "triple_xp controller step ({} banks, {} sections), median of {REPETITIONS} runs of \
         {steps} steps; budget {budget_ns:.0} ns at {fs} Hz:",
        layout.banks.len(),
        layout.section_count()
    );
    let row = |label: &str, ns: Result<f64, String>| match ns {
        Ok(ns) => println!(
            "  {label:<28} {ns:>8.1} ns/step  ({:.2} % of the budget)",
            100.0 * ns / budget_ns
        ),
        Err(e) => println!("  {label:<28} not measured: {e}"),
    };
    row("model (simulate.rs)", Ok(model_ns_per_step(&g, &y)));
    let parse = |r: Result<String, String>| {
        r.and_then(|s| s.parse::<f64>().map_err(|e| format!("{s:?}: {e}")))
    };
    row("emitted C (-O2)", parse(emitted_c(&g, &dir, &input, steps)));
    row(
        "emitted Rust (opt-level 3)",
        parse(emitted_rust(&g, &dir, &input)),
    );
}
