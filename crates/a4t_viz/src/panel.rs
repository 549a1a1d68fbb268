//! Captioned tile panels: images laid out in a grid, each under a caption strip, with
//! optional colour bars on the right, a title above and notes below. Small tiles are
//! enlarged by an integer factor so that they read at the size of their captions.
//!
//! The layout is a pure function of the inputs ([`Panel::layout`]), and so is every
//! pixel of [`Panel::render`]: the same panel gives the same bytes.

use crate::draw::{blit, draw_rect_outline, fill_rect, upscale_nearest};
use crate::font::{draw_text, text_height, text_width};
use a4t_core::{ImageSize, RgbImage};

/// Background of the panel and of the caption strips.
pub const BACKGROUND: [u8; 3] = [255, 255, 255];
/// Colour of all text, tick marks and bar outlines.
pub const TEXT_COLOUR: [u8; 3] = [20, 20, 20];
/// Outer margin, pixels.
const MARGIN: usize = 8;
/// Space between cells, pixels (twice this before each colour bar).
const GAP: usize = 8;

/// How a colour bar's tick values are shown; the bar's range is always in base units
/// (metres for lengths).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TickUnit {
    /// "0.45 m".
    Metres,
    /// "2.5 cm" (values × 100).
    Centimetres,
    /// "12 mm" (values × 1000).
    Millimetres,
    /// The number alone.
    Unitless,
}

impl TickUnit {
    /// Display value per base unit.
    pub fn factor(self) -> f64 {
        match self {
            Self::Metres | Self::Unitless => 1.0,
            Self::Centimetres => 100.0,
            Self::Millimetres => 1000.0,
        }
    }

    /// The suffix after the number ("" for unitless).
    pub fn suffix(self) -> &'static str {
        match self {
            Self::Metres => "m",
            Self::Centimetres => "cm",
            Self::Millimetres => "mm",
            Self::Unitless => "",
        }
    }
}

/// A vertical colour bar: `map(0)` at `lo` (bottom) to `map(1)` at `hi` (top), with 3–5
/// round tick values between.
#[derive(Debug, Clone)]
pub struct ColourBar {
    /// Value at the bottom, base units.
    pub lo: f64,
    /// Value at the top, base units.
    pub hi: f64,
    /// How ticks are written.
    pub unit: TickUnit,
    /// Shown above the bar (e.g. "depth", "|error|").
    pub label: String,
    /// The colour map, of `t ∈ [0, 1]`.
    pub map: fn(f64) -> [u8; 3],
}

impl ColourBar {
    /// Tick positions in display units and the decimals to print them with: multiples
    /// of a step of 1, 2, 2.5 or 5 × 10^k (the "nice" steps of Heckbert, "Nice numbers
    /// for graph labels", Graphics Gems 1990, plus Talbot et al. 2010's 2.5), chosen so
    /// that 3–5 ticks fall inside the range, covering most of it, then the most ticks.
    fn tick_plan(&self) -> (Vec<f64>, usize) {
        let f = self.unit.factor();
        let (lo, hi) = (self.lo * f, self.hi * f);
        if !(lo.is_finite() && hi.is_finite()) {
            return (Vec::new(), 0);
        }
        if hi <= lo {
            return (vec![lo], 2);
        }
        let span = hi - lo;
        let eps = span * 1e-9;
        let e0 = span.log10().floor() as i32;
        // (coverage, count, step, first multiple)
        let mut best: Option<(f64, usize, f64, f64)> = None;
        for e in e0 - 2..=e0 + 1 {
            for m in [1.0, 2.0, 2.5, 5.0] {
                let step = m * 10f64.powi(e);
                let (k0, k1) = (((lo - eps) / step).ceil(), ((hi + eps) / step).floor());
                if k1 < k0 {
                    continue;
                }
                let n = (k1 - k0) as usize + 1;
                if !(3..=5).contains(&n) {
                    continue;
                }
                let cover = (k1 - k0) * step / span;
                let better = match best {
                    None => true,
                    Some((c, bn, _, _)) => cover > c + 1e-9 || (cover > c - 1e-9 && n > bn),
                };
                if better {
                    best = Some((cover, n, step, k0));
                }
            }
        }
        let Some((_, n, step, k0)) = best else {
            // No round step fits (cannot happen for finite ranges, kept for safety).
            return (vec![lo, hi], 2);
        };
        let ticks = (0..n)
            .map(|i| {
                let v = (k0 + i as f64) * step;
                if v.abs() < step * 1e-6 { 0.0 } else { v }
            })
            .collect();
        let decimals = (0..=12)
            .find(|d| {
                let s = step * 10f64.powi(*d as i32);
                (s - s.round()).abs() < 1e-6 * s.max(1.0)
            })
            .unwrap_or(12);
        (ticks, decimals)
    }

