//! SVG plots (plotters, SVG back end only: pure Rust, byte-deterministic output).
//!
//! * `noise_budget.svg`: noise at the target (paper Fig. 21): modal and classic totals, the
//!   sensor and seismic contributions, log–log;
//! * `mode_transmission.svg`: per-mode contributions to the sensor-noise transmission
//!   (paper Fig. 10–11), one series per mode and sensor;
//! * `impulse_responses.svg`: impulse responses per mode and of the target (paper
//!   Fig. 12/18), normalised, with the 10 % band and the 10 s mark;
//! * `montecarlo_poles.svg`: Monte-Carlo pole map (paper Fig. 17) as damping rate −Re s
//!   against frequency Im s / 2π (s = fs ln z), with the stability boundary, nominal and
//!   perturbed, the growing poles of unstable trials highlighted;
//! * `bode_controllers.svg`, `bode_estimator.svg`: Bode plots (magnitude and phase) of the
//!   emitted banks (`Cascade::response`, the SOS as the front end runs them): the modal
//!   controllers and classic filters, and the estimator banks;
//! * `sweep_noise.svg`, `sweep_settling.svg` (`sweep_maps`, from a `sweep::Sweep`): paper
//!   Fig. 19 (sensor noise at the target at 20 Hz against R2, one line per R1) and Fig. 20
//!   (worst settling time against R1, one line per R2, with the 10 s requirement).
//!
//! * `engage.svg`, `saturation.svg`, `trip.svg` (`engage_plots`, from
//!   `engage::EngageAnalysis`): target and drives against time in the engage, saturation
//!   and trip runs.
//!
//! Every plot is byte-deterministic: the SVG back end writes integer pixel coordinates, and
//! the data come from sequential computations (Monte-Carlo sums in trial order).

use num_complex::Complex64;
use plotters::prelude::*;

use super::closed_loop;
use super::noise;
use crate::Error;
use crate::pipeline::Generated;
use legend::{COLOURS, Dash, Entry, Key, LineStyle, MARK, draw_line, with_legend};

mod grid;
mod legend;

fn plot_err<E: std::fmt::Debug>(e: E) -> Error {
    Error::Stage {
        stage: "plots",
        message: format!("{e:?}"),
    }
}

const NOTHING_TO_PLOT: &str = "nothing to plot";

/// A chart with no drawable point (e.g. every bank response identically 0 for a design whose
/// gains are all 0, or no Monte-Carlo pole near z = 1): [`plots`] leaves such a file out.
fn nothing_to_plot() -> Error {
    Error::Stage {
        stage: "plots",
        message: NOTHING_TO_PLOT.into(),
    }
}

fn is_nothing_to_plot(e: &Error) -> bool {
    matches!(e, Error::Stage { stage: "plots", message } if message == NOTHING_TO_PLOT)
}

