//! Circles fitted to 2D points: the opening of a round container from the rim points seen
//! in its rim plane.
//!
//! The fit is Kåsa's algebraic least squares [I. Kåsa, "A circle fitting procedure and its
//! error analysis", IEEE Trans. Instrum. Meas. 25(1), 1976]: minimise
//! `Σ (x² + y² + D x + E y + F)²` over `(D, E, F)`, a 3x3 linear system; the centre is
//! `(−D/2, −E/2)` and the radius `√(D²/4 + E²/4 − F)`. Unlike the mean or the extent of
//! the points, its centre does not move when only an arc is seen (a rim half hidden behind
//! another cup) or when one side is sampled more densely (the near rim covers more pixels
//! than the far one). On a short noisy arc the algebraic fit shrinks the radius and pulls
//! the centre in, so it only starts a Gauss–Newton refinement of the geometric distances
//! `Σ (|p − c| − r)²` [W. Gander, G. H. Golub, R. Strebel, "Least-squares fitting of
//! circles and ellipses", BIT 34, 1994, Sec. 3]. Points far from the circle (a mask's
//! stray pixel, a flying depth reading) are trimmed and the fit repeated
//! ([`fit_circle_trimmed`]).

use serde::Serialize;

/// A circle in the plane.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Circle {
    /// Centre `[x, y]`.
    pub centre: [f64; 2],
    /// Radius (> 0).
    pub radius: f64,
}

impl Circle {
    /// Distance of `p` from the circle (≥ 0).
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        ((p[0] - self.centre[0]).hypot(p[1] - self.centre[1]) - self.radius).abs()
    }
}

/// The circle nearest to the points in the geometric sense: Kåsa's algebraic fit refined
/// by Gauss–Newton (at most 20 steps, each halved until the cost decreases). `None` for
/// fewer than 3 points, collinear points or a non-finite result.
pub fn fit_circle(points: &[[f64; 2]]) -> Option<Circle> {
    let mut circle = fit_circle_algebraic(points)?;
    let cost = |c: &Circle| points.iter().map(|p| c.distance(*p).powi(2)).sum::<f64>();
    let mut current = cost(&circle);
    for _ in 0..20 {
        // Residual |p − c| − r; its gradient in (cx, cy, r) is (−(p − c)/|p − c|, −1).
        let mut jtj = [[0.0; 3]; 3];
        let mut jtr = [0.0; 3];
        for p in points {
            let (dx, dy) = (p[0] - circle.centre[0], p[1] - circle.centre[1]);
            let d = dx.hypot(dy);
            if d <= f64::EPSILON * circle.radius {
                continue;
            }
            let row = [-dx / d, -dy / d, -1.0];
            let res = d - circle.radius;
            for i in 0..3 {
                for j in 0..3 {
                    jtj[i][j] += row[i] * row[j];
                }
                jtr[i] -= row[i] * res;
            }
        }
        let Some(step) = solve3(jtj, jtr) else { break };
        let mut t = 1.0;
        let accepted = loop {
            let next = Circle {
                centre: [
                    circle.centre[0] + t * step[0],
                    circle.centre[1] + t * step[1],
                ],
                radius: circle.radius + t * step[2],
            };
            let c = cost(&next);
            if next.radius > 0.0 && c.is_finite() && c <= current {
                break Some((next, c));
            }
            t *= 0.5;
            if t < 1e-4 {
                break None;
            }
        };
        let Some((next, c)) = accepted else { break };
        let moved = step.iter().map(|v| (t * v).abs()).fold(0.0, f64::max);
        (circle, current) = (next, c);
        if moved <= 1e-12 * circle.radius.max(1.0) {
            break;
        }
    }
    Some(circle)
}

/// Kåsa's algebraic circle fit; `None` for fewer than 3 points, collinear points or a
/// non-finite result. The points are centred first so the normal equations stay well
/// conditioned far from the origin.
pub fn fit_circle_algebraic(points: &[[f64; 2]]) -> Option<Circle> {
    if points.len() < 3 {
        return None;
    }
    let n = points.len() as f64;
    let mean = points
        .iter()
        .fold([0.0; 2], |m, p| [m[0] + p[0] / n, m[1] + p[1] / n]);
    // Normal equations of [x y 1]·(D, E, F) = −(x² + y²).
    let mut a = [[0.0; 3]; 3];
    let mut b = [0.0; 3];
    for p in points {
        let (x, y) = (p[0] - mean[0], p[1] - mean[1]);
        let row = [x, y, 1.0];
        let rhs = -(x * x + y * y);
        for i in 0..3 {
            for j in 0..3 {
                a[i][j] += row[i] * row[j];
            }
            b[i] += row[i] * rhs;
        }
    }
    let [d, e, f] = solve3(a, b)?;
    let (cx, cy) = (-0.5 * d, -0.5 * e);
    let r2 = cx * cx + cy * cy - f;
    let radius = r2.max(0.0).sqrt();
    let centre = [cx + mean[0], cy + mean[1]];
    (radius > 0.0 && radius.is_finite() && centre.iter().all(|c| c.is_finite()))
        .then_some(Circle { centre, radius })
}

/// A circle fit with its outliers trimmed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrimmedCircle {
    /// The circle fitted to the kept points.
    pub circle: Circle,
    /// Which points were kept.
    pub kept: Vec<bool>,
    /// Root mean square distance of the kept points from the circle.
    pub rms: f64,
}

impl TrimmedCircle {
    /// Fraction of the points kept.
    pub fn kept_fraction(&self) -> f64 {
        let n = self.kept.len().max(1) as f64;
        self.kept.iter().filter(|&&k| k).count() as f64 / n
    }
}