    /// The tick values, in base units (metres for lengths), ascending.
    pub fn ticks(&self) -> Vec<f64> {
        let f = self.unit.factor();
        self.tick_plan().0.into_iter().map(|v| v / f).collect()
    }

    /// The tick labels, e.g. `["0.5 m", "0.6 m", "0.7 m"]`, one decimal count for all.
    pub fn tick_labels(&self) -> Vec<String> {
        let (ticks, d) = self.tick_plan();
        let suffix = self.unit.suffix();
        ticks
            .iter()
            .map(|v| {
                if suffix.is_empty() {
                    format!("{v:.d$}")
                } else {
                    format!("{v:.d$} {suffix}")
                }
            })
            .collect()
    }
}

/// A pixel rectangle of the rendered panel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rect {
    /// Left column.
    pub x: usize,
    /// Top row.
    pub y: usize,
    /// Width.
    pub w: usize,
    /// Height.
    pub h: usize,
}

/// Where everything of a [`Panel`] goes; [`Panel::render`] draws exactly this.
#[derive(Debug, Clone, PartialEq)]
pub struct PanelLayout {
    /// Size of the rendered image.
    pub size: ImageSize,
    /// The title's text block, if any.
    pub title: Option<Rect>,
    /// Caption strip of each tile (the cell's full width).
    pub captions: Vec<Rect>,
    /// Each tile as drawn (after enlarging), in tile order.
    pub tiles: Vec<Rect>,
    /// The enlargement factor of each tile.
    pub factors: Vec<usize>,
    /// The colour gradient of each colour bar.
    pub bars: Vec<Rect>,
    /// The notes' text block, if any.
    pub notes: Option<Rect>,
}

/// A grid of captioned tiles with optional colour bars, title and notes.
///
/// ```
/// use a4t_core::{ImageSize, RgbImage};
/// use a4t_viz::{DepthColours, Panel};
/// let tile = RgbImage::filled(ImageSize::new(40, 30), 128);
/// let png_pixels = Panel::new(2)
///     .title("object 3")
///     .tile("1 contact: support", tile.clone())
///     .tile("ground truth", tile)
///     .colour_bar(DepthColours::new(0.43, 0.71).colour_bar("depth"))
///     .render();
/// assert!(png_pixels.width() > 80);
/// ```
#[derive(Debug, Clone)]
pub struct Panel {
    columns: usize,
    min_tile_height: usize,
    text_scale: usize,
    title: Option<String>,
    tiles: Vec<(String, RgbImage)>,
    bars: Vec<ColourBar>,
    notes: Vec<String>,
}

/// Everything `render` needs besides the inputs: the layout and the wrapped texts.
struct Plan {
    layout: PanelLayout,
    title_lines: Vec<String>,
    caption_lines: Vec<Vec<String>>,
    note_lines: Vec<String>,
    /// Left edge and label row of each bar block.
    bar_blocks: Vec<(usize, usize)>,
}

/// Greedy word wrap of `text` to lines at most `max_w` pixels wide at `scale` (a word
/// wider than that gets a line of its own).
fn wrap(text: &str, max_w: usize, scale: usize) -> Vec<String> {
    let mut lines = Vec::new();
    let mut cur = String::new();
    for word in text.split_whitespace() {
        let cand = if cur.is_empty() {
            word.to_string()
        } else {
            format!("{cur} {word}")
        };
        if cur.is_empty() || text_width(&cand, scale) <= max_w {
            cur = cand;
        } else {
            lines.push(std::mem::replace(&mut cur, word.to_string()));
        }
    }
    if !cur.is_empty() {
        lines.push(cur);
    }
    lines
}

fn longest_word(text: &str, scale: usize) -> usize {
    text.split_whitespace()
        .map(|w| text_width(w, scale))
        .max()
        .unwrap_or(0)
}