/// Bounding box `(x0, x1, y0, y1)` of the points with x > 0 and y > 0 (log axes); an error
/// when no such points span a non-empty box.
fn positive_bounds<'a>(
    points: impl IntoIterator<Item = &'a (f64, f64)>,
) -> Result<(f64, f64, f64, f64), Error> {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in points.into_iter().filter(|(x, y)| *x > 0.0 && *y > 0.0) {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x0 >= x1 || y0 >= y1 {
        return Err(nothing_to_plot());
    }
    Ok((x0, x1, y0, y1))
}

/// A named series and how it is drawn.
struct Series {
    label: String,
    points: Vec<(f64, f64)>,
    style: LineStyle,
}

/// A labelled point drawn over a chart (a dot and its value).
struct Marker {
    at: (f64, f64),
    text: String,
    colour: RGBColor,
}

/// A log–log line chart of `series`, with `markers` (and a legend row each) on top.
fn loglog(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    markers: &[(Marker, String)],
) -> Result<String, Error> {
    let (x0, x1, y0, y1) = positive_bounds(series.iter().flat_map(|s| s.points.iter()))?;
    let styles = legend::distinct(series.iter().map(|s| s.style).collect());
    let mut entries: Vec<Entry> = series
        .iter()
        .zip(&styles)
        .map(|(s, st)| Entry::line(s.label.clone(), *st))
        .collect();
    entries.extend(markers.iter().map(|(m, label)| Entry {
        label: label.clone(),
        key: Key::Dot(m.colour, 4),
    }));
    with_legend((900, 600), &entries, |area| {
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(
                (x0..x1)
                    .log_scale()
                    .with_key_points(super::ticks::log_ticks(x0, x1)),
                (y0 / 2.0..y1 * 2.0)
                    .log_scale()
                    .with_key_points(super::ticks::log_ticks(y0 / 2.0, y1 * 2.0)),
            )
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .y_label_formatter(&|v| super::ticks::label(*v))
            .draw()
            .map_err(plot_err)?;
        for (s, st) in series.iter().zip(&styles) {
            let p = s.points.iter().copied();
            draw_line(
                &mut chart,
                p.filter(|(x, y)| *x > 0.0 && *y > 0.0).collect(),
                *st,
            )?;
        }
        for (m, _) in markers {
            chart
                .draw_series([Circle::new(m.at, 4, m.colour.filled())])
                .map_err(plot_err)?;
            chart
                .draw_series([Text::new(
                    m.text.clone(),
                    (m.at.0 * 1.05, m.at.1 * 3.0),
                    ("sans-serif", 12),
                )])
                .map_err(plot_err)?;
        }
        Ok(())
    })
}

/// Frequency grid of the response plots: 121 log-spaced points on 0.1–100 Hz and the
/// closed-loop resonances (the poles with ζ < 0.3), refined where a response changes fast
/// ([`grid::refine`]). Not the plant's own mode frequencies: a plant with ζ = 0 is singular
/// there, and the closed-loop curves have no peak there.
fn response_grid(
    g: &Generated,
    responses: impl Fn(f64) -> Result<Vec<f64>, Error>,
) -> Result<Vec<(f64, Vec<f64>)>, Error> {
    let fs = g.design.sample_rate_hz;
    let resonances: Vec<f64> = g
        .closed_loop_poles
        .iter()
        .filter_map(|z| {
            // s = fs ln z: ζ = −Re s / |s|.
            let s = z.ln() * fs;
            (z.im > 0.0 && -s.re < 0.3 * s.norm()).then(|| s.im / std::f64::consts::TAU)
        })
        .collect();
    grid::refine(&noise::log_grid(0.1, 100.0, 121), &resonances, responses)
}

/// Noise budget at the target, modal vs classic (paper Fig. 21): `noise::budget` of each
/// loop's closed-loop transmissions (`LoopSystem::response`) on 0.1–100 Hz. Colour by
/// contribution, modal solid and classic dashed; the headline (the sensor noise at
/// 20 Hz) marked with its value.
pub fn noise_budget(g: &Generated) -> Result<String, Error> {
    let modal = closed_loop::nominal_modal(g);
    let classic = closed_loop::classic_loop(&g.estimator.model, g);
    let loops: Vec<&closed_loop::LoopSystem> = std::iter::once(&modal).chain(&classic).collect();
    let budget = |sys: &closed_loop::LoopSystem, f: f64| -> Result<noise::TargetNoise, Error> {
        let r = sys.response(f).ok_or_else(|| plot_err("singular loop"))?;
        let tf: Vec<f64> = r.sensor.iter().map(|c| c.norm()).collect();
        Ok(noise::budget(&g.design, f, &tf, r.ground.norm()))
    };
    // Per loop: total, each sensor, seismic.
    let ny = g.design.sensors.len();
    let per_loop = ny + 2;
    let values = |n: noise::TargetNoise| {
        std::iter::once(n.total)
            .chain(n.sensors)
            .chain([n.ground])
            .collect::<Vec<f64>>()
    };
    let grid = response_grid(g, |f| {
        let mut v = Vec::with_capacity(loops.len() * per_loop);
        for sys in &loops {
            v.extend(values(budget(sys, f)?));
        }
        Ok(v)
    })?;
    let mut series = Vec::new();
    for (k, sys) in loops.iter().enumerate() {
        let name = sys.kind.as_str();
        let dash = if k == 0 { Dash::Solid } else { Dash::Dashed };
        let labels = std::iter::once("total".to_string())
            .chain(
                g.design
                    .sensors
                    .iter()
                    .map(|s| format!("sensor {}", s.name)),
            )
            .chain(["seismic".to_string()]);
        for (c, label) in labels.enumerate() {
            series.push(Series {
                label: format!("{name}: {label}"),
                points: grid
                    .iter()
                    .map(|(f, v)| (*f, v[k * per_loop + c]))
                    .collect(),
                style: LineStyle::new(COLOURS[c % COLOURS.len()], dash, 2),
            });
        }
    }
    let unit = target_unit(g);
    let f_h = crate::limits::HEADLINE_FREQUENCY_HZ;
    let mut markers = Vec::new();
    for (k, sys) in loops.iter().enumerate() {
        let n = budget(sys, f_h)?;
        let sensors = n.sensors.iter().map(|v| v * v).sum::<f64>().sqrt();
        if sensors > 0.0 {
            let name = sys.kind.as_str();
            markers.push((
                Marker {
                    at: (f_h, sensors),
                    text: format!("{name} {sensors:.3e}"),
                    colour: [MARK, COLOURS[7]][k.min(1)],
                },
                format!("{name}: sensor noise at {f_h} Hz ({unit}/√Hz)"),
            ));
        }
    }
    loglog(
        &format!(
            "{}: noise at the target {}",
            g.design.name, g.design.coordinates[g.design.target]
        ),
        "frequency (Hz)",
        &format!("ASD ({unit}/√Hz)"),
        &series,
        &markers,
    )
}

/// The unit of the target coordinate: m for a pendulum translation, rad for a rotation, "unit"
/// for a `plant.matrices` coordinate (whose units the design does not state).
fn target_unit(g: &Generated) -> &'static str {
    let name = &g.design.coordinates[g.design.target];
    match &g.design.plant {
        crate::design::PlantSpec::Pendulum(_) if crate::design::Dofs::is_rotation(name) => "rad",
        crate::design::PlantSpec::Pendulum(_) => "m",
        crate::design::PlantSpec::Matrices(_) => "unit",
    }
}

