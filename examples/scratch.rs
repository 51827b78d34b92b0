fn main() {
    let path = std::env::args().nth(1).unwrap();
    let mut d = modalgen::design::load(std::path::Path::new(&path)).unwrap();
    let gains: Vec<f64> = std::env::args().skip(2).map(|s| s.parse().unwrap()).collect();
    for (m, g) in d.control.modes.iter_mut().zip(&gains) { m.gain = *g; }
    let g = modalgen::generate(&d, Default::default()).unwrap();
    let fs = d.sample_rate_hz;
    let mut v: Vec<(f64, f64)> = g.closed_loop_poles.iter().filter(|p| p.im >= 0.0).map(|p| (-p.norm().ln()*fs, p.arg()*fs/(2.0*std::f64::consts::PI))).collect();
    v.sort_by(|a,b| a.0.total_cmp(&b.0));
    v.dedup_by(|a,b| (a.0-b.0).abs()<1e-6 && (a.1-b.1).abs()<1e-6);
    for (s, f) in v.iter().take(14) { println!("decay {s:.4}/s  f {f:.4} Hz"); }
    let s = modalgen::analysis::settling(&g);
    println!("{:?}", s);
}
