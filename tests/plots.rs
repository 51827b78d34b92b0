//! What a reader can check in the plots, checked in the SVG text itself (an independent
//! parser of what plotters wrote, not the plotting code's own description): every axis has
//! at least three labelled ticks spread over its whole length, with labels that differ; the
//! legend box lies outside every plot area; no two legend keys look alike (colour, width and
//! dash pattern, or marker and colour).
//!
//! Run on the committed plots of every shipped design (`tests/cli.rs` checks they are what
//! the code writes) and on the sweep maps of a small sweep.

use std::collections::BTreeMap;
use std::path::Path;

mod common;

/// One SVG element: its tag, attributes and text content.
#[derive(Debug)]
struct Element {
    tag: String,
    attrs: BTreeMap<String, String>,
    text: String,
}

impl Element {
    fn num(&self, name: &str) -> f64 {
        self.attrs
            .get(name)
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("<{}> without numeric {name}: {:?}", self.tag, self.attrs))
    }

    fn attr(&self, name: &str) -> &str {
        self.attrs.get(name).map_or("", String::as_str)
    }

    /// The `points` of a polyline or polygon.
    fn points(&self) -> Vec<(f64, f64)> {
        self.attr("points")
            .split_whitespace()
            .map(|p| {
                let (x, y) = p.split_once(',').expect("x,y");
                (x.parse().unwrap(), y.parse().unwrap())
            })
            .collect()
    }
}

/// The elements of an SVG document, in order (plotters writes flat elements: `<tag …/>`
/// or `<text …>content</text>`).
fn elements(svg: &str) -> Vec<Element> {
    let mut out = Vec::new();
    let mut rest = svg;
    while let Some(start) = rest.find('<') {
        rest = &rest[start + 1..];
        if rest.starts_with('/') || rest.starts_with('?') || rest.starts_with('!') {
            continue;
        }
        let end = rest.find('>').expect("unclosed tag");
        let tag_text = &rest[..end];
        let (tag, attr_text) = tag_text
            .split_once(char::is_whitespace)
            .unwrap_or((tag_text.trim_end_matches('/'), ""));
        let mut attrs = BTreeMap::new();
        let mut a = attr_text;
        while let Some(eq) = a.find("=\"") {
            let name = a[..eq].trim().to_string();
            let value_start = eq + 2;
            let value_end = value_start + a[value_start..].find('"').expect("closing quote");
            attrs.insert(name, a[value_start..value_end].to_string());
            a = &a[value_end + 1..];
        }
        rest = &rest[end + 1..];
        let text = if tag == "text" {
            let close = rest.find("</text>").expect("</text>");
            let t = rest[..close].trim().to_string();
            rest = &rest[close..];
            t
        } else {
            String::new()
        };
        out.push(Element {
            tag: tag.to_string(),
            attrs,
            text,
        });
    }
    out
}

#[derive(Clone, Copy, Debug)]
struct Rect {
    x0: f64,
    y0: f64,
    x1: f64,
    y1: f64,
}

impl Rect {
    fn contains(&self, (x, y): (f64, f64), slack: f64) -> bool {
        x >= self.x0 - slack && x <= self.x1 + slack && y >= self.y0 - slack && y <= self.y1 + slack
    }

    fn intersects(&self, o: &Rect) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }
}

/// A black, width-1, opaque two-point polyline: plotters' axis lines and tick marks.
fn black_segment(e: &Element) -> Option<((f64, f64), (f64, f64))> {
    let p = e.points();
    (e.tag == "polyline"
        && e.attr("stroke") == "#000000"
        && e.attr("stroke-width") == "1"
        && e.attr("opacity") == "1"
        && p.len() == 2)
        .then(|| (p[0], p[1]))
}

