//! The run's logs, rewritten whole after every epoch (each file atomically, through
//! `a4t_io`): `metrics.csv` (one row per epoch), `metrics.json` (the same records plus the
//! loss of every step) and `loss_curve.png`.
//!
//! The curve is drawn by a small rasteriser (Bresenham lines, Bresenham, IBM Systems
//! Journal 1965) on a white 640x360 canvas: x = global step, y = loss from 0 to the largest
//! value plotted, light grid lines at quarters. Light blue: the loss of every step; dark
//! blue dots and line: the mean training loss of each epoch (at its last step); orange:
//! the validation loss of each epoch. It carries no text; the numbers are in the CSV.

use std::path::Path;

use a4t_core::{ImageSize, RgbImage};
use serde::{Deserialize, Serialize};

use crate::train::error::TrainResult;

/// File names inside the run directory.
pub mod files {
    /// One row per epoch.
    pub const METRICS_CSV: &str = "metrics.csv";
    /// Every epoch record, with the step losses.
    pub const METRICS_JSON: &str = "metrics.json";
    /// The loss curve.
    pub const LOSS_CURVE: &str = "loss_curve.png";
    /// The resolved configuration of the run.
    pub const CONFIG: &str = "config.json";
    /// The checkpoint after the latest epoch.
    pub const LAST: &str = "last.safetensors";
    /// The checkpoint of the best validation score.
    pub const BEST: &str = "best.safetensors";

    /// The checkpoint after 1-based `epoch`, kept with `train.keep_epochs`.
    pub fn epoch(epoch: usize) -> String {
        format!("epoch-{epoch:03}.safetensors")
    }
}

/// What one epoch did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpochRecord {
    /// 1-based epoch.
    pub epoch: usize,
    /// Optimiser steps in the epoch.
    pub steps: usize,
    /// Learning rate of the epoch's last step.
    pub lr: f64,
    /// Mean training loss over the epoch's steps.
    pub train_loss: f64,
    /// Mean validation loss (`None` where the task has none in evaluation mode).
    pub val_loss: Option<f64>,
    /// Name of the score that selects `best.safetensors` (higher is better).
    pub score_name: String,
    /// Its value (`None` when undefined).
    pub score: Option<f64>,
    /// Validation metrics in a fixed order (`name`, value; `None` when undefined).
    pub metrics: Vec<(String, Option<f64>)>,
    /// Wall time of the epoch (training and validation), seconds.
    pub seconds: f64,
    /// Loss of every step, in order.
    pub step_losses: Vec<f64>,
}

/// `metrics.csv`: `epoch,steps,lr,train_loss,val_loss,<metrics…>,seconds`; an undefined
/// value is an empty field.
pub fn metrics_csv(history: &[EpochRecord]) -> String {
    let mut s = String::from("epoch,steps,lr,train_loss,val_loss");
    if let Some(first) = history.first() {
        for (name, _) in &first.metrics {
            s.push(',');
            s.push_str(name);
        }
    }
    s.push_str(",seconds\n");
    for r in history {
        let opt = |v: Option<f64>| v.map_or_else(String::new, |v| format!("{v:.6}"));
        s.push_str(&format!(
            "{},{},{:e},{:.6},{}",
            r.epoch,
            r.steps,
            r.lr,
            r.train_loss,
            opt(r.val_loss)
        ));
        for (_, v) in &r.metrics {
            s.push(',');
            s.push_str(&opt(*v));
        }
        s.push_str(&format!(",{:.1}\n", r.seconds));
    }
    s
}

/// Writes `metrics.csv`, `metrics.json` and `loss_curve.png` into `dir`.
pub fn write_logs(dir: &Path, history: &[EpochRecord]) -> TrainResult<()> {
    a4t_io::atomic::write_bytes(
        &dir.join(files::METRICS_CSV),
        metrics_csv(history).as_bytes(),
    )?;
    a4t_io::atomic::write_json(&dir.join(files::METRICS_JSON), &history)?;
    a4t_io::png::write_rgb(&dir.join(files::LOSS_CURVE), &loss_curve(history))?;
    Ok(())
}

/// A canvas with integer drawing primitives.
struct Canvas {
    img: RgbImage,
}

impl Canvas {
    fn new(size: ImageSize, background: [u8; 3]) -> Self {
        Self {
            img: RgbImage::from_fn(size, |_, _| background),
        }
    }

    fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        let s = self.img.size();
        if s.contains(y as isize, x as isize) {
            self.img
                .pixel_mut(y as usize, x as usize)
                .copy_from_slice(&c);
        }
    }

    /// A one-pixel line (Bresenham's, clipped: `a4t_viz::draw_line`).
    fn line(&mut self, a: (i64, i64), b: (i64, i64), c: [u8; 3]) {
        a4t_viz::draw_line(&mut self.img, a, b, 1, c);
    }

    fn dot(&mut self, (x, y): (i64, i64), r: i64, c: [u8; 3]) {
        for dy in -r..=r {
            for dx in -r..=r {
                if dx * dx + dy * dy <= r * r {
                    self.put(x + dx, y + dy, c);
                }
            }
        }
    }

    fn polyline(&mut self, pts: &[(i64, i64)], c: [u8; 3]) {
        for w in pts.windows(2) {
            self.line(w[0], w[1], c);
        }
    }
}

