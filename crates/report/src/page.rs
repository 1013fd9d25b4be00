//! The report: one [`Page`] of sections (text, figures with their provenance, tables), written as
//! `report.md` for reading in a repository and as a static `index.html` for a browser, from the same content.
//!
//! The HTML page checks itself: when it has loaded, a script counts the figures that failed to load and writes
//! the count into `<body data-figures-loaded=… data-figures-broken=…>`, which a headless browser test reads
//! back (tests/pipeline/check.sh).

use std::fmt::Write as _;
use std::path::Path;

use crate::ReportError;

/// A figure of the report: `stem.png` and `stem.svg` beside the page.
#[derive(Clone, Debug)]
pub struct FigureRef {
    /// File name without extension, relative to the page.
    pub stem: String,
    pub caption: String,
    /// Where its numbers came from (run directories, manifest hashes, tables).
    pub provenance: String,
}

/// A table of text cells.
#[derive(Clone, Debug, Default)]
pub struct Table {
    pub caption: String,
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

#[derive(Clone, Debug, Default)]
pub struct Section {
    pub heading: String,
    /// Paragraphs of plain text.
    pub text: Vec<String>,
    pub tables: Vec<Table>,
    pub figures: Vec<FigureRef>,
}

#[derive(Clone, Debug, Default)]
pub struct Page {
    pub title: String,
    pub intro: Vec<String>,
    pub sections: Vec<Section>,
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn md_cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

impl Page {
    /// The Markdown text of the page.
    pub fn markdown(&self) -> String {
        let mut md = format!("# {}\n\n", self.title);
        for p in &self.intro {
            let _ = write!(md, "{p}\n\n");
        }
        for s in &self.sections {
            let _ = write!(md, "## {}\n\n", s.heading);
            for p in &s.text {
                let _ = write!(md, "{p}\n\n");
            }
            for t in &s.tables {
                if !t.caption.is_empty() {
                    let _ = write!(md, "**{}**\n\n", t.caption);
                }
                let _ = writeln!(
                    md,
                    "| {} |",
                    t.header
                        .iter()
                        .map(|h| md_cell(h))
                        .collect::<Vec<_>>()
                        .join(" | ")
                );
                let _ = writeln!(md, "|{}", " --- |".repeat(t.header.len()));
                for row in &t.rows {
                    let _ = writeln!(
                        md,
                        "| {} |",
                        row.iter()
                            .map(|c| md_cell(c))
                            .collect::<Vec<_>>()
                            .join(" | ")
                    );
                }
                md.push('\n');
            }
            for f in &s.figures {
                let _ = write!(
                    md,
                    "![{}]({}.png)\n\n*{}* ([SVG]({}.svg))\n\n<sub>Provenance: {}</sub>\n\n",
                    md_cell(&f.caption),
                    f.stem,
                    f.caption,
                    f.stem,
                    f.provenance
                );
            }
        }
        md
    }

    /// The static HTML page (no external resources: it opens from the file system).
    pub fn html(&self) -> String {
        let mut h = String::new();
        let _ = write!(
            h,
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n<style>\n\
             body {{ font-family: sans-serif; max-width: 1100px; margin: 2em auto; padding: 0 1em; color: #222; }}\n\
             table {{ border-collapse: collapse; margin: 1em 0; }}\n\
             td, th {{ border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: left; }}\n\
             th {{ background: #eee; }}\n\
             figure {{ margin: 1.5em 0; }} figure img {{ max-width: 100%; border: 1px solid #ddd; }}\n\
             figcaption {{ font-style: italic; }} .provenance {{ font-size: 0.8em; color: #666; }}\n\
             </style>\n</head>\n<body>\n<h1>{}</h1>\n",
            escape(&self.title),
            escape(&self.title)
        );
        for p in &self.intro {
            let _ = writeln!(h, "<p>{}</p>", escape(p));
        }
        for s in &self.sections {
            let _ = writeln!(h, "<h2>{}</h2>", escape(&s.heading));
            for p in &s.text {
                let _ = writeln!(h, "<p>{}</p>", escape(p));
            }
            for t in &s.tables {
                h.push_str("<table>\n");
                if !t.caption.is_empty() {
                    let _ = writeln!(h, "<caption>{}</caption>", escape(&t.caption));
                }
                h.push_str("<tr>");
                for c in &t.header {
                    let _ = write!(h, "<th>{}</th>", escape(c));
                }
                h.push_str("</tr>\n");
                for row in &t.rows {
                    h.push_str("<tr>");
                    for c in row {
                        let _ = write!(h, "<td>{}</td>", escape(c));
                    }
                    h.push_str("</tr>\n");
                }
                h.push_str("</table>\n");
            }
            for f in &s.figures {
                let _ = write!(
                    h,
                    "<figure>\n<img src=\"{stem}.png\" alt=\"{cap}\">\n<figcaption>{cap} \
                     (<a href=\"{stem}.svg\">SVG</a>)</figcaption>\n<p class=\"provenance\">Provenance: {prov}</p>\n</figure>\n",
                    stem = escape(&f.stem),
                    cap = escape(&f.caption),
                    prov = escape(&f.provenance)
                );
            }
        }
        h.push_str(
            "<script>\nwindow.addEventListener('load', function () {\n\
             \x20 var images = Array.prototype.slice.call(document.images);\n\
             \x20 var broken = images.filter(function (i) { return !(i.complete && i.naturalWidth > 0); });\n\
             \x20 document.body.setAttribute('data-figures-loaded', String(images.length - broken.length));\n\
             \x20 document.body.setAttribute('data-figures-broken', String(broken.length));\n\
             \x20 document.body.setAttribute('data-figures-broken-list', broken.map(function (i) { return i.getAttribute('src'); }).join(' '));\n\
             });\n</script>\n</body>\n</html>\n",
        );
        h
    }

    /// Writes `dir/report.md` and `dir/index.html`, each to a temporary name first.
    pub fn write(&self, dir: &Path) -> Result<(), ReportError> {
        std::fs::create_dir_all(dir).map_err(|error| ReportError::Directory {
            path: dir.to_path_buf(),
            error,
        })?;
        for (name, text) in [("report.md", self.markdown()), ("index.html", self.html())] {
            let path = dir.join(name);
            plugflow_schema::write_atomic(&path, text.as_bytes())
                .map_err(|error| ReportError::Directory { path, error })?;
        }
        Ok(())
    }
}
