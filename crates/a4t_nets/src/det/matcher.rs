//! torchvision's `Matcher` (`torchvision/models/detection/_utils.py`): labels reference
//! boxes (anchors for the RPN, proposals for the RoI heads) against the ground truth by IoU.
//! Shared by both stages, so it lives apart from either (detectron2's `matcher.py`).

use serde::{Deserialize, Serialize};

use crate::error::{NetsError, Result};

/// The label of a reference box (anchor or proposal) after matching.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Match {
    /// Matched to this ground-truth box (a positive).
    Gt(usize),
    /// Best IoU below the low threshold (a negative).
    Background,
    /// Best IoU between the thresholds: ignored in the loss.
    Ignored,
}

/// torchvision's `Matcher`: each reference box takes the ground truth of highest IoU; below
/// `low` it is background, in `[low, high)` ignored. With `allow_low_quality_matches`, every
/// ground truth also keeps the references of its highest IoU (ties included), whatever the
/// thresholds (Faster R-CNN, Section 3.1.2: 0.7 / 0.3 for the RPN).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Matcher {
    /// IoU at or above which a reference is a positive.
    pub high: f32,
    /// IoU below which a reference is background.
    pub low: f32,
    /// Keep each ground truth's best references as positives.
    pub allow_low_quality_matches: bool,
}

impl Matcher {
    /// The RPN's matcher: 0.7 / 0.3 with low-quality matches.
    pub fn rpn() -> Self {
        Self {
            high: 0.7,
            low: 0.3,
            allow_low_quality_matches: true,
        }
    }

    /// Labels of `n_ref` references from the IoU matrix `iou[g · n_ref + r]` of `n_gt`
    /// ground-truth boxes (rows) against the references (columns).
    pub fn assign(&self, iou: &[f32], n_gt: usize, n_ref: usize) -> Result<Vec<Match>> {
        if iou.len() != n_gt * n_ref {
            return Err(NetsError::InputShape {
                name: "iou".into(),
                expected: format!("[{n_gt}, {n_ref}]"),
                actual: vec![iou.len() as i64],
            });
        }
        if n_gt == 0 {
            return Ok(vec![Match::Background; n_ref]);
        }
        // Best ground truth per reference (first on ties, as torch.max).
        let best: Vec<(usize, f32)> = (0..n_ref)
            .map(|r| {
                (0..n_gt).fold((0, f32::NEG_INFINITY), |acc, g| {
                    let v = iou[g * n_ref + r];
                    if v > acc.1 { (g, v) } else { acc }
                })
            })
            .collect();
        let mut matches: Vec<Match> = best
            .iter()
            .map(|&(g, v)| {
                if v < self.low {
                    Match::Background
                } else if v < self.high {
                    Match::Ignored
                } else {
                    Match::Gt(g)
                }
            })
            .collect();
        if self.allow_low_quality_matches {
            for g in 0..n_gt {
                let row = &iou[g * n_ref..(g + 1) * n_ref];
                let top = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                for (r, &v) in row.iter().enumerate() {
                    if v == top {
                        matches[r] = Match::Gt(best[r].0);
                    }
                }
            }
        }
        Ok(matches)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_matcher_hand_cases() {
        // 2 ground truths x 4 references.
        let iou = [
            0.80, 0.50, 0.10, 0.20, // gt 0
            0.75, 0.20, 0.25, 0.20, // gt 1: best 0.75 at ref 0 (taken by gt 0 there)
        ];
        let m = Matcher {
            allow_low_quality_matches: false,
            ..Matcher::rpn()
        };
        assert_eq!(
            m.assign(&iou, 2, 4).unwrap(),
            [
                Match::Gt(0),
                Match::Ignored,
                Match::Background,
                Match::Background
            ]
        );
        // Low-quality matches: gt 1's best reference is ref 0 (already gt 0's), so nothing
        // changes there; make gt 1's best a lonely reference instead.
        let iou = [
            0.80, 0.50, 0.10, 0.20, // gt 0
            0.10, 0.20, 0.25, 0.20, // gt 1: best 0.25 at ref 2
        ];
        assert_eq!(
            Matcher::rpn().assign(&iou, 2, 4).unwrap(),
            [
                Match::Gt(0),
                Match::Ignored,
                Match::Gt(1),
                Match::Background
            ]
        );
        assert_eq!(
            Matcher::rpn().assign(&[], 0, 2).unwrap(),
            [Match::Background; 2]
        );
        assert!(Matcher::rpn().assign(&iou, 2, 3).is_err());
    }
}