/// The loss curve of `history` (see the module docs).
pub fn loss_curve(history: &[EpochRecord]) -> RgbImage {
    const W: i64 = 640;
    const H: i64 = 360;
    const MARGIN: i64 = 24;
    let mut canvas = Canvas::new(ImageSize::new(W as usize, H as usize), [255, 255, 255]);
    let (x0, x1, y0, y1) = (MARGIN, W - MARGIN, H - MARGIN, MARGIN);
    for q in 1..=4 {
        let y = y0 + (y1 - y0) * q / 4;
        canvas.line((x0, y), (x1, y), [225, 225, 225]);
    }
    canvas.line((x0, y0), (x1, y0), [0, 0, 0]);
    canvas.line((x0, y0), (x0, y1), [0, 0, 0]);
    let steps: Vec<f64> = history
        .iter()
        .flat_map(|r| r.step_losses.iter().copied())
        .collect();
    let finite = |v: &f64| v.is_finite();
    let max_loss = steps
        .iter()
        .copied()
        .chain(history.iter().filter_map(|r| r.val_loss))
        .chain(history.iter().map(|r| r.train_loss))
        .filter(finite)
        .fold(0.0f64, f64::max);
    if history.is_empty() || max_loss <= 0.0 {
        return canvas.img;
    }
    let total = steps.len().max(1) as f64;
    let px = |step: f64| x0 + ((x1 - x0) as f64 * step / total).round() as i64;
    let py = |loss: f64| y0 + ((y1 - y0) as f64 * (loss / max_loss).clamp(0.0, 1.0)).round() as i64;
    let step_pts: Vec<(i64, i64)> = steps
        .iter()
        .enumerate()
        .filter(|(_, l)| l.is_finite())
        .map(|(i, &l)| (px(i as f64 + 1.0), py(l)))
        .collect();
    canvas.polyline(&step_pts, [160, 200, 240]);
    let mut end = 0usize;
    let mut train_pts = Vec::new();
    let mut val_pts = Vec::new();
    for r in history {
        end += r.step_losses.len();
        let x = px(end as f64);
        if r.train_loss.is_finite() {
            train_pts.push((x, py(r.train_loss)));
        }
        if let Some(v) = r.val_loss.filter(|v| v.is_finite()) {
            val_pts.push((x, py(v)));
        }
    }
    canvas.polyline(&train_pts, [20, 60, 160]);
    canvas.polyline(&val_pts, [230, 120, 20]);
    for &p in &train_pts {
        canvas.dot(p, 3, [20, 60, 160]);
    }
    for &p in &val_pts {
        canvas.dot(p, 3, [230, 120, 20]);
    }
    canvas.img
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(epoch: usize, train: f64, val: f64) -> EpochRecord {
        EpochRecord {
            epoch,
            steps: 2,
            lr: 1e-3,
            train_loss: train,
            val_loss: Some(val),
            score_name: "neg_mean_deg".into(),
            score: Some(-val),
            metrics: vec![
                ("val_mean_deg".into(), Some(10.0 * val)),
                ("val_undefined".into(), None),
            ],
            seconds: 1.5,
            step_losses: vec![train * 1.1, train * 0.9],
        }
    }

    #[test]
    fn test_csv_has_header_and_one_row_per_epoch() {
        let csv = metrics_csv(&[record(1, 0.5, 0.4), record(2, 0.25, 0.3)]);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(
            lines[0],
            "epoch,steps,lr,train_loss,val_loss,val_mean_deg,val_undefined,seconds"
        );
        assert_eq!(lines.len(), 3);
        assert!(
            lines[2].starts_with("2,2,1e-3,0.250000,0.300000,3.000000,,1.5"),
            "{}",
            lines[2]
        );
    }

    #[test]
    fn test_curve_draws_points_in_their_colours() {
        let img = loss_curve(&[record(1, 1.0, 0.5), record(2, 0.5, 0.25)]);
        assert_eq!(img.size(), ImageSize::new(640, 360));
        let count = |c: [u8; 3]| img.as_slice().chunks(3).filter(|p| *p == c).count();
        assert!(count([20, 60, 160]) > 20);
        assert!(count([230, 120, 20]) > 20);
        assert!(count([160, 200, 240]) > 10);
        // The highest value (the first step loss, 1.1) touches the top of the plot.
        let top = 24usize;
        assert!((0..640).any(|x| img.pixel(top, x) == [160, 200, 240]));
        assert_eq!(loss_curve(&[]).size(), ImageSize::new(640, 360));
    }
}
