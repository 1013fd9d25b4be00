//! The one chart every report figure is drawn with: series of (x, y) points against labelled axes with units,
//! each series a line, markers (with optional error bars), or a fit drawn dashed in its data's colour. The
//! report stages build a [`Chart`] from analysis tables; nothing here knows where the numbers came from.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::Figure;

/// Distinct colours for series (matplotlib's tab10).
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(23, 190, 207),
    RGBColor(127, 127, 127),
];

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Style {
    /// Markers joined by a line (a measured profile).
    LinePoints,
    /// Markers alone (one value per run).
    Points,
    /// A dashed line (a fit or a reference curve).
    Dashed,
    /// A thin solid line (a reference level).
    Line,
}

/// One series.
#[derive(Clone, Debug)]
pub struct Series {
    pub label: String,
    pub points: Vec<[f64; 2]>,
    /// Standard errors of y, drawn as bars (same length as `points`).
    pub errors: Option<Vec<f64>>,
    pub style: Style,
    /// Index into the palette; a fit uses its data's colour.
    pub colour: usize,
    /// Marker radius in pixels (markers of different sizes tell apart the series of a map).
    pub marker: u32,
}

impl Series {
    pub fn new(
        label: impl Into<String>,
        points: Vec<[f64; 2]>,
        style: Style,
        colour: usize,
    ) -> Self {
        Self {
            label: label.into(),
            points,
            errors: None,
            style,
            colour,
            marker: 4,
        }
    }

    pub fn with_errors(mut self, errors: Vec<f64>) -> Self {
        self.errors = Some(errors);
        self
    }

    fn finite(&self) -> impl Iterator<Item = (usize, [f64; 2])> + '_ {
        self.points
            .iter()
            .copied()
            .enumerate()
            .filter(|(_, p)| p[0].is_finite() && p[1].is_finite())
    }
}

/// A chart: title, axes with units, series, optional vertical markers (wall surfaces, a plug's edges).
#[derive(Clone, Debug, Default)]
pub struct Chart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// x positions of thin vertical lines.
    pub vlines: Vec<f64>,
    /// Axis ranges; computed from the data (with a margin) where not given.
    pub x_range: Option<(f64, f64)>,
    pub y_range: Option<(f64, f64)>,
    /// Names for integer y values (a map of categories, e.g. one row per integrator).
    pub y_categories: Vec<String>,
    /// A line of text above the chart (what the paper shows for comparison, or why a series is missing).
    pub note: Option<String>,
    /// Where the legend goes (default upper right).
    pub legend: Legend,
}

/// Corner of the legend box.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Legend {
    #[default]
    UpperRight,
    UpperLeft,
    LowerRight,
    LowerLeft,
    LowerMiddle,
}

fn span(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return None;
    }
    let pad = if hi > lo {
        0.06 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1.0)
    };
    Some((lo - pad, hi + pad))
}

impl Chart {
    /// A chart with the given title and axis labels and no series yet.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            ..Self::default()
        }
    }

    /// Whether any series has a point to draw: a figure without one says so instead of drawing empty axes.
    pub fn is_empty(&self) -> bool {
        self.series.iter().all(|s| s.finite().next().is_none())
    }

    fn ranges(&self) -> ((f64, f64), (f64, f64)) {
        let x = self.x_range.or_else(|| {
            span(
                self.series
                    .iter()
                    .flat_map(|s| s.finite().map(|(_, p)| p[0]))
                    .chain(self.vlines.iter().copied()),
            )
        });
        let y = self.y_range.or_else(|| {
            span(self.series.iter().flat_map(|s| {
                s.finite().flat_map(move |(i, p)| {
                    let e = s.errors.as_ref().map_or(0.0, |e| e[i]);
                    let e = if e.is_finite() { e } else { 0.0 };
                    [p[1] - e, p[1] + e]
                })
            }))
        });
        (x.unwrap_or((0.0, 1.0)), y.unwrap_or((0.0, 1.0)))
    }
}