/// [`fit_circle`], then `rounds` times: keep the points within `max(floor, 3 · 1.4826 ·
/// MAD)` of the circle (the median absolute deviation scaled to a Gaussian σ) and refit.
/// `None` when a fit fails or fewer than 3 points remain.
pub fn fit_circle_trimmed(points: &[[f64; 2]], floor: f64, rounds: usize) -> Option<TrimmedCircle> {
    let mut kept = vec![true; points.len()];
    let mut circle = fit_circle(points)?;
    for _ in 0..rounds {
        let mut d: Vec<f64> = points.iter().map(|p| circle.distance(*p)).collect();
        let mut sorted = d.clone();
        sorted.sort_by(f64::total_cmp);
        let mad = sorted[sorted.len() / 2];
        let bound = floor.max(3.0 * 1.4826 * mad);
        let next: Vec<bool> = d.iter_mut().map(|v| *v <= bound).collect();
        let subset: Vec<[f64; 2]> = points
            .iter()
            .zip(&next)
            .filter_map(|(p, &k)| k.then_some(*p))
            .collect();
        let refit = fit_circle(&subset)?;
        let converged = next == kept;
        (kept, circle) = (next, refit);
        if converged {
            break;
        }
    }
    let (sum, count) = points
        .iter()
        .zip(&kept)
        .filter(|(_, k)| **k)
        .fold((0.0, 0usize), |(s, c), (p, _)| {
            (s + circle.distance(*p).powi(2), c + 1)
        });
    (count >= 3).then(|| TrimmedCircle {
        circle,
        kept,
        rms: (sum / count as f64).sqrt(),
    })
}

/// Solves the 3x3 system `a x = b` by Gaussian elimination with partial pivoting; `None`
/// when `a` is (numerically) singular.
fn solve3(mut a: [[f64; 3]; 3], mut b: [f64; 3]) -> Option<[f64; 3]> {
    let scale = a
        .iter()
        .flatten()
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(f64::MIN_POSITIVE);
    for col in 0..3 {
        let pivot = (col..3).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[pivot][col].abs() <= 1e-12 * scale {
            return None;
        }
        a.swap(col, pivot);
        b.swap(col, pivot);
        for row in col + 1..3 {
            let factor = a[row][col] / a[col][col];
            for k in col..3 {
                a[row][k] -= factor * a[col][k];
            }
            b[row] -= factor * b[col];
        }
    }
    let mut x = [0.0; 3];
    for row in (0..3).rev() {
        let tail: f64 = (row + 1..3).map(|k| a[row][k] * x[k]).sum();
        x[row] = (b[row] - tail) / a[row][row];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arc(c: [f64; 2], r: f64, from_deg: f64, to_deg: f64, n: usize) -> Vec<[f64; 2]> {
        (0..n)
            .map(|i| {
                let t = (from_deg + (to_deg - from_deg) * i as f64 / (n - 1) as f64).to_radians();
                [c[0] + r * t.cos(), c[1] + r * t.sin()]
            })
            .collect()
    }

    #[test]
    fn test_an_arc_gives_the_whole_circle() {
        // A quarter of a 4 cm rim, far from the origin, with ±1 mm of alternating noise.
        let mut pts = arc([0.3, -0.2], 0.04, 200.0, 290.0, 60);
        for (i, p) in pts.iter_mut().enumerate() {
            let s = if i % 2 == 0 { 1.0 } else { -1.0 };
            let (dx, dy) = (p[0] - 0.3, p[1] + 0.2);
            p[0] += s * 0.001 * dx / 0.04;
            p[1] += s * 0.001 * dy / 0.04;
        }
        let algebraic = fit_circle_algebraic(&pts).unwrap();
        assert!(
            (algebraic.radius - 0.04).abs() > 2e-3,
            "Kåsa alone shrinks the arc"
        );
        let c = fit_circle(&pts).unwrap();
        assert!(
            (c.centre[0] - 0.3).abs() < 1e-3 && (c.centre[1] + 0.2).abs() < 1e-3,
            "{c:?}"
        );
        assert!((c.radius - 0.04).abs() < 1e-3, "{c:?}");
    }

    #[test]
    fn test_outliers_are_trimmed() {
        let mut pts = arc([0.0, 0.0], 0.05, 0.0, 360.0, 100);
        // Ten stray points inside the opening (the inner wall seen through a mask gap).
        pts.extend((0..10).map(|i| [0.01 + 0.001 * i as f64, 0.005]));
        let plain = fit_circle(&pts).unwrap();
        let trimmed = fit_circle_trimmed(&pts, 0.002, 5).unwrap();
        assert!(
            plain.distance([0.05, 0.0]) > 1e-3,
            "the strays should bias the plain fit"
        );
        assert!(trimmed.circle.centre[0].hypot(trimmed.circle.centre[1]) < 1e-9);
        assert!((trimmed.circle.radius - 0.05).abs() < 1e-9);
        assert_eq!(trimmed.kept.iter().filter(|k| !**k).count(), 10);
        assert!(trimmed.rms < 1e-9 && (trimmed.kept_fraction() - 100.0 / 110.0).abs() < 1e-12);
    }

    #[test]
    fn test_degenerate_inputs_give_none() {
        assert!(fit_circle(&[[0.0, 0.0], [1.0, 1.0]]).is_none());
        let line: Vec<[f64; 2]> = (0..10).map(|i| [i as f64, 2.0 * i as f64]).collect();
        assert!(fit_circle(&line).is_none());
        assert!(fit_circle(&[[0.0, 0.0]; 5]).is_none());
    }
}
