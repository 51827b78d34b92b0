//! The README table of fixed-point step errors: every bank of a design, 16, 24 and 32-bit
//! coefficients, direct form II against the offset biquad form (`modalgen::fixed`).
//!
//! `cargo run --release --example fixed_point_table -- examples/designs/triple_xp.json`
//! prints the markdown pasted into README.md ("Fixed point"), and the time it took.

fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "examples/designs/triple_xp.json".into());
    let design = match modalgen::design::load(std::path::Path::new(&path)) {
        Ok(d) => d,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    };
    let g = match modalgen::generate(&design, Default::default()) {
        Ok(g) => g,
        Err(e) => {
            eprintln!("error: {path}: {e}");
            std::process::exit(1);
        }
    };
    let cfg = modalgen::fixed::FixedConfig::from_design(&g.design);
    let t0 = std::time::Instant::now();
    let table = modalgen::emit::fixed_report::comparison_table(&g, &cfg, &[16, 24, 32]);
    println!(
        "Step error max|y_fixed − y_f64| / max|y_f64| of every bank of {}, a step of {} of \
         full scale, ≥ 5 time constants; ✗: misses the tolerance {:e}.\n",
        g.design.name, cfg.step_fraction, cfg.step_tolerance
    );
    print!("{table}");
    eprintln!("{:.2} s", t0.elapsed().as_secs_f64());
}