/// Per-mode contributions to the sensor-noise transmission (paper Fig. 10–11): colour by
/// mode (the total black), dash pattern by sensor. A term is the open-loop plant's response
/// to mode i's closed-loop force, so near an open-loop resonance single terms can exceed the
/// total, where they cancel.
pub fn mode_transmission(g: &Generated) -> Result<String, Error> {
    let sys = closed_loop::nominal_modal(g);
    let nm = g.modes.len();
    let ny = g.design.sensors.len();
    // Per frequency, per sensor j: the total, then mode i's contribution.
    let grid = response_grid(g, |f| {
        let r = sys.response(f).ok_or_else(|| plot_err("singular loop"))?;
        let pz = closed_loop::plant_target_response(&g.estimator.model, f)
            .ok_or_else(|| plot_err("singular plant"))?;
        let force = r.force.as_ref().ok_or_else(|| plot_err("no forces"))?;
        let mut v = Vec::with_capacity(ny * (nm + 1));
        for j in 0..ny {
            v.push(r.sensor[j].norm());
            for i in 0..nm {
                let pd: Complex64 = (0..pz.len())
                    .map(|l| pz[l] * g.controller.drive[(l, i)])
                    .sum();
                v.push((pd * force[(i, j)]).norm());
            }
        }
        Ok(v)
    })?;
    let mut series = Vec::new();
    for j in 0..ny {
        let sensor = &g.design.sensors[j].name;
        for i in 0..=nm {
            let (label, style) = if i == 0 {
                (
                    format!("total, {sensor}"),
                    LineStyle::new(MARK, legend::dash(j), 2),
                )
            } else {
                // More modes than colours: the next round of modes takes further dashes.
                let round = (i - 1) / COLOURS.len();
                (
                    format!("mode {i}, {sensor}"),
                    LineStyle::grouped(i - 1, j + round * ny),
                )
            };
            series.push(Series {
                label,
                points: grid
                    .iter()
                    .map(|(f, v)| (*f, v[j * (nm + 1) + i]))
                    .collect(),
                style,
            });
        }
    }
    loglog(
        &format!("{}: sensor-noise transmission per mode", g.design.name),
        "frequency (Hz)",
        "|z / v|",
        &series,
        &[],
    )
}

/// Monte-Carlo pole map (paper Fig. 17) at ±`spread`, `trials` trials, `seed`. The points
/// are [`pole_map`]'s; the rest is one drawing sequence (legend, axes, boundary, the four
/// point sets), long but kept in one piece to read in the order the figure is drawn.
pub fn montecarlo_poles(
    g: &Generated,
    spread: f64,
    trials: usize,
    seed: u64,
) -> Result<String, Error> {
    let PoleMap {
        nominal,
        stable,
        unstable,
        growing,
        x: (x0, x1),
        y: (y0, y1),
    } = pole_map(g, spread, trials, seed)?;
    let red = RGBColor(214, 39, 40);
    let grey = RGBColor(170, 170, 170);
    let orange = RGBColor(255, 127, 14);
    let blue = RGBColor(31, 119, 180);
    let boundary = LineStyle::new(MARK, Dash::Solid, 2);
    let entries = [
        Entry::line("stability boundary", boundary),
        Entry {
            label: "stable trials".into(),
            key: Key::Dot(grey, 3),
        },
        Entry {
            label: "unstable trials".into(),
            key: Key::Dot(orange, 3),
        },
        Entry {
            label: "their growing poles".into(),
            key: Key::Dot(red, 5),
        },
        Entry {
            label: "nominal".into(),
            key: Key::Triangle(blue, 6),
        },
    ];
    with_legend((900, 600), &entries, |area| {
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!(
                    "{}: closed-loop poles, ±{} % mismatch ({} trials, seed {})",
                    g.design.name,
                    super::robustness::percent(spread),
                    trials,
                    seed
                ),
                ("sans-serif", 20),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(
                (x0..x1)
                    .log_scale()
                    .with_key_points(super::ticks::log_ticks(x0, x1)),
                y0..y1,
            )
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc(format!(
                "pole frequency (Hz); poles up to {} Hz damped at most {} 1/s",
                POLE_MAP_HZ.1, POLE_MAP_RATE
            ))
            .y_desc("damping rate −Re s (1/s); below 0: growing")
            .draw()
            .map_err(plot_err)?;
        draw_line(&mut chart, vec![(x0, 0.0), (x1, 0.0)], boundary)?;
        chart
            .draw_series(stable.iter().map(|&p| Circle::new(p, 2, grey.filled())))
            .map_err(plot_err)?;
        chart
            .draw_series(unstable.iter().map(|&p| Circle::new(p, 2, orange.filled())))
            .map_err(plot_err)?;
        chart
            .draw_series(growing.iter().map(|&p| Circle::new(p, 5, red.filled())))
            .map_err(plot_err)?;
        chart
            .draw_series(
                nominal
                    .iter()
                    .map(|&p| TriangleMarker::new(p, 7, blue.filled())),
            )
            .map_err(plot_err)?;
        Ok(())
    })
}

/// The points of the Monte-Carlo pole map, (frequency Hz, damping rate 1/s), and its axes.
struct PoleMap {
    nominal: Vec<(f64, f64)>,
    stable: Vec<(f64, f64)>,
    unstable: Vec<(f64, f64)>,
    /// The unstable trials' poles with a negative damping rate.
    growing: Vec<(f64, f64)>,
    x: (f64, f64),
    y: (f64, f64),
}

