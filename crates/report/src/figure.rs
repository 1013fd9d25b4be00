//! Rendering one drawing to PNG and SVG.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

/// What can go wrong while drawing or writing a figure.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(
        "no TrueType font for the PNG text: looked for {looked}; install the DejaVu fonts (Debian/Ubuntu: \
         fonts-dejavu-core) or point PLUGFLOW_FONT at a .ttf file"
    )]
    NoFont { looked: String },
    #[error("{path}: cannot read the font: {error}")]
    FontRead {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{path}: not a usable TrueType font")]
    BadFont { path: PathBuf },
    #[error("{path}: drawing failed: {message}")]
    Draw { path: PathBuf, message: String },
    #[error("{path}: cannot create the directory: {error}")]
    Directory {
        path: PathBuf,
        error: std::io::Error,
    },
}

/// A picture that can be drawn on any plotters backend.
pub trait Figure {
    /// Pixel size of the PNG; the SVG uses the same user units.
    fn size(&self) -> (u32, u32) {
        (1000, 700)
    }

    /// Draws the figure on `root`.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// Fonts tried in order after `PLUGFLOW_FONT`.
const FONTS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

/// The TrueType font the PNGs use: `PLUGFLOW_FONT`, or the first DejaVu Sans found.
pub fn font_path() -> Result<PathBuf, ReportError> {
    let candidates: Vec<PathBuf> = std::env::var_os("PLUGFLOW_FONT")
        .map(PathBuf::from)
        .into_iter()
        .chain(FONTS.iter().map(PathBuf::from))
        .collect();
    candidates
        .iter()
        .find(|p| p.is_file())
        .cloned()
        .ok_or_else(|| ReportError::NoFont {
            looked: candidates
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", "),
        })
}

/// Registers the font with plotters once per process (its registry wants bytes that live forever).
fn register_font() -> Result<(), String> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        let path = font_path().map_err(|e| e.to_string())?;
        let bytes = std::fs::read(&path).map_err(|error| {
            ReportError::FontRead {
                path: path.clone(),
                error,
            }
            .to_string()
        })?;
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        for style in [FontStyle::Normal, FontStyle::Bold, FontStyle::Italic] {
            plotters::style::register_font("sans-serif", style, bytes)
                .map_err(|_| ReportError::BadFont { path: path.clone() }.to_string())?;
        }
        Ok(())
    })
    .clone()
}

/// Draws `figure` to `stem.png` and `stem.svg` (creating the directory), and returns the two paths.
pub fn save(figure: &impl Figure, stem: &Path) -> Result<[PathBuf; 2], ReportError> {
    if let Some(dir) = stem.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|error| ReportError::Directory {
            path: dir.to_path_buf(),
            error,
        })?;
    }
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    let size = figure.size();
    let fail = |path: &Path| {
        let path = path.to_path_buf();
        move |message: String| ReportError::Draw { path, message }
    };
    register_font().map_err(fail(&png))?;
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| fail(&png)(e.to_string()))?;
        figure.draw(&root).map_err(fail(&png))?;
        root.present().map_err(|e| fail(&png)(e.to_string()))?;
    }
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| fail(&svg)(e.to_string()))?;
        figure.draw(&root).map_err(fail(&svg))?;
        root.present().map_err(|e| fail(&svg)(e.to_string()))?;
    }
    Ok([png, svg])
}