impl Figure for Chart {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        let ((x0, x1), (y0, y1)) = self.ranges();
        let area = match &self.note {
            Some(note) => {
                let (top, rest) = root.split_vertically(40);
                top.draw(&Text::new(
                    note.as_str(),
                    (70, 12),
                    ("sans-serif", 16).into_font().color(&RGBColor(90, 90, 90)),
                ))
                .map_err(err)?;
                rest
            }
            None => root.clone(),
        };
        let mut chart = ChartBuilder::on(&area)
            .caption(&self.title, ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(if self.y_categories.is_empty() {
                80
            } else {
                230
            })
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        let categories = &self.y_categories;
        let y_format = |v: &f64| {
            if categories.is_empty() {
                format!("{v}")
            } else {
                let k = v.round();
                if (v - k).abs() < 1e-6 && k >= 0.0 && (k as usize) < categories.len() {
                    categories[k as usize].clone()
                } else {
                    String::new()
                }
            }
        };
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18));
        if !categories.is_empty() {
            mesh.y_labels(4 * categories.len() + 1)
                .y_label_formatter(&y_format);
        }
        mesh.draw().map_err(err)?;
        for &v in &self.vlines {
            chart
                .draw_series(LineSeries::new(
                    [(v, y0), (v, y1)],
                    RGBColor(150, 150, 150).stroke_width(1),
                ))
                .map_err(err)?;
        }
        for s in &self.series {
            let colour = PALETTE[s.colour % PALETTE.len()];
            let points: Vec<(f64, f64)> = s.finite().map(|(_, p)| (p[0], p[1])).collect();
            if points.is_empty() {
                continue;
            }
            let marker = s.marker;
            let legend_line = move |(x, y): (i32, i32)| {
                PathElement::new(vec![(x - 10, y), (x + 10, y)], colour.stroke_width(2))
            };
            let legend_dot = move |(x, y): (i32, i32)| Circle::new((x, y), marker, colour.filled());
            match s.style {
                Style::LinePoints | Style::Line => {
                    let width = if s.style == Style::Line { 1 } else { 2 };
                    let drawn = chart
                        .draw_series(LineSeries::new(
                            points.iter().copied(),
                            colour.stroke_width(width),
                        ))
                        .map_err(err)?;
                    if !s.label.is_empty() {
                        drawn.label(&s.label).legend(legend_line);
                    }
                }
                Style::Dashed => {
                    let drawn = chart
                        .draw_series(DashedLineSeries::new(
                            points.iter().copied(),
                            8,
                            5,
                            colour.stroke_width(2),
                        ))
                        .map_err(err)?;
                    if !s.label.is_empty() {
                        drawn.label(&s.label).legend(legend_line);
                    }
                }
                Style::Points => {}
            }
            if matches!(s.style, Style::LinePoints | Style::Points) {
                let drawn = chart
                    .draw_series(
                        points
                            .iter()
                            .map(|&p| Circle::new(p, marker, colour.filled())),
                    )
                    .map_err(err)?;
                if s.style == Style::Points && !s.label.is_empty() {
                    drawn.label(&s.label).legend(legend_dot);
                }
                if let Some(errors) = &s.errors {
                    let bars = s.finite().filter_map(|(i, p)| {
                        let e = errors[i];
                        (e.is_finite() && e > 0.0).then(|| {
                            ErrorBar::new_vertical(
                                p[0],
                                p[1] - e,
                                p[1],
                                p[1] + e,
                                colour.stroke_width(1),
                                6,
                            )
                        })
                    });
                    chart.draw_series(bars).map_err(err)?;
                }
            }
        }
        if self.series.iter().any(|s| !s.label.is_empty()) {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 15))
                .position(match self.legend {
                    Legend::UpperRight => SeriesLabelPosition::UpperRight,
                    Legend::UpperLeft => SeriesLabelPosition::UpperLeft,
                    Legend::LowerRight => SeriesLabelPosition::LowerRight,
                    Legend::LowerLeft => SeriesLabelPosition::LowerLeft,
                    Legend::LowerMiddle => SeriesLabelPosition::LowerMiddle,
                })
                .draw()
                .map_err(err)?;
        }
        Ok(())
    }
}