/// The plot areas: a vertical axis line (x = const, ≥ 100 px) whose lower end meets a
/// horizontal one (the x axis).
fn plot_areas(els: &[Element]) -> Vec<Rect> {
    let segs: Vec<_> = els.iter().filter_map(black_segment).collect();
    let mut areas = Vec::new();
    for &(a, b) in &segs {
        if a.0 != b.0 || (a.1 - b.1).abs() < 100.0 {
            continue;
        }
        let (top, bottom) = (a.1.min(b.1), a.1.max(b.1));
        let x_axis = segs.iter().find(|(c, d)| {
            c.1 == d.1 && (c.1 - bottom).abs() <= 1.0 && (c.0.min(d.0) - a.0).abs() <= 1.0
        });
        if let Some(&(c, d)) = x_axis {
            areas.push(Rect {
                x0: a.0,
                y0: top,
                x1: c.0.max(d.0),
                y1: bottom,
            });
        }
    }
    areas
}

/// Every axis of every plot area has ≥ 3 labelled ticks and no stretch of more than 40 %
/// of its length (nor from either end) without a label.
fn check_ticks(name: &str, els: &[Element], areas: &[Rect]) {
    // Tick labels are numbers, written horizontally.
    let texts: Vec<&Element> = els
        .iter()
        .filter(|e| e.tag == "text" && !e.attrs.contains_key("transform"))
        .filter(|e| e.text.parse::<f64>().is_ok())
        .collect();
    for (k, a) in areas.iter().enumerate() {
        let y_labels: Vec<(f64, &str)> = texts
            .iter()
            .filter(|t| t.attr("text-anchor") == "end")
            .filter(|t| (a.x0 - 20.0..a.x0).contains(&t.num("x")))
            .map(|t| (t.num("y"), t.text.as_str()))
            .filter(|(y, _)| (a.y0 - 2.0..=a.y1 + 2.0).contains(y))
            .collect();
        let x_labels: Vec<(f64, &str)> = texts
            .iter()
            .filter(|t| t.attr("text-anchor") == "middle")
            .filter(|t| (a.y1..a.y1 + 20.0).contains(&t.num("y")))
            .map(|t| (t.num("x"), t.text.as_str()))
            .filter(|(x, _)| (a.x0 - 2.0..=a.x1 + 2.0).contains(x))
            .collect();
        for (axis, labels, (lo, hi)) in
            [("y", y_labels, (a.y0, a.y1)), ("x", x_labels, (a.x0, a.x1))]
        {
            let mut words: Vec<&str> = labels.iter().map(|l| l.1).collect();
            words.sort_unstable();
            let n = words.len();
            words.dedup();
            assert_eq!(
                words.len(),
                n,
                "{name}, plot area {k}: repeated {axis} labels"
            );
            let mut at: Vec<f64> = labels.iter().map(|l| l.0).collect();
            at.sort_by(f64::total_cmp);
            assert!(
                at.len() >= 3,
                "{name}, plot area {k}: {} labelled ticks on the {axis} axis",
                at.len()
            );
            let length = hi - lo;
            let mut gaps = vec![at[0] - lo, hi - at[at.len() - 1]];
            gaps.extend(at.windows(2).map(|w| w[1] - w[0]));
            let widest = gaps.iter().fold(0.0f64, |m, g| m.max(*g));
            assert!(
                widest <= 0.4 * length,
                "{name}, plot area {k}: {axis} axis of {length} px has a {widest} px stretch \
                 without a label (labels at {at:?})"
            );
        }
    }
}

/// A legend row's key, as drawn: line segments (colour, width, count, first length) or a
/// marker (kind, fill, size).
#[derive(Clone, Debug, PartialEq)]
enum KeyLook {
    Line(String, String, usize, i64),
    Marker(String, String, i64),
}