fn pole_map(g: &Generated, spread: f64, trials: usize, seed: u64) -> Result<PoleMap, Error> {
    let mut o = super::montecarlo::Options::for_design(&g.design, trials, spread, seed);
    o.keep_poles = true;
    let (_, ts) = super::montecarlo::run(g, &o, None)?;
    let fs = g.design.sample_rate_hz;
    // s = fs ln z: frequency Im s / 2π (Hz), damping rate −Re s (1/s, > 0 decays). The
    // upper half-plane only (poles come in conjugate pairs); the slow poles only.
    let to_s = |z: &Complex64| -> Option<(f64, f64)> {
        let f = fs * z.arg() / std::f64::consts::TAU;
        let rate = -fs * z.norm().ln();
        (z.im > 0.0 && (POLE_MAP_HZ.0..=POLE_MAP_HZ.1).contains(&f) && rate <= POLE_MAP_RATE)
            .then_some((f, rate))
    };
    let nominal: Vec<(f64, f64)> = g.closed_loop_poles.iter().filter_map(to_s).collect();
    let trial_poles = |stable: bool| -> Vec<(f64, f64)> {
        ts.iter()
            .filter(|t| t.stable == stable)
            .flat_map(|t| t.poles.iter().filter_map(to_s))
            .collect()
    };
    let (stable, unstable) = (trial_poles(true), trial_poles(false));
    let growing: Vec<(f64, f64)> = unstable.iter().copied().filter(|p| p.1 < 0.0).collect();
    if nominal.is_empty() && stable.is_empty() && unstable.is_empty() {
        return Err(nothing_to_plot());
    }
    let all = || nominal.iter().chain(&stable).chain(&unstable);
    let (x0, x1) = all().fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (y0, y1) = all().fold((0.0f64, 0.0f64), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let (x0, x1) = (x0 / 1.2, x1 * 1.2);
    let pad = 0.05 * (y1 - y0).max(1e-6);
    let (y0, y1) = (y0 - pad, y1 + pad);
    Ok(PoleMap {
        nominal,
        stable,
        unstable,
        growing,
        x: (x0, x1),
        y: (y0, y1),
    })
}

/// The frequency band (Hz) and the largest damping rate (1/s) of the pole map: the slow
/// poles, where mismatch makes the loop unstable.
const POLE_MAP_HZ: (f64, f64) = (0.01, 30.0);
const POLE_MAP_RATE: f64 = 10.0;

/// Per mode (from the actuator that drives it hardest) and for the target, the normalised
/// impulse response sampled every 256 samples over 30 s, as (time s, response).
fn impulse_series(g: &Generated) -> Vec<(String, Vec<(f64, f64)>)> {
    let sys = closed_loop::nominal_modal(g);
    let n = sys.state_count();
    let nm = g.modes.len();
    let fs = g.design.sample_rate_hz;
    let step = 256usize;
    let points = (30.0 * fs) as usize / step;
    let mut e = sys.a_minus_identity.clone();
    let mut m = 1;
    while m < step {
        e = &e * 2.0 + &e * &e;
        m *= 2;
    }
    let bm = &g.modal.input;
    let run = |eta_dot: Vec<f64>, row: nalgebra::RowDVector<f64>| -> Vec<(f64, f64)> {
        let mut x = nalgebra::DVector::zeros(n);
        for i in 0..nm {
            x[2 * i + 1] = eta_dot[i];
        }
        let mut out = Vec::with_capacity(points);
        for k in 0..points {
            out.push((k as f64 * step as f64 / fs, (&row * &x)[0]));
            x += &e * &x;
        }
        let peak = out.iter().fold(0.0f64, |a, p| a.max(p.1.abs()));
        if peak > 0.0 {
            for p in &mut out {
                p.1 /= peak;
            }
        }
        out
    };
    let mut series: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for i in 0..nm {
        let l = (0..bm.ncols()).fold(0, |b, l| {
            if bm[(i, l)].abs() > bm[(i, b)].abs() {
                l
            } else {
                b
            }
        });
        series.push((
            format!("mode {} ({:.2} Hz)", i + 1, g.modes.frequency_hz(i)),
            run(
                bm.column(l).iter().copied().collect(),
                sys.c_modes.row(i).into_owned(),
            ),
        ));
    }
    series.push((
        "target".to_string(),
        run(
            g.modal.ground_input.iter().copied().collect(),
            sys.c_target.clone(),
        ),
    ));
    series
}

/// Impulse responses per mode and of the target (paper Fig. 12/18), on the settling inputs
/// of docs/method.md#analysis-definitions, sampled every 256 samples (exact powers of the
/// closed-loop matrix) over 30 s, each normalised to its peak; the 10 % band marks the
/// settling threshold.
///
/// A mode exempted from the settling requirement (`control.modes[i].settling_exempt`) is
/// named so in the legend, drawn long-dashed and first, behind the others: it rings for
/// its own damping's time and would otherwise hide the responses the requirement covers.
pub fn impulse_responses(g: &Generated) -> Result<String, Error> {
    let mut series = impulse_series(g);
    let mut styles: Vec<LineStyle> = (0..series.len()).map(LineStyle::nth).collect();
    let exempt = g.design.control.settling_exempt();
    for (i, _) in exempt.iter().enumerate().filter(|(_, e)| **e) {
        series[i].0 = format!("mode {} ({:.2} Hz, exempt)", i + 1, g.modes.frequency_hz(i));
        styles[i].dash = Dash::Long;
    }
    let behind = |k: usize| exempt.get(k).copied().unwrap_or(false);
    let draw_order: Vec<usize> = (0..series.len())
        .filter(|&k| behind(k))
        .chain((0..series.len()).filter(|&k| !behind(k)))
        .collect();
    let band = LineStyle::new(MARK, Dash::Dotted, 1);
    let requirement = LineStyle::new(MARK, Dash::Dashed, 2);
    let mut entries: Vec<Entry> = series
        .iter()
        .zip(&styles)
        .map(|((name, _), st)| Entry::line(name.clone(), *st))
        .collect();
    entries.push(Entry::line("±10 % of the peak", band));
    entries.push(Entry::line("10 s requirement", requirement));
    with_legend((900, 600), &entries, |area| {
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!("{}: impulse responses (normalised)", g.design.name),
                ("sans-serif", 20),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..30.0, -1.05..1.05)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc("response / peak")
            .draw()
            .map_err(plot_err)?;
        for &k in &draw_order {
            let mut st = styles[k];
            st.width = 1;
            draw_line(&mut chart, series[k].1.clone(), st)?;
        }
        for y in [-0.1, 0.1] {
            draw_line(&mut chart, vec![(0.0, y), (30.0, y)], band)?;
        }
        let t = crate::limits::SETTLING_REQUIREMENT_S;
        draw_line(&mut chart, vec![(t, -1.05), (t, 1.05)], requirement)?;
        Ok(())
    })
}