impl Panel {
    /// An empty panel of `columns` columns (0 counts as 1); tiles under 96 px high are
    /// enlarged, text is drawn at scale 2 (10 × 16 px glyphs).
    pub fn new(columns: usize) -> Self {
        Self {
            columns: columns.max(1),
            min_tile_height: 96,
            text_scale: 2,
            title: None,
            tiles: Vec::new(),
            bars: Vec::new(),
            notes: Vec::new(),
        }
    }

    /// A title line (wrapped to the panel's width) above the grid.
    pub fn title(mut self, text: &str) -> Self {
        self.title = Some(text.to_string());
        self
    }

    /// Adds a tile with its caption (wrapped to the cell's width).
    pub fn tile(mut self, caption: &str, image: RgbImage) -> Self {
        self.tiles.push((caption.to_string(), image));
        self
    }

    /// Adds a colour bar to the right of the grid (several go side by side).
    pub fn colour_bar(mut self, bar: ColourBar) -> Self {
        self.bars.push(bar);
        self
    }

    /// Adds a note (e.g. a legend) below the grid, wrapped to the panel's width.
    pub fn note(mut self, text: &str) -> Self {
        self.notes.push(text.to_string());
        self
    }

    /// Tiles lower than `px` are enlarged by the smallest integer factor that reaches
    /// it (0 disables enlarging).
    pub fn min_tile_height(mut self, px: usize) -> Self {
        self.min_tile_height = px;
        self
    }

    /// Font scale of all text (0 counts as 1).
    pub fn text_scale(mut self, scale: usize) -> Self {
        self.text_scale = scale.max(1);
        self
    }

    /// The enlargement factor of a tile `h` pixels high.
    fn factor(&self, h: usize) -> usize {
        if h > 0 && h < self.min_tile_height {
            self.min_tile_height.div_ceil(h)
        } else {
            1
        }
    }

    /// Where everything goes.
    pub fn layout(&self) -> PanelLayout {
        self.plan().layout
    }

