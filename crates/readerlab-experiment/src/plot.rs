//! Figures with `plotters`: one line per setting with its standard-error band, as PNG and SVG.
//!
//! Text needs a TrueType font, read at run time (no system library at build time): the file
//! `READERLAB_FONT` names, else DejaVu Sans where Debian's `fonts-dejavu-core` puts it.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::curves::Curve;

/// One line of a figure.
pub struct Line<'a> {
    pub label: &'a str,
    pub curve: &'a Curve,
    /// Dashed, without a band (e.g. experience priority beside demonstration priority).
    pub dashed: bool,
    /// The colour index (lines of the same setting share it).
    pub colour: usize,
}

/// A figure: title, axis labels, lines, and optional horizontal reference lines.
pub struct Figure<'a> {
    pub title: String,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub lines: Vec<Line<'a>>,
    pub reference: Vec<(String, f64)>,
    pub log_y: bool,
}

const FONT_PATHS: &[&str] =
    &["/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", "/usr/share/fonts/TTF/DejaVuSans.ttf", "/usr/share/fonts/dejavu/DejaVuSans.ttf"];

fn font_setup() -> Result<(), String> {
    static FONT: OnceLock<Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let candidates: Vec<PathBuf> = std::env::var_os("READERLAB_FONT").map(PathBuf::from).into_iter().chain(FONT_PATHS.iter().map(PathBuf::from)).collect();
        let path = candidates.iter().find(|p| p.exists()).ok_or_else(|| {
            format!(
                "no font for the plots' text: install Debian's fonts-dejavu-core, or set READERLAB_FONT to a .ttf file (looked in {})",
                FONT_PATHS.join(", ")
            )
        })?;
        let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).map_err(|_| format!("{}: not a TrueType font readerlab can use", path.display()))
    })
    .clone()
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

fn draw<DB: DrawingBackend>(area: DrawingArea<DB, Shift>, figure: &Figure<'_>) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    area.fill(&WHITE).map_err(err)?;
    let episodes = figure.lines.iter().map(|l| l.curve.mean.len()).max().unwrap_or(1).max(2);
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for line in &figure.lines {
        for (m, s) in line.curve.mean.iter().zip(&line.curve.stderr) {
            if m.is_finite() && (!figure.log_y || *m > 0.0) {
                lo = lo.min(m - s);
                hi = hi.max(m + s);
            }
        }
    }
    for (_, y) in &figure.reference {
        lo = lo.min(*y);
        hi = hi.max(*y);
    }
    if !lo.is_finite() || !hi.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    if hi - lo < 1e-9 {
        hi = lo + 1.0;
    }
    let pad = 0.05 * (hi - lo);
    let mut chart = ChartBuilder::on(&area);
    chart.caption(&figure.title, ("sans-serif", 22)).margin(12).x_label_area_size(40).y_label_area_size(64);
    let x_range = 1.0..episodes as f64;
    if figure.log_y {
        let lo = lo.max(1e-6);
        let mut c = chart.build_cartesian_2d(x_range, (lo * 0.8..hi * 1.25).log_scale()).map_err(err)?;
        c.configure_mesh().x_desc(figure.x_label).y_desc(figure.y_label).label_style(("sans-serif", 14)).draw().map_err(err)?;
        series(&mut c, figure, true)?;
        c.configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(err)?;
    } else {
        let mut c = chart.build_cartesian_2d(x_range, (lo - pad)..(hi + pad)).map_err(err)?;
        c.configure_mesh().x_desc(figure.x_label).y_desc(figure.y_label).label_style(("sans-serif", 14)).draw().map_err(err)?;
        series(&mut c, figure, false)?;
        c.configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(SeriesLabelPosition::LowerRight)
            .draw()
            .map_err(err)?;
    }
    area.present().map_err(err)?;
    Ok(())
}