/// The title of a plot file (for the links in report.md).
pub fn title(file: &str) -> &'static str {
    match file {
        "noise_budget.svg" => "Noise at the target, modal vs classic (paper Fig. 21)",
        "mode_transmission.svg" => "Sensor-noise transmission per mode (paper Fig. 10–11)",
        "impulse_responses.svg" => {
            "Impulse responses per mode and of the target (paper Fig. 12/18)"
        }
        "montecarlo_poles.svg" => "Monte-Carlo pole map, ±20 % (paper Fig. 17)",
        "bode_controllers.svg" => "Bode plots of the modal-controller and classic banks",
        "bode_estimator.svg" => "Bode plots of the estimator banks",
        "sweep_noise.svg" => "Sensor noise at 20 Hz against R2 per R1 (paper Fig. 19)",
        "sweep_settling.svg" => "Worst settling time against R1 per R2 (paper Fig. 20)",
        "engage.svg" => "Engage after 10 s with the outputs off",
        "saturation.svg" => {
            "Saturating impulse: the estimator fed the applied vs the computed drive"
        }
        "trip.svg" => "Watchdog trip for 10 s, then engage",
        _ => "plot",
    }
}

/// A named frequency response and how it is drawn.
type Response = (String, Vec<(f64, Complex64)>, LineStyle);

/// Magnitude and phase of named frequency responses, two panels (log f; log |H|, phase in
/// degrees, wrapped to (−180°, 180°]).
fn bode(title: &str, series: &[Response]) -> Result<String, Error> {
    let mags: Vec<Vec<(f64, f64)>> = series
        .iter()
        .map(|(_, p, _)| p.iter().map(|(f, h)| (*f, h.norm())).collect())
        .collect();
    let (x0, x1, y0, y1) = positive_bounds(mags.iter().flatten())?;
    let styles = legend::distinct(series.iter().map(|s| s.2).collect());
    let entries: Vec<Entry> = series
        .iter()
        .zip(&styles)
        .map(|((n, _, _), st)| Entry::line(n.clone(), *st))
        .collect();
    with_legend((900, 800), &entries, |area| {
        let area = area.titled(title, ("sans-serif", 20)).map_err(plot_err)?;
        let (upper, lower) = area.split_vertically(430);
        let mut mag = ChartBuilder::on(&upper)
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(80)
            .build_cartesian_2d(
                (x0..x1)
                    .log_scale()
                    .with_key_points(super::ticks::log_ticks(x0, x1)),
                (y0 / 2.0..y1 * 2.0)
                    .log_scale()
                    .with_key_points(super::ticks::log_ticks(y0 / 2.0, y1 * 2.0)),
            )
            .map_err(plot_err)?;
        mag.configure_mesh()
            .y_desc("|H|")
            .y_label_formatter(&|v| super::ticks::label(*v))
            .draw()
            .map_err(plot_err)?;
        let mut phase = ChartBuilder::on(&lower)
            .margin(10)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(
                (x0..x1)
                    .log_scale()
                    .with_key_points(super::ticks::log_ticks(x0, x1)),
                -180.0..180.0,
            )
            .map_err(plot_err)?;
        phase
            .configure_mesh()
            .x_desc("frequency (Hz)")
            .y_desc("phase (°)")
            .draw()
            .map_err(plot_err)?;
        for ((m, (_, h, _)), st) in mags.iter().zip(series).zip(&styles) {
            let m = m.iter().copied().filter(|(x, y)| *x > 0.0 && *y > 0.0);
            draw_line(&mut mag, m.collect(), *st)?;
            let mut thin = *st;
            thin.width = 1;
            let p = h.iter().map(|(f, h)| (*f, h.arg().to_degrees()));
            draw_line(&mut phase, p.collect(), thin)?;
        }
        Ok(())
    })
}

