//! What a reader can check in the plots, checked in the SVG text itself (an independent
//! parser of what plotters wrote, not the plotting code's own description): every axis has
//! at least three labelled ticks spread over its whole length; the legend box lies outside
//! every plot area and every series lies inside one; no two legend keys look alike (colour,
//! width and dash pattern, or marker and colour).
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
        let y_labels: Vec<f64> = texts
            .iter()
            .filter(|t| t.attr("text-anchor") == "end")
            .filter(|t| (a.x0 - 20.0..a.x0).contains(&t.num("x")))
            .map(|t| t.num("y"))
            .filter(|y| (a.y0 - 2.0..=a.y1 + 2.0).contains(y))
            .collect();
        let x_labels: Vec<f64> = texts
            .iter()
            .filter(|t| t.attr("text-anchor") == "middle")
            .filter(|t| (a.y1..a.y1 + 20.0).contains(&t.num("y")))
            .map(|t| t.num("x"))
            .filter(|x| (a.x0 - 2.0..=a.x1 + 2.0).contains(x))
            .collect();
        for (axis, mut at, (lo, hi)) in
            [("y", y_labels, (a.y0, a.y1)), ("x", x_labels, (a.x0, a.x1))]
        {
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
    // Every drawn series (lines, dots, markers) outside the legend lies in a plot area.
    let ticks_and_axes = |e: &Element| black_segment(e).is_some();
    for e in els {
        let points = match e.tag.as_str() {
            "polyline" | "polygon" => e.points(),
            "circle" => vec![(e.num("cx"), e.num("cy"))],
            _ => continue,
        };
        if points.iter().all(|p| legend.contains(*p, 0.0)) || ticks_and_axes(e) {
            continue;
        }
        for p in points {
            assert!(
                areas.iter().any(|a| a.contains(p, 3.0)),
                "{name}: a {} point {p:?} outside every plot area",
                e.tag
            );
        }
    }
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
    for design in common::shipped() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("generated")
            .join(&design)
            .join("plots");
        let mut files: Vec<_> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .map(|e| e.unwrap().path())
            .collect();
        files.sort();
        for f in files {
            let svg = std::fs::read_to_string(&f).unwrap();
            check_plot(
                &format!("{design}/{}", f.file_name().unwrap().to_string_lossy()),
                &svg,
            );
            checked += 1;
        }
    }
    // 9 plots per shipped pendulum design (3 of them).
    assert!(checked >= 27, "{checked} plots checked");
}

#[test]
fn sweep_maps_are_readable() {
    use modalgen::analysis::sweep;
    let g = common::generate("triple_x");
    let s = sweep::run(
        &g,
        &sweep::Options {
            r1: sweep::parse_grid("0.005:0.02:3").unwrap(),
            r2: sweep::parse_grid("1:10:2").unwrap(),
            trials: 0,
            seed: 1,
        },
    )
    .unwrap();
    for (file, svg) in modalgen::analysis::plots::sweep_maps(&g, &s).unwrap() {
        check_plot(&file, &svg);
    }
}

/// The checks can fail: the plot of the previous version, with its legend inside the plot
/// area and two series in one colour, is refused.
#[test]
fn the_checks_refuse_a_legend_on_the_data() {
    let svg = r##"<svg width="400" height="300">
<polyline fill="none" opacity="1" stroke="#000000" stroke-width="1" points="50,10 50,250 "/>
<polyline fill="none" opacity="1" stroke="#000000" stroke-width="1" points="50,250 390,250 "/>
<polyline fill="none" opacity="1" stroke="#1F77B4" stroke-width="2" points="60,20 380,240 "/>
<rect x="300" y="20" width="80" height="40" opacity="1" fill="none" stroke="#000000"/>
<polyline fill="none" opacity="1" stroke="#1F77B4" stroke-width="2" points="305,30 325,30 "/>
<text x="330" y="30" text-anchor="start">a</text>
</svg>"##;
    let els = elements(svg);
    let areas = plot_areas(&els);
    assert_eq!(areas.len(), 1);
    let refused = std::panic::catch_unwind(|| check_legend("bad", &els, &areas));
    assert!(refused.is_err());
    let refused = std::panic::catch_unwind(|| check_ticks("bad", &els, &areas));
    assert!(refused.is_err(), "no tick labels at all");
}
