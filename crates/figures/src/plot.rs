//! Drawing: panels of experience-map dots coloured by firing rate, trajectories, and a jet colour bar,
//! rendered with plotters into an RGB buffer and written as PNG.
use super::rate::jet;
use super::FigureError;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// Font family every text uses: DejaVu Sans embedded in the binary (no system fonts needed).
const FONT: &str = "sans-serif";

/// One trajectory or link set drawn as lines.
#[derive(Debug, Clone, PartialEq)]
pub struct Polyline {
    /// Vertices in metres; `None` breaks the line.
    pub points: Vec<Option<[f64; 2]>>,
    /// Colour.
    pub rgb: [u8; 3],
    /// Legend label.
    pub label: Option<String>,
}

/// One panel: dots coloured by firing rate and/or lines, in map metres.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panel {
    /// Caption, e.g. `(A) HD 0, π — local`.
    pub title: String,
    /// Firing-rate dots `(position, rate ∈ [0, 1])`.
    pub rates: Vec<([f64; 2], f64)>,
    /// Lines drawn beneath the dots.
    pub lines: Vec<Polyline>,
    /// Draw each rate as a filled square bin of this size (metres) centred on its position instead of
    /// a dot (binned rate maps, autocorrelograms).
    pub bin_m: Option<f64>,
}

/// Layout of a figure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    /// Panels per row.
    pub cols: usize,
    /// Size of one panel, pixels.
    pub panel_px: (u32, u32),
}

const TITLE_PX: u32 = 40;
const BAR_PX: u32 = 110;

/// The size in pixels of a figure of `n` panels with `layout` (and a colour bar when `bar`).
pub fn figure_size(n: usize, layout: &Layout, bar: bool) -> (u32, u32) {
    let cols = layout.cols.clamp(1, n.max(1));
    let rows = n.max(1).div_ceil(cols);
    let w = layout.panel_px.0 * cols as u32 + if bar { BAR_PX } else { 0 };
    (w, layout.panel_px.1 * rows as u32 + TITLE_PX)
}

fn register_font() -> Result<(), FigureError> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok()
            && plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold()).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(FigureError::Draw("the embedded DejaVu Sans font does not parse".into()))
    }
}

fn draw_err<E: std::fmt::Debug>(e: E) -> FigureError {
    FigureError::Draw(format!("{e:?}"))
}

/// Renders `panels` under `title` into a PNG at `path`; a jet colour bar is added when any panel has
/// firing-rate dots.
///
/// # Errors
/// [`FigureError::Draw`] when plotting fails, [`FigureError::Write`] when the file cannot be written.
pub fn render(path: &Path, title: &str, panels: &[Panel], layout: &Layout) -> Result<(), FigureError> {
    register_font()?;
    let bar = panels.iter().any(|p| !p.rates.is_empty());
    let (w, h) = figure_size(panels.len(), layout, bar);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let (head, body) = root.split_vertically(TITLE_PX);
        head.draw_text(title, &(FONT, 22).into_font().style(FontStyle::Bold).color(&BLACK), (12, 9))
            .map_err(draw_err)?;
        let (grid, bar_area) = if bar { body.split_horizontally(w - BAR_PX) } else { (body.clone(), body) };
        let cols = layout.cols.clamp(1, panels.len().max(1));
        let rows = panels.len().max(1).div_ceil(cols);
        for (panel, area) in panels.iter().zip(grid.split_evenly((rows, cols))) {
            draw_panel(&area, panel)?;
        }
        if bar {
            draw_colour_bar(&bar_area)?;
        }
        root.present().map_err(draw_err)?;
    }
    let img = image::RgbImage::from_raw(w, h, buf).ok_or_else(|| FigureError::Draw("buffer size".into()))?;
    // Encoded in memory, then written atomically: a full disk leaves no truncated PNG behind.
    let mut png = std::io::Cursor::new(Vec::new());
    img.write_to(&mut png, image::ImageFormat::Png)
        .map_err(|source| FigureError::Write { path: path.to_path_buf(), source: Box::new(source) })?;
    write_atomic(path, png.get_ref())
        .map_err(|source| FigureError::Write { path: path.to_path_buf(), source: Box::new(source) })
}

/// `bytes` into `.NAME.tmp` beside `path`, flushed, then renamed over `path`; on failure the temporary file is
/// removed. The rule of `cogmap_offline::rundir::write_atomic` for the run's other files (this crate
/// cannot depend on that one: nothing that plots sees bags).
fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write as _;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    let result = std::fs::File::create(&tmp)
        .and_then(|mut f| f.write_all(bytes).and_then(|()| f.sync_all()))
        .and_then(|()| std::fs::rename(&tmp, path));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// The data range of everything in `panel`, padded and stretched to the drawing area's aspect ratio