/// How a bank's response is drawn: the estimator banks coloured by mode, dashed by channel
/// (each sensor, then each drive); the modal controllers coloured by mode, solid; the
/// classic filters dashed. Past 8 modes the colours repeat with further dash patterns.
fn bank_style(
    b: &crate::banks::Bank,
    classic_index: usize,
    sensors: usize,
    actuators: usize,
) -> LineStyle {
    use crate::banks::Role;
    let (mode, round) = (
        b.output_index % COLOURS.len(),
        b.output_index / COLOURS.len(),
    );
    match b.role {
        Role::EstimatorSensor => {
            LineStyle::grouped(mode, b.input_index + round * (sensors + actuators))
        }
        Role::EstimatorDrive => LineStyle::grouped(
            mode,
            sensors + b.input_index + round * (sensors + actuators),
        ),
        Role::ModalController => LineStyle::grouped(mode, 2 * round),
        Role::Classic => LineStyle::grouped(
            classic_index % COLOURS.len(),
            1 + 2 * (classic_index / COLOURS.len()),
        ),
    }
}

/// Bode plots of the emitted banks with the given roles (their SOS cascades as the front end
/// runs them, `Cascade::response`), 0.01 Hz – 0.45 fs, 200 log-spaced points.
pub fn bank_bode(
    g: &Generated,
    roles: &[crate::banks::Role],
    title: &str,
) -> Result<String, Error> {
    let fs = g.design.sample_rate_hz;
    let freqs = noise::log_grid(0.01, 0.45 * fs, 200);
    let (ny, nu) = (g.design.sensors.len(), g.design.actuators.len());
    let banks = g
        .controller
        .banks
        .iter()
        .filter(|b| roles.contains(&b.role));
    let classic_index = |b: &crate::banks::Bank| {
        let before = g.controller.banks.iter().take_while(|c| c.name != b.name);
        before
            .filter(|c| c.role == crate::banks::Role::Classic)
            .count()
    };
    let series: Vec<Response> = banks
        .map(|b| {
            (
                b.name.clone(),
                freqs
                    .iter()
                    .map(|&f| (f, b.cascade.response(f, fs)))
                    .collect(),
                bank_style(b, classic_index(b), ny, nu),
            )
        })
        .collect();
    bode(&format!("{}: {title}", g.design.name), &series)
}

/// A chart with a log x axis and a linear y axis of named series (each point marked), with
/// an optional horizontal requirement line.
fn semilogx(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    mark_y: Option<(f64, &str)>,
) -> Result<String, Error> {
    let pts = || {
        series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|(x, y)| *x > 0.0 && y.is_finite())
    };
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, 0.0f64, f64::MIN);
    for &(x, y) in pts() {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if let Some((m, _)) = mark_y {
        y1 = y1.max(m);
    }
    if x0 > x1 || y0 >= y1 {
        return Err(nothing_to_plot());
    }
    if x0 == x1 {
        (x0, x1) = (x0 / 1.5, x1 * 1.5);
    }
    let requirement = LineStyle::new(MARK, Dash::Dashed, 2);
    let mut entries: Vec<Entry> = series
        .iter()
        .map(|s| Entry::line(s.label.clone(), s.style))
        .collect();
    if let Some((_, label)) = mark_y {
        entries.push(Entry::line(label, requirement));
    }
    with_legend((900, 600), &entries, |area| {
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(
                (x0..x1)
                    .log_scale()
                    .with_key_points(super::ticks::log_ticks(x0, x1)),
                y0..y1 * 1.05,
            )
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .x_label_formatter(&|v| format!("{v:.2e}"))
            .draw()
            .map_err(plot_err)?;
        for s in series {
            let p: Vec<(f64, f64)> = s
                .points
                .iter()
                .copied()
                .filter(|(_, y)| y.is_finite())
                .collect();
            let c = s.style.colour;
            chart
                .draw_series(p.iter().map(|&q| Circle::new(q, 3, c.filled())))
                .map_err(plot_err)?;
            draw_line(&mut chart, p, s.style)?;
        }
        if let Some((m, _)) = mark_y {
            draw_line(&mut chart, vec![(x0, m), (x1, m)], requirement)?;
        }
        Ok(())
    })
}

