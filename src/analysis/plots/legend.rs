//! Line styles that tell series apart, and the legend drawn beside the plot area (never on
//! the data).
//!
//! A style is a colour and a dash pattern: [`LineStyle::nth`] gives 8 colours × 5 dash
//! patterns = 40 distinct styles before any repeats; [`LineStyle::grouped`] gives a colour
//! per group and a dash pattern per member of it (modal solid / classic dashed, a mode's
//! sensors told apart by dash). The legend is a column of keys and labels in its own strip
//! to the right of the chart ([`with_legend`]), so it cannot cover a series.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::plot_err;
use crate::Error;

pub(super) const COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// Colour of reference marks (requirements, bands, boundaries), and of a plot's totals.
pub(super) const MARK: RGBColor = RGBColor(0, 0, 0);

/// A dash pattern: (dash, gap) in pixels, or solid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Dash {
    Solid,
    Dashed,
    Dotted,
    Long,
    Short,
}

impl Dash {
    const ALL: [Dash; 5] = [
        Dash::Solid,
        Dash::Dashed,
        Dash::Dotted,
        Dash::Long,
        Dash::Short,
    ];

    fn pattern(self) -> Option<(u32, u32)> {
        match self {
            Dash::Solid => None,
            Dash::Dashed => Some((7, 4)),
            Dash::Dotted => Some((2, 3)),
            Dash::Long => Some((14, 4)),
            Dash::Short => Some((4, 2)),
        }
    }
}

/// The `k`-th dash pattern (solid first), cycling.
pub(super) fn dash(k: usize) -> Dash {
    Dash::ALL[k % Dash::ALL.len()]
}

/// How a line series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct LineStyle {
    pub colour: RGBColor,
    pub dash: Dash,
    pub width: u32,
}

impl LineStyle {
    pub(super) fn new(colour: RGBColor, dash: Dash, width: u32) -> LineStyle {
        LineStyle {
            colour,
            dash,
            width,
        }
    }

    /// The `k`-th of the distinct styles: every colour solid, then every colour dashed, …
    /// (40 before a repeat; beyond that the width alternates, so 80 are distinct).
    pub(super) fn nth(k: usize) -> LineStyle {
        let per_width = COLOURS.len() * Dash::ALL.len();
        LineStyle::new(
            COLOURS[k % COLOURS.len()],
            Dash::ALL[(k / COLOURS.len()) % Dash::ALL.len()],
            2 + ((k / per_width) % 2) as u32,
        )
    }

    /// Colour by `group`, dash pattern by `member` (distinct while member < 5 and group < 8).
    pub(super) fn grouped(group: usize, member: usize) -> LineStyle {
        LineStyle::new(
            COLOURS[group % COLOURS.len()],
            Dash::ALL[member % Dash::ALL.len()],
            2,
        )
    }

    fn shape(self) -> ShapeStyle {
        self.colour.stroke_width(self.width)
    }
}

/// `styles` as given when no two are alike, else [`LineStyle::nth`] for each: the grouping
/// by colour and dash (by mode, by channel) runs out for large designs (more than 8 modes,
/// more than 5 channels), and then telling every series apart matters more. Distinct up to
/// 40 series.
pub(super) fn distinct(styles: Vec<LineStyle>) -> Vec<LineStyle> {
    let clash = styles.iter().enumerate().any(|(i, a)| {
        styles[i + 1..]
            .iter()
            .any(|b| a.colour == b.colour && a.dash == b.dash)
    });
    if clash {
        (0..styles.len()).map(LineStyle::nth).collect()
    } else {
        styles
    }
}

/// What a legend row shows before its label.
#[derive(Clone, Copy, Debug)]
pub(super) enum Key {
    Line(LineStyle),
    Dot(RGBColor, u32),
    Triangle(RGBColor, u32),
}

/// One legend row.
#[derive(Clone, Debug)]
pub(super) struct Entry {
    pub label: String,
    pub key: Key,
}

impl Entry {
    pub(super) fn line(label: impl Into<String>, style: LineStyle) -> Entry {
        Entry {
            label: label.into(),
            key: Key::Line(style),
        }
    }
}

/// Draw `points` as a line in `style` on `chart`.
pub(super) fn draw_line<DB, X, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    points: Vec<(f64, f64)>,
    style: LineStyle,
) -> Result<(), Error>
where
    DB: DrawingBackend,
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    match style.dash.pattern() {
        None => chart
            .draw_series(LineSeries::new(points, style.shape()))
            .map(|_| ())
            .map_err(plot_err),
        Some((dash, gap)) => chart
            .draw_series(DashedLineSeries::new(points, dash, gap, style.shape()))
            .map(|_| ())
            .map_err(plot_err),
    }
}

const ROW_PX: i32 = 17;
const FONT_PX: u32 = 12;
/// Width of a label character: plotters writes a 12 px font as 9.7 px, whose sans-serif
/// capitals and digits are up to ~7 px wide and lower-case letters ~5.5 px on average.
fn char_px(c: char) -> f64 {
    if c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_' {
        7.0
    } else {
        5.8
    }
}
const KEY_PX: i32 = 28;
const PAD_PX: i32 = 8;

/// Width of one legend column for `entries` (key, label, padding), in pixels.
fn column_width(entries: &[Entry]) -> u32 {
    let text = entries
        .iter()
        .map(|e| e.label.chars().map(char_px).sum::<f64>())
        .fold(0.0f64, f64::max);
    (3 * PAD_PX + KEY_PX) as u32 + text.ceil() as u32
}

