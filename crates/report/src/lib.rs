//! # plugflow-report: figures and tables for the report stages
//!
//! The last stage of the data flow (scene → engine → recorder → files → analysis → report): it turns numbers
//! that other stages computed into pictures, and knows nothing about how they were computed. Every figure is
//! written twice from one drawing, as PNG (for viewing) and SVG (for print), with labelled axes and units.
//!
//! - [`figure`]: the [`figure::Figure`] trait and [`figure::save`], which renders one to `stem.png` and
//!   `stem.svg`; PNG text needs a TrueType font, found once per process ([`figure::font_path`]).
//! - [`walls`]: a slice through a channel's wall: points coloured by species, and the analytic surfaces.
//! - [`profile`]: the mean velocity of each species across the channel (a run's `profile.csv`).

pub mod figure;
pub mod profile;
pub mod walls;

pub use figure::{Figure, ReportError, save};