/// The sweep maps of paper Fig. 19 and 20 from a sweep over (R1, R2):
/// `sweep_noise.svg` (total sensor noise at the target at 20 Hz against R2, one line per
/// R1; unstable points left out) and `sweep_settling.svg` (worst settling time against R1,
/// one line per R2; points that do not settle in 100 s left out), with the 10 s mark.
/// Long because it builds both figures from the same grid, one after the other.
pub fn sweep_maps(g: &Generated, s: &super::sweep::Sweep) -> Result<Vec<(String, String)>, Error> {
    let mut r1s: Vec<f64> = s.points.iter().map(|p| p.r1).collect();
    let mut r2s: Vec<f64> = s.points.iter().map(|p| p.r2).collect();
    for v in [&mut r1s, &mut r2s] {
        v.sort_by(f64::total_cmp);
        v.dedup();
    }
    let unit = if g.design.noise.is_some() {
        format!(
            "sensor noise at the target at 20 Hz ({}/√Hz)",
            target_unit(g)
        )
    } else {
        "sensor-noise transmission at 20 Hz, √Σ|z/v_j|²".to_string()
    };
    let noise: Vec<Series> = r1s
        .iter()
        .enumerate()
        .map(|(k, &r1)| Series {
            label: format!("R1 = {r1:.3e}"),
            points: s
                .points
                .iter()
                .filter(|p| p.r1 == r1 && p.noise_20hz_total.is_finite())
                .map(|p| (p.r2, p.noise_20hz_total))
                .collect(),
            style: LineStyle::nth(k),
        })
        .collect();
    let settling: Vec<Series> = r2s
        .iter()
        .enumerate()
        .map(|(k, &r2)| Series {
            label: format!("R2 = {r2:.3e}"),
            points: s
                .points
                .iter()
                .filter(|p| p.r2 == r2)
                .filter_map(|p| p.settling_worst.map(|t| (p.r1, t)))
                .collect(),
            style: LineStyle::nth(k),
        })
        .collect();
    let noise_svg = if r2s.len() > 1 {
        loglog(
            &format!("{}: 20 Hz sensor noise against R2", g.design.name),
            "R2",
            &unit,
            &noise,
            &[],
        )?
    } else {
        semilogx(
            &format!("{}: 20 Hz sensor noise against R1", g.design.name),
            "R1",
            &unit,
            &[Series {
                label: "R2 fixed".to_string(),
                points: s
                    .points
                    .iter()
                    .map(|p| (p.r1, p.noise_20hz_total))
                    .collect(),
                style: LineStyle::nth(0),
            }],
            None,
        )?
    };
    Ok(vec![
        ("sweep_noise.svg".to_string(), noise_svg),
        (
            "sweep_settling.svg".to_string(),
            semilogx(
                &format!("{}: worst settling time against R1", g.design.name),
                "R1",
                "worst settling time (s)",
                &settling,
                Some((crate::limits::SETTLING_REQUIREMENT_S, "10 s requirement")),
            )?,
        ),
    ])
}

/// Every plot of a design as `(file name, SVG text)`; deterministic bytes.
pub fn plots(g: &Generated) -> Result<Vec<(String, String)>, Error> {
    use crate::banks::Role;
    // An unstable loop (written with --allow-unstable) has no noise budget or impulse
    // response worth drawing; its banks are still plotted. A chart with nothing to draw is
    // left out rather than failing the generation.
    let stable = g.closed_loop_spectral_radius() < 1.0;
    let mut v = Vec::new();
    let mut add = |name: &str, svg: Result<String, Error>| match svg {
        Ok(svg) => {
            v.push((name.to_string(), svg));
            Ok(())
        }
        Err(e) if is_nothing_to_plot(&e) => Ok(()),
        Err(e) => Err(e),
    };
    if stable {
        add("noise_budget.svg", noise_budget(g))?;
        add("mode_transmission.svg", mode_transmission(g))?;
        add("impulse_responses.svg", impulse_responses(g))?;
    }
    add(
        "bode_controllers.svg",
        bank_bode(
            g,
            &[Role::ModalController, Role::Classic],
            "modal-controller and classic banks",
        ),
    )?;
    add(
        "bode_estimator.svg",
        bank_bode(
            g,
            &[Role::EstimatorSensor, Role::EstimatorDrive],
            "estimator banks",
        ),
    )?;
    if stable && matches!(g.design.plant, crate::design::PlantSpec::Pendulum(_)) {
        add("montecarlo_poles.svg", montecarlo_poles(g, 0.2, 100, 1))?;
    }
    Ok(v)
}

/// One line of a time-series panel.
struct TimeLine {
    label: String,
    points: Vec<(f64, f64)>,
    style: LineStyle,
}

/// Two stacked panels against time: the target (µm or µrad) and the drives, with vertical
/// marks at the events; one legend beside both. One drawing sequence (both panels share
/// the axis range and the event marks), long but kept in one piece.
fn time_panels(
    title: &str,
    target_unit: &str,
    drive_unit: &str,
    top: &[TimeLine],
    bottom: &[TimeLine],
    events: &[(f64, &str)],
) -> Result<String, Error> {
    let event_style = LineStyle::new(MARK, Dash::Dotted, 1);
    let styles = legend::distinct(top.iter().chain(bottom).map(|l| l.style).collect());
    let (top_styles, bottom_styles) = styles.split_at(top.len());
    let mut entries: Vec<Entry> = top
        .iter()
        .zip(top_styles)
        .map(|(l, st)| match l.label.as_str() {
            "target" => Entry::line("target", *st),
            label => Entry::line(format!("target, {label}"), *st),
        })
        .chain(
            bottom
                .iter()
                .zip(bottom_styles)
                .map(|(l, st)| Entry::line(format!("drive {}", l.label), *st)),
        )
        .collect();
    if !events.is_empty() {
        entries.push(Entry::line("events (labelled)", event_style));
    }
    with_legend((900, 700), &entries, |area| {
        let area = area.titled(title, ("sans-serif", 20)).map_err(plot_err)?;
        let panels = area.split_evenly((2, 1));
        for (area, (lines, lines_styles, y_desc)) in panels.iter().zip([
            (top, top_styles, format!("target ({target_unit})")),
            (bottom, bottom_styles, format!("drive ({drive_unit})")),
        ]) {
            let t_max = lines
                .iter()
                .flat_map(|l| l.points.last().map(|p| p.0))
                .fold(1.0f64, f64::max);
            let y_max = lines
                .iter()
                .flat_map(|l| l.points.iter().map(|p| p.1.abs()))
                .filter(|v| v.is_finite())
                .fold(0.0f64, f64::max);
            let y_max = if y_max > 0.0 { 1.1 * y_max } else { 1.0 };
            let mut chart = ChartBuilder::on(area)
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(80)
                .build_cartesian_2d(0.0..t_max, -y_max..y_max)
                .map_err(plot_err)?;
            chart
                .configure_mesh()
                .x_desc("time (s)")
                .y_desc(y_desc)
                .y_label_formatter(&|v| {
                    if v.abs() < 1e-9 * y_max {
                        "0".to_string()
                    } else if (0.01..1000.0).contains(&y_max) {
                        super::ticks::decimal_label(*v)
                    } else {
                        format!("{v:.1e}")
                    }
                })
                .draw()
                .map_err(plot_err)?;
            for (l, st) in lines.iter().zip(lines_styles) {
                let clipped = l.points.iter().map(|&(t, v)| (t, v.clamp(-y_max, y_max)));
                let mut thin = *st;
                thin.width = 1;
                draw_line(&mut chart, clipped.collect(), thin)?;
            }
            for &(t, label) in events {
                draw_line(&mut chart, vec![(t, -y_max), (t, y_max)], event_style)?;
                chart
                    .draw_series(std::iter::once(Text::new(
                        label.to_string(),
                        (t, 0.92 * y_max),
                        ("sans-serif", 13),
                    )))
                    .map_err(plot_err)?;
            }
        }
        Ok(())
    })
}