/// Legend rows that fit one column of a canvas `height` pixels high.
fn rows_per_column(height: u32) -> usize {
    ((height as i32 - LEGEND_TOP - 2 * PAD_PX) / ROW_PX).max(1) as usize
}

/// Distance of the legend box from the top of the canvas, pixels.
const LEGEND_TOP: i32 = 40;

/// A `size` canvas with a legend strip on its right: calls `draw` with the area left of the
/// strip (`size` itself), then draws `entries` in the strip, top-aligned, in as many columns
/// as the height needs.
pub(super) fn with_legend(
    size: (u32, u32),
    entries: &[Entry],
    draw: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> Result<(), Error>,
) -> Result<String, Error> {
    let columns = entries.len().div_ceil(rows_per_column(size.1)) as u32;
    let strip = columns * column_width(entries);
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (size.0 + strip, size.1)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let (chart_area, legend_area) = root.split_horizontally(size.0);
        draw(&chart_area)?;
        if !entries.is_empty() {
            draw_legend(&legend_area, entries)?;
        }
        root.present().map_err(plot_err)?;
    }
    Ok(out)
}

/// The legend: a framed box from the top of `area`, a row per entry, filled column by
/// column.
fn draw_legend(area: &DrawingArea<SVGBackend<'_>, Shift>, entries: &[Entry]) -> Result<(), Error> {
    let (w, h) = area.dim_in_pixel();
    let fits = rows_per_column(h);
    let rows = entries.len().min(fits);
    let column = column_width(entries) as i32;
    let bottom = LEGEND_TOP + 2 * PAD_PX + ROW_PX * rows as i32 - ROW_PX / 2;
    let right = w as i32 - PAD_PX;
    area.draw(&Rectangle::new([(0, LEGEND_TOP), (right, bottom)], BLACK))
        .map_err(plot_err)?;
    let font = ("sans-serif", FONT_PX).into_font();
    for (k, e) in entries.iter().enumerate() {
        let y = LEGEND_TOP + PAD_PX + ROW_PX / 2 + ROW_PX * (k % fits) as i32;
        let x0 = PAD_PX + column * (k / fits) as i32;
        let x1 = x0 + KEY_PX;
        match e.key {
            Key::Line(s) => match s.dash.pattern() {
                None => area
                    .draw(&PathElement::new(vec![(x0, y), (x1, y)], s.shape()))
                    .map_err(plot_err)?,
                Some((dash, gap)) => {
                    let mut x = x0;
                    while x < x1 {
                        let end = (x + dash as i32).min(x1);
                        area.draw(&PathElement::new(vec![(x, y), (end, y)], s.shape()))
                            .map_err(plot_err)?;
                        x = end + gap as i32;
                    }
                }
            },
            Key::Dot(c, r) => area
                .draw(&Circle::new(((x0 + x1) / 2, y), r, c.filled()))
                .map_err(plot_err)?,
            Key::Triangle(c, r) => area
                .draw(&TriangleMarker::new(((x0 + x1) / 2, y), r, c.filled()))
                .map_err(plot_err)?,
        }
        area.draw(&Text::new(
            e.label.clone(),
            (x1 + PAD_PX, y - FONT_PX as i32 / 2),
            font.clone(),
        ))
        .map_err(plot_err)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn alike(a: &LineStyle, b: &LineStyle) -> bool {
        a.colour == b.colour && a.dash == b.dash
    }

    /// The first 40 styles are pairwise distinct; a grouping that repeats (10 modes × 6
    /// channels) is replaced by distinct styles, one that does not is kept.
    #[test]
    fn styles_are_distinct_up_to_forty_series() {
        let nth: Vec<LineStyle> = (0..40).map(LineStyle::nth).collect();
        for (i, a) in nth.iter().enumerate() {
            assert!(nth[i + 1..].iter().all(|b| !alike(a, b)), "style {i}");
        }
        let grouped: Vec<LineStyle> = (0..10)
            .flat_map(|m| (0..4).map(move |c| LineStyle::grouped(m, c)))
            .collect();
        let fixed = distinct(grouped.clone());
        assert_ne!(fixed, grouped, "10 modes repeat the 8 colours");
        for (i, a) in fixed.iter().enumerate() {
            assert!(fixed[i + 1..].iter().all(|b| !alike(a, b)), "series {i}");
        }
        let fine: Vec<LineStyle> = (0..6).map(|m| LineStyle::grouped(m, 1)).collect();
        assert_eq!(distinct(fine.clone()), fine);
    }

    /// A legend longer than one column's height gets more columns: every label is drawn,
    /// and the strip widens by a column.
    #[test]
    fn a_long_legend_takes_columns_and_drops_no_row() {
        let entries: Vec<Entry> = (0..50)
            .map(|k| Entry::line(format!("series {k:02}"), LineStyle::nth(k % 40)))
            .collect();
        let svg = with_legend((400, 600), &entries, |_| Ok(())).unwrap();
        for k in 0..50 {
            assert!(
                svg.contains(&format!(">\nseries {k:02}\n<")),
                "series {k} drawn"
            );
        }
        let one = with_legend((400, 600), &entries[..10], |_| Ok(())).unwrap();
        let width = |s: &str| -> u32 {
            let w = s.split("width=\"").nth(1).unwrap();
            w[..w.find('"').unwrap()].parse().unwrap()
        };
        assert!(rows_per_column(600) < 50);
        assert_eq!(width(&svg) - 400, 2 * (width(&one) - 400));
    }
}