fn series<DB: DrawingBackend, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, Y>>,
    figure: &Figure<'_>,
    log_y: bool,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
    Y: Ranged<ValueType = f64>,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let keep = |v: f64| v.is_finite() && (!log_y || v > 0.0);
    for line in &figure.lines {
        let colour = PALETTE[line.colour % PALETTE.len()];
        let c = &line.curve;
        let points: Vec<(f64, f64)> = c.mean.iter().enumerate().filter(|(_, m)| keep(**m)).map(|(i, &m)| ((i + 1) as f64, m)).collect();
        if !line.dashed {
            let mut band: Vec<(f64, f64)> =
                c.mean.iter().zip(&c.stderr).enumerate().filter(|(_, (m, _))| keep(**m)).map(|(i, (m, s))| ((i + 1) as f64, m + s)).collect();
            let lower: Vec<(f64, f64)> = c
                .mean
                .iter()
                .zip(&c.stderr)
                .enumerate()
                .filter(|(_, (m, s))| keep(**m) && keep(**m - **s))
                .map(|(i, (m, s))| ((i + 1) as f64, m - s))
                .collect();
            band.extend(lower.into_iter().rev());
            if band.len() > 2 {
                chart.draw_series(std::iter::once(Polygon::new(band, colour.mix(0.2).filled()))).map_err(err)?;
            }
            chart
                .draw_series(LineSeries::new(points, colour.stroke_width(2)))
                .map_err(err)?
                .label(line.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2)));
        } else {
            chart
                .draw_series(DashedLineSeries::new(points, 6, 4, colour.stroke_width(2)))
                .map_err(err)?
                .label(line.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(1)));
        }
    }
    let last = figure.lines.iter().map(|l| l.curve.mean.len()).max().unwrap_or(1).max(2) as f64;
    for (label, y) in &figure.reference {
        let y = *y;
        chart
            .draw_series(DashedLineSeries::new(vec![(1.0, y), (last, y)], 3, 3, BLACK.stroke_width(1)))
            .map_err(err)?
            .label(label.as_str())
            .legend(move |(x, yy)| PathElement::new(vec![(x, yy), (x + 18, yy)], BLACK.stroke_width(1)));
    }
    Ok(())
}

/// `DIR/.NAME.partial-PID-N.EXT` beside `path`: unique to this process and to this call (N counts
/// the calls), and still ending in `EXT`, which the image backend reads the format from.
pub(crate) fn temporary_beside(path: &Path, ext: &str) -> PathBuf {
    static CALLS: AtomicU64 = AtomicU64::new(0);
    let call = CALLS.fetch_add(1, Ordering::Relaxed);
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.partial-{}-{call}.{ext}", std::process::id()))
}

/// Write `<stem>.png` and `<stem>.svg`.
pub fn write(figure: &Figure<'_>, stem: &Path) -> Result<(), String> {
    font_setup()?;
    if let Some(parent) = stem.parent() {
        std::fs::create_dir_all(parent).map_err(|e| format!("{}: {e}", parent.display()))?;
    }
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    // Drawn under temporary names, then renamed: a reader never sees half a figure. The names are
    // unique to this write, so two processes finishing the same experiment at once (two
    // `--jobs 1` workers on one folder) do not rename each other's files away.
    let png_tmp = temporary_beside(&png, "png");
    let svg_tmp = temporary_beside(&svg, "svg");
    draw(BitMapBackend::new(&png_tmp, (1000, 620)).into_drawing_area(), figure).map_err(|e| format!("{}: {e}", png.display()))?;
    draw(SVGBackend::new(&svg_tmp, (1000, 620)).into_drawing_area(), figure).map_err(|e| format!("{}: {e}", svg.display()))?;
    std::fs::rename(&png_tmp, &png).map_err(|e| format!("{}: {e}", png.display()))?;
    std::fs::rename(&svg_tmp, &svg).map_err(|e| format!("{}: {e}", svg.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Writers that finish together (two workers of one experiment, or threads here) each leave a
    /// whole figure and no temporary file; with one shared temporary name, one of them failed.
    #[test]
    fn concurrent_writes_of_one_figure_all_succeed() {
        let dir = std::env::temp_dir().join(format!("readerlab-plot-race-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let curve = Curve { mean: vec![0.0, 1.0, 0.5, 2.0], stderr: vec![0.1; 4], runs: vec![2; 4] };
        let stem = dir.join("race");
        std::thread::scope(|scope| {
            let workers: Vec<_> = (0..6)
                .map(|_| {
                    scope.spawn(|| {
                        let figure = Figure {
                            title: "race".into(),
                            x_label: "episode",
                            y_label: "return",
                            lines: vec![Line { label: "a", curve: &curve, dashed: false, colour: 0 }],
                            reference: Vec::new(),
                            log_y: false,
                        };
                        (0..3).map(|_| write(&figure, &stem)).collect::<Result<Vec<_>, _>>()
                    })
                })
                .collect();
            for worker in workers {
                worker.join().unwrap().unwrap();
            }
        });
        let mut names: Vec<String> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        names.sort();
        assert_eq!(names, ["race.png", "race.svg"]);
        assert!(std::fs::metadata(stem.with_extension("png")).unwrap().len() > 0);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn temporary_names_differ_per_call_and_keep_the_extension() {
        let a = temporary_beside(Path::new("out/fig.png"), "png");
        let b = temporary_beside(Path::new("out/fig.png"), "png");
        assert_ne!(a, b);
        assert_eq!(a.parent(), Some(Path::new("out")));
        assert_eq!(a.extension().and_then(|e| e.to_str()), Some("png"));
        assert!(a.file_name().unwrap().to_string_lossy().starts_with(".fig.png.partial-"));
    }
}