/// `engage.svg`, `saturation.svg`, `trip.svg`: the runs of `analysis::engage`. Long
/// because it lists the three figures' lines one after the other (each drawn by
/// [`time_panels`]), so that one figure's content reads in one place.
pub fn engage_plots(
    g: &Generated,
    e: &super::engage::EngageAnalysis,
) -> Result<Vec<(String, String)>, Error> {
    use super::engage::{TRIP_AT_S, Trace};
    let micro = 1e6;
    let target = |tr: &Trace| -> Vec<(f64, f64)> {
        tr.time_s
            .iter()
            .zip(&tr.target)
            .map(|(&t, &z)| (t, micro * z))
            .collect()
    };
    // The target in the first colour, drive l in colour l + 1; a second run of the same
    // quantity dashed.
    let drives = |tr: &Trace, dash: Dash, suffix: &str| -> Vec<TimeLine> {
        tr.drive
            .iter()
            .zip(&g.design.actuators)
            .enumerate()
            .map(|(l, (d, a))| TimeLine {
                label: format!("{}{suffix}", a.name),
                points: tr.time_s.iter().copied().zip(d.iter().copied()).collect(),
                style: LineStyle::new(COLOURS[(l + 1) % COLOURS.len()], dash, 2),
            })
            .collect()
    };
    let z_unit = if target_unit(g).starts_with("rad") {
        "µrad"
    } else {
        "µm"
    };
    let u_unit = "design units: N, N·m";
    let off = crate::limits::OUTPUTS_OFF_S;
    let name = &g.design.name;
    let target_line = |label: &str, tr: &Trace, dash: Dash| TimeLine {
        label: label.to_string(),
        points: target(tr),
        style: LineStyle::new(COLOURS[0], dash, 2),
    };
    let engage = time_panels(
        &format!("{name}: engage after 10 s with the outputs off"),
        z_unit,
        u_unit,
        &[target_line("target", &e.engage.trace, Dash::Solid)],
        &drives(&e.engage.trace, Dash::Solid, ""),
        &[(off, "engage()")],
    )?;
    // The target of the applied-drive run (solid) against the computed-drive run (black,
    // dashed).
    let versus = |applied: &Trace, computed: &Trace, labels: [&str; 2]| -> Vec<TimeLine> {
        let mut second = target_line(labels[1], computed, Dash::Dashed);
        second.style.colour = MARK;
        vec![target_line(labels[0], applied, Dash::Solid), second]
    };
    let s = &e.saturation;
    let mut sat_drives = drives(&s.applied, Dash::Solid, " (applied fed)");
    sat_drives.extend(drives(&s.computed, Dash::Dashed, " (computed fed)"));
    let saturation = time_panels(
        &format!("{name}: saturating impulse, estimator fed the applied vs the computed drive"),
        z_unit,
        u_unit,
        &versus(
            &s.applied,
            &s.computed,
            ["applied drive fed", "computed drive fed"],
        ),
        &sat_drives,
        &[],
    )?;
    let tr = &e.trip;
    let trip = time_panels(
        &format!("{name}: watchdog trip for 10 s, then engage()"),
        z_unit,
        u_unit,
        &versus(
            &tr.trace,
            &tr.trace_computed,
            [
                "disengage(), applied drive fed, engage()",
                "no disengage, computed drive fed",
            ],
        ),
        &drives(&tr.trace, Dash::Solid, ""),
        &[(TRIP_AT_S, "trip"), (TRIP_AT_S + off, "engage()")],
    )?;
    Ok(vec![
        ("engage.svg".to_string(), engage),
        ("saturation.svg".to_string(), saturation),
        ("trip.svg".to_string(), trip),
    ])
}