fn check_legend(name: &str, els: &[Element], areas: &[Rect]) {
    let frames: Vec<Rect> = els
        .iter()
        .filter(|e| e.tag == "rect" && e.attr("fill") == "none" && e.attr("stroke") == "#000000")
        .map(|e| Rect {
            x0: e.num("x"),
            y0: e.num("y"),
            x1: e.num("x") + e.num("width"),
            y1: e.num("y") + e.num("height"),
        })
        .collect();
    assert_eq!(frames.len(), 1, "{name}: one legend box");
    let legend = frames[0];
    for a in areas {
        assert!(
            !legend.intersects(a),
            "{name}: the legend box {legend:?} overlaps {a:?}"
        );
    }
    // (No check that the series lie inside the plot areas: plotters moves every point onto
    // the area's border, so the SVG cannot show a point outside; with the legend box outside
    // every area, no series can run under it.)
    // The keys, grouped into rows by their y.
    let mut rows: BTreeMap<i64, Vec<KeyLook>> = BTreeMap::new();
    for e in els {
        let (y, look) = match e.tag.as_str() {
            "polyline" => {
                let p = e.points();
                if !p.iter().all(|q| legend.contains(*q, 0.0)) {
                    continue;
                }
                let length = (p[p.len() - 1].0 - p[0].0).round() as i64;
                (
                    p[0].1,
                    KeyLook::Line(
                        e.attr("stroke").into(),
                        e.attr("stroke-width").into(),
                        1,
                        length,
                    ),
                )
            }
            "circle" if legend.contains((e.num("cx"), e.num("cy")), 0.0) => (
                e.num("cy"),
                KeyLook::Marker("dot".into(), e.attr("fill").into(), e.num("r") as i64),
            ),
            "polygon" if e.points().iter().all(|q| legend.contains(*q, 0.0)) => {
                let p = e.points();
                let ys: Vec<f64> = p.iter().map(|q| q.1).collect();
                let (lo, hi) = ys
                    .iter()
                    .fold((f64::MAX, f64::MIN), |(a, b), y| (a.min(*y), b.max(*y)));
                (
                    ((lo + hi) / 2.0).round(),
                    KeyLook::Marker("polygon".into(), e.attr("fill").into(), (hi - lo) as i64),
                )
            }
            _ => continue,
        };
        rows.entry(y.round() as i64).or_default().push(look);
    }
    // A dashed key is several segments of one look: one entry with the count.
    let keys: Vec<KeyLook> = rows
        .values()
        .map(|parts| match &parts[0] {
            KeyLook::Line(c, w, _, first) => {
                assert!(
                    parts
                        .iter()
                        .all(|p| matches!(p, KeyLook::Line(c2, w2, _, _) if c2 == c && w2 == w))
                );
                KeyLook::Line(c.clone(), w.clone(), parts.len(), *first)
            }
            m @ KeyLook::Marker(..) => {
                assert_eq!(parts.len(), 1, "{name}: one marker per legend row");
                m.clone()
            }
        })
        .collect();
    let labels = els
        .iter()
        .filter(|e| e.tag == "text" && legend.contains((e.num("x"), e.num("y")), 0.0))
        .count();
    assert_eq!(keys.len(), labels, "{name}: a key per legend label");
    for (i, a) in keys.iter().enumerate() {
        for b in &keys[i + 1..] {
            assert_ne!(a, b, "{name}: two legend keys look alike");
        }
    }
}

fn check_plot(name: &str, svg: &str) {
    let els = elements(svg);
    let areas = plot_areas(&els);
    assert!(!areas.is_empty(), "{name}: no plot area found");
    check_ticks(name, &els, &areas);
    check_legend(name, &els, &areas);
}

#[test]
fn every_committed_plot_is_readable() {
    let mut checked = 0;
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("generated");
    for design in common::shipped_files() {
        let file = common::shipped_file(&design);
        // A file of several families has a plot folder per family.
        let dirs: Vec<(String, std::path::PathBuf)> = if file.several {
            file.families()
                .iter()
                .map(|f| {
                    let f = f.expect("a pendulum family").as_str();
                    (
                        format!("{design}/{f}"),
                        root.join(&design).join("plots").join(f),
                    )
                })
                .collect()
        } else {
            vec![(design.clone(), root.join(&design).join("plots"))]
        };
        for (label, dir) in dirs {
            let mut files: Vec<_> = std::fs::read_dir(&dir)
                .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
                .map(|e| e.unwrap().path())
                .collect();
            files.sort();
            assert!(files.len() >= 9, "{label}: {} plots", files.len());
            for f in files {
                let svg = std::fs::read_to_string(&f).unwrap();
                check_plot(
                    &format!("{label}/{}", f.file_name().unwrap().to_string_lossy()),
                    &svg,
                );
                checked += 1;
            }
        }
    }
    // 9 plots per shipped controller (every one-family design and every family).
    assert!(
        checked >= 9 * common::shipped().len(),
        "{checked} plots checked"
    );
}