    fn plan(&self) -> Plan {
        let s = self.text_scale;
        let th = text_height(s);
        let pad = 2 * s;
        let line_h = th + s;
        let block = |lines: usize| if lines == 0 { 0 } else { lines * line_h - s };

        // Grid cells: as wide as the widest tile (or caption word), as high as the
        // highest tile plus the caption strip.
        let n = self.tiles.len();
        let factors: Vec<usize> = self
            .tiles
            .iter()
            .map(|(_, t)| self.factor(t.height()))
            .collect();
        let sizes: Vec<(usize, usize)> = self
            .tiles
            .iter()
            .zip(&factors)
            .map(|((_, t), f)| (t.width() * f, t.height() * f))
            .collect();
        let cell_w = sizes
            .iter()
            .map(|s| s.0)
            .chain(self.tiles.iter().map(|(c, _)| longest_word(c, s)))
            .max()
            .unwrap_or(0);
        let caption_lines: Vec<Vec<String>> =
            self.tiles.iter().map(|(c, _)| wrap(c, cell_w, s)).collect();
        let n_lines = caption_lines.iter().map(Vec::len).max().unwrap_or(0).max(1);
        let cap_h = 2 * pad + block(n_lines);
        let cell_h = cap_h + sizes.iter().map(|s| s.1).max().unwrap_or(0);
        let cols = self.columns.min(n.max(1));
        let rows = n.div_ceil(cols);
        let (grid_w, grid_h) = if n == 0 {
            (0, 0)
        } else {
            (
                cols * cell_w + (cols - 1) * GAP,
                rows * cell_h + (rows - 1) * GAP,
            )
        };

        // Colour bars: gradient, tick marks and labels, each block after a double gap.
        let bar_w = 8 * s;
        let tick_len = 3 * s;
        let bar_h = if n == 0 {
            self.min_tile_height
        } else {
            grid_h - cap_h
        }
        .max(5 * line_h);
        let mut bar_x = MARGIN + grid_w;
        let mut bar_blocks = Vec::new();
        let mut bar_rects = Vec::new();
        for bar in &self.bars {
            let labels_w = bar
                .tick_labels()
                .iter()
                .map(|l| text_width(l, s))
                .max()
                .unwrap_or(0);
            let block_w = (bar_w + tick_len + 2 * s + labels_w).max(text_width(&bar.label, s));
            bar_x += 2 * GAP;
            bar_blocks.push((bar_x, pad));
            bar_rects.push(Rect {
                x: bar_x,
                y: cap_h,
                w: bar_w,
                h: bar_h,
            });
            bar_x += block_w;
        }
        let content_w = bar_x - MARGIN;
        // Tick labels reach below the lowest tick by about half a line.
        let body_h = if self.bars.is_empty() {
            grid_h
        } else {
            grid_h.max(cap_h + bar_h + 5 * s)
        };

        // Title and notes wrap to the content width (at least their longest word).
        let texts_w = self
            .title
            .iter()
            .chain(&self.notes)
            .map(|t| longest_word(t, s))
            .max()
            .unwrap_or(0);
        let wrap_w = content_w.max(texts_w);
        let title_lines = self
            .title
            .as_deref()
            .map(|t| wrap(t, wrap_w, s))
            .unwrap_or_default();
        let note_lines: Vec<String> = self.notes.iter().flat_map(|t| wrap(t, wrap_w, s)).collect();

        let mut y = MARGIN;
        let title = (!title_lines.is_empty()).then(|| {
            let r = Rect {
                x: MARGIN,
                y,
                w: wrap_w,
                h: block(title_lines.len()),
            };
            y += r.h + GAP;
            r
        });
        let grid_top = y;
        y += body_h;
        let notes = (!note_lines.is_empty()).then(|| {
            let r = Rect {
                x: MARGIN,
                y: y + GAP,
                w: wrap_w,
                h: block(note_lines.len()),
            };
            y += GAP + r.h;
            r
        });
        let size = ImageSize::new(MARGIN + wrap_w + MARGIN, y + MARGIN);

        let mut captions = Vec::with_capacity(n);
        let mut tiles = Vec::with_capacity(n);
        for (i, (w, h)) in sizes.iter().enumerate() {
            let cx = MARGIN + (i % cols) * (cell_w + GAP);
            let cy = grid_top + (i / cols) * (cell_h + GAP);
            captions.push(Rect {
                x: cx,
                y: cy,
                w: cell_w,
                h: cap_h,
            });
            tiles.push(Rect {
                x: cx + (cell_w - w) / 2,
                y: cy + cap_h,
                w: *w,
                h: *h,
            });
        }
        for r in &mut bar_rects {
            r.y += grid_top;
        }
        for b in &mut bar_blocks {
            b.1 += grid_top;
        }
        Plan {
            layout: PanelLayout {
                size,
                title,
                captions,
                tiles,
                factors,
                bars: bar_rects,
                notes,
            },
            title_lines,
            caption_lines,
            note_lines,
            bar_blocks,
        }
    }

