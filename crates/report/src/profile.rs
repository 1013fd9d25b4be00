//! A velocity profile across the channel: the mean flow velocity v_x of each species against y, with the wall
//! surfaces marked, so that a plug (a flat central part) and the shear layers beside the walls can be seen.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::Figure;
use crate::walls::PALETTE;

/// One species' profile: (y, v_x) per bin.
pub struct SpeciesProfile {
    pub name: String,
    pub points: Vec<[f64; 2]>,
}

pub struct VelocityProfile {
    pub title: String,
    pub species: Vec<SpeciesProfile>,
    /// The y of the wall surfaces (troughs), drawn as vertical lines.
    pub walls: Vec<f64>,
    pub y_range: (f64, f64),
}

impl Figure for VelocityProfile {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        let vmax = self
            .species
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p[1]))
            .fold(0.0, f64::max);
        let top = if vmax > 0.0 { 1.1 * vmax } else { 1.0 };
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(self.y_range.0..self.y_range.1, 0.0..top)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("y / r_c")
            .y_desc("mean velocity v_x / (r_c/τ)")
            .label_style(("sans-serif", 16))
            .draw()
            .map_err(err)?;
        for &w in &self.walls {
            chart
                .draw_series(LineSeries::new([(w, 0.0), (w, top)], BLACK.stroke_width(1)))
                .map_err(err)?;
        }
        for (k, s) in self.species.iter().enumerate() {
            let colour = PALETTE[(2 * k) % PALETTE.len()];
            chart
                .draw_series(LineSeries::new(
                    s.points.iter().map(|p| (p[0], p[1])),
                    colour.stroke_width(2),
                ))
                .map_err(err)?
                .label(&s.name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x - 8, y), (x + 8, y)], colour.stroke_width(2))
                });
            chart
                .draw_series(
                    s.points
                        .iter()
                        .map(|p| Circle::new((p[0], p[1]), 3, colour.filled())),
                )
                .map_err(err)?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 16))
            .position(SeriesLabelPosition::LowerMiddle)
            .draw()
            .map_err(err)?;
        Ok(())
    }
}
