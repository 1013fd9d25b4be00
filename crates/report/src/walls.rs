//! A slice through a channel's wall, in the x–y plane: the points of each species as dots, and the analytic
//! surfaces as lines, so that a reader can see what the wall generator built for a topology.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::Figure;

/// The points of one species in the slice.
pub struct SpeciesPoints {
    pub name: String,
    pub points: Vec<[f64; 2]>,
}

/// The picture: species' points, surface curves, and the window shown.
pub struct WallSlice {
    pub title: String,
    pub species: Vec<SpeciesPoints>,
    /// Each surface as a polyline in (x, y).
    pub surfaces: Vec<Vec<[f64; 2]>>,
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
}

/// Colours by species order: wall points dark, mobile species bright.
pub(crate) const PALETTE: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(90, 90, 90),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
];

impl Figure for WallSlice {
    fn size(&self) -> (u32, u32) {
        let (w, h) = (
            self.x_range.1 - self.x_range.0,
            self.y_range.1 - self.y_range.0,
        );
        // Equal scales on both axes, plus room for the labels.
        let width = 1100u32;
        let plot = (width - 120) as f64;
        (width, (plot * h / w) as u32 + 150)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(
                self.x_range.0..self.x_range.1,
                self.y_range.0..self.y_range.1,
            )
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("x / r_c")
            .y_desc("y / r_c")
            .label_style(("sans-serif", 16))
            .light_line_style(WHITE)
            .draw()
            .map_err(err)?;
        for (k, s) in self.species.iter().enumerate() {
            let colour = PALETTE[k % PALETTE.len()];
            chart
                .draw_series(
                    s.points
                        .iter()
                        .map(|p| Circle::new((p[0], p[1]), 3, colour.filled())),
                )
                .map_err(err)?
                .label(format!("{} ({} points)", s.name, s.points.len()))
                .legend(move |(x, y)| Circle::new((x, y), 4, colour.filled()));
        }
        for (k, surface) in self.surfaces.iter().enumerate() {
            let series = chart
                .draw_series(LineSeries::new(
                    surface.iter().map(|p| (p[0], p[1])),
                    BLACK.stroke_width(2),
                ))
                .map_err(err)?;
            if k == 0 {
                series.label("surface").legend(|(x, y)| {
                    PathElement::new(vec![(x - 8, y), (x + 8, y)], BLACK.stroke_width(2))
                });
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 16))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(err)?;
        Ok(())
    }
}