    /// Draws the panel.
    pub fn render(&self) -> RgbImage {
        let plan = self.plan();
        let l = &plan.layout;
        let s = self.text_scale;
        let th = text_height(s);
        let (pad, line_h) = (2 * s, th + s);
        let mut img = RgbImage::filled(l.size, 255);
        let text_block = |img: &mut RgbImage, r: &Rect, lines: &[String]| {
            for (j, line) in lines.iter().enumerate() {
                let y = (r.y + j * line_h) as i64;
                draw_text(img, r.x as i64, y, line, s, TEXT_COLOUR);
            }
        };
        if let Some(r) = &l.title {
            text_block(&mut img, r, &plan.title_lines);
        }
        for (i, (_, tile)) in self.tiles.iter().enumerate() {
            let c = l.captions[i];
            fill_rect(
                &mut img, c.x as i64, c.y as i64, c.w as i64, c.h as i64, BACKGROUND,
            );
            for (j, line) in plan.caption_lines[i].iter().enumerate() {
                let x = c.x + (c.w - text_width(line, s).min(c.w)) / 2;
                let y = c.y + pad + j * line_h;
                draw_text(&mut img, x as i64, y as i64, line, s, TEXT_COLOUR);
            }
            let t = l.tiles[i];
            let f = l.factors[i];
            let big = if f == 1 {
                tile.clone()
            } else {
                upscale_nearest(tile, f)
            };
            blit(&mut img, &big, t.x as i64, t.y as i64);
        }
        for ((bar, r), (bx, by)) in self.bars.iter().zip(&l.bars).zip(&plan.bar_blocks) {
            draw_text(&mut img, *bx as i64, *by as i64, &bar.label, s, TEXT_COLOUR);
            for row in 0..r.h {
                let t = if r.h > 1 {
                    1.0 - row as f64 / (r.h - 1) as f64
                } else {
                    0.5
                };
                fill_rect(
                    &mut img,
                    r.x as i64,
                    (r.y + row) as i64,
                    r.w as i64,
                    1,
                    (bar.map)(t),
                );
            }
            let (x, y, w, h) = (r.x as i64, r.y as i64, r.w as i64, r.h as i64);
            draw_rect_outline(&mut img, x - 1, y - 1, w + 2, h + 2, 1, TEXT_COLOUR);
            let span = bar.hi - bar.lo;
            for (v, label) in bar.ticks().iter().zip(bar.tick_labels()) {
                let frac = if span > 0.0 {
                    ((v - bar.lo) / span).clamp(0.0, 1.0)
                } else {
                    0.5
                };
                let ty = y + ((1.0 - frac) * (h - 1) as f64).round() as i64;
                let tick_len = 3 * s as i64;
                let tx = x + w + 1;
                fill_rect(
                    &mut img,
                    tx,
                    ty - (s as i64 - 1) / 2,
                    tick_len,
                    s as i64,
                    TEXT_COLOUR,
                );
                // Centre the capitals (rows 0..=6) on the tick.
                let ly = ty - (7 * s as i64) / 2;
                draw_text(
                    &mut img,
                    tx + tick_len + 2 * s as i64,
                    ly,
                    &label,
                    s,
                    TEXT_COLOUR,
                );
            }
        }
        if let Some(r) = &l.notes {
            text_block(&mut img, r, &plan.note_lines);
        }
        img
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::colormap::turbo;

    fn pattern(w: usize, h: usize, seed: u8) -> RgbImage {
        RgbImage::from_fn(ImageSize::new(w, h), |y, x| {
            [
                (x * 7 + y) as u8 ^ seed,
                (y * 3) as u8,
                seed.wrapping_add(x as u8),
            ]
        })
    }

    fn three_tiles() -> Panel {
        Panel::new(2)
            .tile("a", pattern(20, 10, 1))
            .tile("b", pattern(50, 100, 2))
            .tile("c", pattern(30, 40, 3))
    }

    #[test]
    fn test_size_and_rects_follow_the_layout_rules() {
        // By hand: scale 2 → 16 px text, 4 px padding, caption strip 24 px. Tiles 20x10
        // ×10 = 200x100, 50x100 ×1, 30x40 ×3 = 90x120; cells 200 x (24 + 120); 2 x 2
        // cells with 8 px gaps and 8 px margins.
        let p = three_tiles();
        let l = p.layout();
        assert_eq!(l.factors, vec![10, 1, 3]);
        assert_eq!(
            l.size,
            ImageSize::new(8 + 200 + 8 + 200 + 8, 8 + 144 + 8 + 144 + 8)
        );
        assert_eq!(p.render().size(), l.size);
        assert_eq!(
            l.tiles[0],
            Rect {
                x: 8,
                y: 32,
                w: 200,
                h: 100
            }
        );
        assert_eq!(
            l.tiles[1],
            Rect {
                x: 216 + 75,
                y: 32,
                w: 50,
                h: 100
            }
        );
        assert_eq!(
            l.tiles[2],
            Rect {
                x: 8 + 55,
                y: 8 + 144 + 8 + 24,
                w: 90,
                h: 120
            }
        );
        assert_eq!(
            l.captions[2],
            Rect {
                x: 8,
                y: 160,
                w: 200,
                h: 24
            }
        );
    }

    #[test]
    fn test_tiles_appear_unchanged_at_their_offsets() {
        let p = three_tiles();
        let img = p.render();
        let src = [pattern(20, 10, 1), pattern(50, 100, 2), pattern(30, 40, 3)];
        for (i, r) in p.layout().tiles.iter().enumerate() {
            let f = r.h / src[i].height();
            for y in 0..r.h {
                for x in 0..r.w {
                    assert_eq!(
                        img.at(r.y + y, r.x + x),
                        src[i].at(y / f, x / f),
                        "tile {i}"
                    );
                }
            }
        }
    }

    #[test]
    fn test_caption_strips_hold_text() {
        let p = Panel::new(3)
            .tile("depth after step 1", pattern(40, 40, 9))
            .tile("", pattern(40, 40, 8));
        let img = p.render();
        let l = p.layout();
        let c = l.captions[0];
        let mut text = 0;
        for y in c.y..c.y + c.h {
            for x in c.x..c.x + c.w {
                let px = img.at(y, x);
                assert!(px == BACKGROUND || px == TEXT_COLOUR, "({y}, {x}) {px:?}");
                text += usize::from(px == TEXT_COLOUR);
            }
        }
        assert!(text > 50, "{text} text pixels");
        // "depth after step 1" is wider than the 160 px tile at 12 px per glyph: wrapped.
        assert!(c.h > 2 * 4 + 16, "caption strip {c:?} not wrapped");
        let c = l.captions[1];
        for y in c.y..c.y + c.h {
            for x in c.x..c.x + c.w {
                assert_eq!(img.at(y, x), BACKGROUND);
            }
        }
    }

    #[test]
    fn test_ticks_are_round_and_inside() {
        let bar = |lo, hi, unit| ColourBar {
            lo,
            hi,
            unit,
            label: "depth".into(),
            map: turbo,
        };
        let b = bar(0.43, 0.71, TickUnit::Metres);
        let t = b.ticks();
        assert_eq!(t.len(), 3, "{t:?}");
        for (v, want) in t.iter().zip([0.5, 0.6, 0.7]) {
            assert!((v - want).abs() < 1e-12, "{t:?}");
            assert!(*v >= 0.43 && *v <= 0.71);
        }
        assert_eq!(b.tick_labels(), ["0.5 m", "0.6 m", "0.7 m"]);
        let b = bar(0.45, 0.60, TickUnit::Metres);
        assert_eq!(b.tick_labels(), ["0.45 m", "0.50 m", "0.55 m", "0.60 m"]);
        let b = bar(0.0, 0.05, TickUnit::Centimetres);
        assert_eq!(b.tick_labels(), ["0.0 cm", "2.5 cm", "5.0 cm"]);
        let b = bar(-0.013, 0.02, TickUnit::Millimetres);
        assert_eq!(b.tick_labels(), ["-10 mm", "0 mm", "10 mm", "20 mm"]);
        for (lo, hi) in [
            (0.43, 0.71),
            (1.0, 1.0001),
            (0.3, 4.7),
            (123.0, 9876.0),
            (0.0, 1e-6),
        ] {
            let b = bar(lo, hi, TickUnit::Unitless);
            let t = b.ticks();
            assert!((3..=5).contains(&t.len()), "({lo}, {hi}): {t:?}");
            let step = t[1] - t[0];
            for v in &t {
                assert!(*v >= lo - 1e-12 && *v <= hi + 1e-12, "({lo}, {hi}): {t:?}");
                let k = v / step;
                assert!(
                    (k - k.round()).abs() < 1e-6,
                    "({lo}, {hi}): {t:?} not round"
                );
            }
        }
        assert_eq!(bar(0.5, 0.5, TickUnit::Metres).ticks(), vec![0.5]);
        assert!(bar(f64::NAN, 1.0, TickUnit::Metres).ticks().is_empty());
    }

    #[test]
    fn test_colour_bar_is_drawn_right_of_the_grid() {
        let b = ColourBar {
            lo: 0.0,
            hi: 1.0,
            unit: TickUnit::Unitless,
            label: "t".into(),
            map: turbo,
        };
        let p = Panel::new(1)
            .tile("x", pattern(100, 100, 5))
            .colour_bar(b)
            .title("title")
            .note("note");
        let l = p.layout();
        let img = p.render();
        let r = l.bars[0];
        assert!(r.x >= l.tiles[0].x + l.tiles[0].w);
        assert_eq!((r.y, r.h), (l.tiles[0].y, l.tiles[0].h));
        assert_eq!(img.at(r.y, r.x + 2), turbo(1.0));
        assert_eq!(img.at(r.y + r.h - 1, r.x + 2), turbo(0.0));
        assert!(l.title.unwrap().y < l.captions[0].y);
        assert!(l.notes.unwrap().y > r.y + r.h);
        assert!(l.notes.unwrap().y + l.notes.unwrap().h <= l.size.height);
        // Same input, same bytes.
        assert_eq!(img, p.render());
    }

    #[test]
    fn test_empty_panel_renders() {
        let img = Panel::new(0).render();
        assert_eq!(img.size(), ImageSize::new(16, 16));
        let img = Panel::new(2).title("nothing here").render();
        assert!(img.width() > text_width("nothing", 2));
    }
}