#[test]
fn sweep_maps_are_readable() {
    let g = common::generate("triple_x");
    let s = common::small_sweep(&g);
    for (file, svg) in modalgen::analysis::plots::sweep_maps(&g, &s).unwrap() {
        check_plot(&file, &svg);
    }
}

/// A plot area 50–390 × 10–250 with the given tick labels `(x, y, anchor, text)` and
/// legend rows `(colour, y)`, the legend box's left edge at `legend_x`.
fn toy_plot(labels: &[(f64, f64, &str, &str)], keys: &[(&str, f64)], legend_x: f64) -> String {
    let mut svg = String::from(
        r##"<svg width="600" height="300">
<polyline fill="none" opacity="1" stroke="#000000" stroke-width="1" points="50,10 50,250 "/>
<polyline fill="none" opacity="1" stroke="#000000" stroke-width="1" points="50,250 390,250 "/>
<polyline fill="none" opacity="1" stroke="#1F77B4" stroke-width="2" points="60,20 380,240 "/>
"##,
    );
    for (x, y, anchor, text) in labels {
        svg += &format!("<text x=\"{x}\" y=\"{y}\" text-anchor=\"{anchor}\">{text}</text>\n");
    }
    svg += &format!(
        "<rect x=\"{legend_x}\" y=\"20\" width=\"80\" height=\"60\" opacity=\"1\" fill=\"none\" \
         stroke=\"#000000\"/>\n"
    );
    for (colour, y) in keys {
        svg += &format!(
            "<polyline fill=\"none\" opacity=\"1\" stroke=\"{colour}\" stroke-width=\"2\" \
             points=\"{},{y} {},{y} \"/>\n<text x=\"{}\" y=\"{y}\" text-anchor=\"start\">k</text>\n",
            legend_x + 5.0,
            legend_x + 25.0,
            legend_x + 30.0
        );
    }
    svg + "</svg>"
}

fn refused(svg: String) -> bool {
    std::panic::catch_unwind(move || check_plot("toy", &svg)).is_err()
}

/// The checks can fail, each for its own reason; a well-made toy passes.
#[test]
fn the_checks_refuse_what_a_reader_could_not_read() {
    let y = |v: f64, t: &'static str| (40.0, v, "end", t);
    let x = |v: f64, t: &'static str| (v, 260.0, "middle", t);
    let x_ticks = [x(55.0, "0"), x(160.0, "1"), x(270.0, "2"), x(385.0, "3")];
    let with_x = |ys: &[(f64, f64, &'static str, &'static str)]| {
        let mut v = ys.to_vec();
        v.extend(x_ticks);
        v
    };
    let good = with_x(&[y(20.0, "3"), y(100.0, "2"), y(180.0, "1"), y(245.0, "0")]);
    let keys = [("#1F77B4", 30.0), ("#FF7F0E", 50.0)];
    assert!(!refused(toy_plot(&good, &keys, 450.0)), "a good plot");
    assert!(
        refused(toy_plot(&good, &keys, 300.0)),
        "the legend box on the data"
    );
    let alike = [("#1F77B4", 30.0), ("#1F77B4", 50.0)];
    assert!(refused(toy_plot(&good, &alike, 450.0)), "two keys alike");
    let bunched = with_x(&[y(20.0, "3"), y(40.0, "2"), y(60.0, "1")]);
    assert!(
        refused(toy_plot(&bunched, &keys, 450.0)),
        "labels at one end"
    );
    let repeated = with_x(&[y(20.0, "3"), y(100.0, "2"), y(180.0, "2"), y(245.0, "1")]);
    assert!(
        refused(toy_plot(&repeated, &keys, 450.0)),
        "a 1.5 printed as 2"
    );
    let two = with_x(&[y(20.0, "1"), y(245.0, "0")]);
    assert!(refused(toy_plot(&two, &keys, 450.0)), "two labels");
}
