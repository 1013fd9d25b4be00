//! # plugflow-report: figures and tables for the report stages
//!
//! The last stage of the data flow (scene → engine → recorder → files → analysis → report): it turns numbers
//! that other stages computed into pictures, and knows nothing about how they were computed. Every figure is
//! written twice from one drawing, as PNG (for viewing) and SVG (for print), with labelled axes and units.
//!
//! - [`figure`]: the [`figure::Figure`] trait and [`figure::save`], which renders one to `stem.png` and
//!   `stem.svg`; PNG text needs a TrueType font, found once per process ([`figure::font_path`]).
//! - [`chart`]: the chart every report figure is drawn with (series as lines, markers with error bars, dashed
//!   fits) against labelled axes with units.
//! - [`page`]: the report itself, `report.md` and a static `index.html` from the same sections.
//! - [`paper`]: the published numbers of Chatterjee & Heine (2010) the report compares with.
//! - [`walls`]: a slice through a channel's wall: points coloured by species, and the analytic surfaces.
//! - [`profile`]: the mean velocity of each species across the channel (a run's `profile.csv`).

pub mod chart;
pub mod figure;
pub mod page;
pub mod paper;
pub mod profile;
pub mod walls;

pub use chart::{Chart, Legend, Series, Style};
pub use figure::{Figure, ReportError, save};
