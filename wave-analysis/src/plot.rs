//! PNG plots (plotters, bitmap backend, TrueType text through the system's fonts) with the
//! plotted data written beside each as CSV (`<name>.csv`: `series,x,y`, the axis labels in a
//! `#` comment line).

use plotters::prelude::*;
use std::path::Path;

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Style {
    /// Solid line.
    Line,
    /// Dashed line.
    Dashed,
    /// Filled circles at the points, no line.
    Points,
    /// Solid line with filled circles at the points.
    LinePoints,
}

/// One named series of (x, y) points.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text; an empty label continues the previous series (same colour, no legend
    /// entry).
    pub label: String,
    /// Points in axis units; non-finite ones are written to the CSV but not drawn.
    pub points: Vec<(f64, f64)>,
    /// How the points are drawn.
    pub style: Style,
}

impl Series {
    /// A series from its legend text, points and style.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>, style: Style) -> Self {
        Series {
            label: label.into(),
            points,
            style,
        }
    }
}

/// A figure: title, axis labels (with units) and series.
#[derive(Debug, Clone)]
pub struct Figure {
    /// Caption above the plot.
    pub title: String,
    /// Label of the x axis, with units (also in the CSV's `#` line).
    pub x_label: String,
    /// Label of the y axis, with units (also in the CSV's `#` line).
    pub y_label: String,
    /// Series in drawing order; the colour changes with each labelled series.
    pub series: Vec<Series>,
    /// Fixed y range, or None to fit the data.
    pub y_range: Option<(f64, f64)>,
}

const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.05 * lo.abs().max(1e-12)
    };
    (lo - pad, hi + pad)
}

impl Figure {
    /// A figure without series, its y range fitted to the data.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Figure {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            y_range: None,
        }
    }

    /// Adds a series (builder style).
    pub fn with(mut self, s: Series) -> Self {
        self.series.push(s);
        self
    }

    /// Writes `<png>` and the CSV beside it (same name, `.csv`). The CSV is written first,
    /// so the data survive a plotting failure (for instance a machine without fonts).
    pub fn save(&self, png: &Path) -> Result<(), String> {
        self.write_csv(&png.with_extension("csv"))
            .map_err(|e| format!("cannot write {}: {e}", png.with_extension("csv").display()))?;
        self.draw(png)
            .map_err(|e| format!("cannot draw {}: {e}", png.display()))
    }

    fn write_csv(&self, path: &Path) -> std::io::Result<()> {
        if let Some(d) = path.parent() {
            std::fs::create_dir_all(d)?;
        }
        let mut s = format!("# x: {}; y: {}\nseries,x,y\n", self.x_label, self.y_label);
        for series in &self.series {
            for (x, y) in &series.points {
                s.push_str(&format!("{},{x},{y}\n", series.label.replace(',', ";")));
            }
        }
        std::fs::write(path, s)
    }

    fn draw(&self, png: &Path) -> Result<(), Box<dyn std::error::Error>> {
        if let Some(d) = png.parent() {
            std::fs::create_dir_all(d)?;
        }
        let root = BitMapBackend::new(png, (900, 600)).into_drawing_area();
        root.fill(&WHITE)?;
        let xs = range(
            self.series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.0)),
        );
        let ys = self.y_range.unwrap_or_else(|| {
            range(
                self.series
                    .iter()
                    .flat_map(|s| s.points.iter().map(|p| p.1)),
            )
        });
        let mut chart = ChartBuilder::on(&root)
            .caption(&self.title, ("sans-serif", 24))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(xs.0..xs.1, ys.0..ys.1)?;
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18))
            .draw()?;
        let mut colour_index = 0usize;
        for (i, s) in self.series.iter().enumerate() {
            if i > 0 && !s.label.is_empty() {
                colour_index += 1;
            }
            let color = COLORS[colour_index % COLORS.len()];
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .copied()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect();
            let legend = match s.style {
                Style::Line | Style::LinePoints => {
                    chart.draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?
                }
                Style::Dashed => chart.draw_series(DashedLineSeries::new(
                    pts.clone(),
                    10,
                    6,
                    color.stroke_width(2),
                ))?,
                Style::Points => {
                    chart.draw_series(pts.iter().map(|&p| Circle::new(p, 5, color.filled())))?
                }
            };
            // A series without a label continues the previous one (same colour, no legend).
            if !s.label.is_empty() {
                legend.label(s.label.clone()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            }
            if s.style == Style::LinePoints {
                chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))?;
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 16))
            .draw()?;
        root.present()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_png_and_csv() {
        let dir_tmp = tempfile::tempdir().expect("a temporary folder");
        let dir = dir_tmp.path().to_path_buf();
        let png = dir.join("f.png");
        let f = Figure::new("test", "time t (s)", "elevation η (m)")
            .with(Series::new(
                "a",
                (0..50)
                    .map(|i| (i as f64 * 0.1, (i as f64 * 0.1).sin()))
                    .collect(),
                Style::Line,
            ))
            .with(Series::new(
                "b",
                vec![(1.0, 0.5), (2.0, 0.2)],
                Style::Points,
            ))
            .with(Series::new(
                "c",
                vec![(0.0, -0.5), (4.0, 0.5)],
                Style::Dashed,
            ));
        f.save(&png).unwrap();
        let bytes = std::fs::read(&png).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        let csv = std::fs::read_to_string(dir.join("f.csv")).unwrap();
        assert!(csv.starts_with("# x: time t (s); y: elevation η (m)\nseries,x,y\na,0,0\n"));
        std::fs::remove_dir_all(dir).unwrap();
    }
}