/// so that a metre is as long on both axes.
fn equal_aspect_range(panel: &Panel, px: (u32, u32)) -> ((f64, f64), (f64, f64)) {
    let pts =
        panel.rates.iter().map(|(p, _)| *p).chain(panel.lines.iter().flat_map(|l| l.points.iter().flatten().copied()));
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for [x, y] in pts.filter(|p| p[0].is_finite() && p[1].is_finite()) {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (-1.0, 1.0, -1.0, 1.0);
    }
    let pad = 0.05 * (x1 - x0).max(y1 - y0).max(0.2);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (mut hw, mut hh) = ((x1 - x0) / 2.0 + pad, (y1 - y0) / 2.0 + pad);
    let aspect = f64::from(px.0.max(1)) / f64::from(px.1.max(1));
    if hw / hh < aspect {
        hw = hh * aspect;
    } else {
        hh = hw / aspect;
    }
    ((cx - hw, cx + hw), (cy - hh, cy + hh))
}

fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, panel: &Panel) -> Result<(), FigureError> {
    let (pw, ph) = area.dim_in_pixel();
    // Plot area ≈ panel minus caption (≈ 26), x labels (40), y labels (52) and margins (2 × 8).
    let plot_px = (pw.saturating_sub(52 + 16), ph.saturating_sub(26 + 40 + 16));
    let ((x0, x1), (y0, y1)) = equal_aspect_range(panel, plot_px);
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, (FONT, 16))
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(52)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .light_line_style(TRANSPARENT)
        .bold_line_style(RGBColor(225, 225, 225))
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style((FONT, 12))
        .axis_desc_style((FONT, 13))
        .x_labels(6)
        .y_labels(6)
        .draw()
        .map_err(draw_err)?;
    let mut legend = false;
    for line in &panel.lines {
        let colour = RGBColor(line.rgb[0], line.rgb[1], line.rgb[2]);
        for run in line.points.split(Option::is_none) {
            let xy: Vec<(f64, f64)> = run.iter().flatten().map(|p| (p[0], p[1])).collect();
            if xy.len() >= 2 {
                chart.draw_series(LineSeries::new(xy, colour.stroke_width(1))).map_err(draw_err)?;
            }
        }
        if let Some(label) = &line.label {
            legend = true;
            chart
                .draw_series(std::iter::once(PathElement::new(Vec::<(f64, f64)>::new(), colour)))
                .map_err(draw_err)?
                .label(label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2)));
        }
    }
    let mut dots = panel.rates.clone();
    dots.sort_by(|a, b| a.1.total_cmp(&b.1)); // peaks drawn last, on top
    if let Some(b) = panel.bin_m {
        let h = b / 2.0;
        chart
            .draw_series(dots.iter().map(|&([x, y], r)| {
                let [cr, cg, cb] = jet(r);
                Rectangle::new([(x - h, y - h), (x + h, y + h)], RGBColor(cr, cg, cb).filled())
            }))
            .map_err(draw_err)?;
    } else {
        let radius = if dots.len() > 3000 { 2 } else { 3 };
        chart
            .draw_series(dots.iter().map(|&([x, y], r)| {
                let [cr, cg, cb] = jet(r);
                Circle::new((x, y), radius, RGBColor(cr, cg, cb).filled())
            }))
            .map_err(draw_err)?;
    }
    if legend {
        chart
            .configure_series_labels()
            .label_font((FONT, 12))
            .background_style(WHITE.mix(0.8))
            .border_style(RGBColor(180, 180, 180))
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(draw_err)?;
    }
    Ok(())
}

fn draw_colour_bar<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>) -> Result<(), FigureError> {
    let (_, h) = area.dim_in_pixel();
    let area = area.margin(h / 6, h / 6, 10, 40);
    let mut chart = ChartBuilder::on(&area)
        .y_label_area_size(0)
        .right_y_label_area_size(36)
        .build_cartesian_2d(0.0..1.0, 0.0..1.0)
        .map_err(draw_err)?
        .set_secondary_coord(0.0..1.0, 0.0..1.0);
    let steps = 128;
    chart
        .draw_series((0..steps).map(|i| {
            let (a, b) = (f64::from(i) / f64::from(steps), f64::from(i + 1) / f64::from(steps));
            let [r, g, bl] = jet((a + b) / 2.0);
            Rectangle::new([(0.0, a), (1.0, b)], RGBColor(r, g, bl).filled())
        }))
        .map_err(draw_err)?;
    chart
        .configure_secondary_axes()
        .y_labels(6)
        .y_label_formatter(&|v| format!("{v:.1}"))
        .label_style((FONT, 12))
        .draw()
        .map_err(draw_err)?;
    area.draw_text("rate", &(FONT, 13).into_font().color(&BLACK), (0, -22)).map_err(draw_err)?;
    Ok(())
}
