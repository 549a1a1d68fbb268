//! Training targets of the hierarchical AffordanceNet: the ground truth of one image
//! ([`DetTarget`], built from instance and affordance label maps), IoU matching of reference
//! boxes (anchors or proposals) to it, and torchvision's balanced positive/negative sampler
//! (`torchvision/models/detection/_utils.py`, `BalancedPositiveNegativeSampler`).

use a4t_core::{ImageSize, LabelMap};
use tch::{Device, Kind, Tensor};

use crate::det::matcher::{Match, Matcher};
use crate::det::nms::iou;
use crate::error::{NetsError, Result};

/// The ground truth of one image: one entry per instance in `boxes`, `classes`,
/// `affordance_presence` and `instance_ids`, plus the full-image label maps the mask
/// targets are cut from.
#[derive(Debug, Clone, PartialEq)]
pub struct DetTarget {
    /// `(x1, y1, x2, y2)` pixel edges of each instance's mask (`x2 − x1` = width in pixels).
    pub boxes: Vec<[f32; 4]>,
    /// Object class of each instance, `1..num_object_classes` (0 is background).
    pub classes: Vec<i64>,
    /// The AFF-C target of each instance: 1 for each affordance `1..=N` it contains.
    pub affordance_presence: Vec<Vec<f32>>,
    /// Instance ids per pixel (0 = no instance).
    pub instance_map: LabelMap,
    /// Affordance ids per pixel (`a4t_core::labels::Affordance`, 0 = background).
    pub affordance_map: LabelMap,
    /// The id of each instance in `instance_map`.
    pub instance_ids: Vec<u8>,
}

impl DetTarget {
    /// The target of an image from its label maps and the object class of each instance id.
    ///
    /// Boxes are the mask extents as pixel edges `(x_min, y_min, x_max + 1, y_max + 1)`, so
    /// that a one-pixel instance has a 1x1 box in the `x2 − x1` convention of the detector;
    /// presence marks the affordance ids found on the instance's pixels. Instances without
    /// any pixel (fully occluded or cropped away) are dropped: nothing could detect them.
    pub fn from_labels(
        instances: &LabelMap,
        affordance: &LabelMap,
        classes: &[(u8, i64)],
        num_affordances: usize,
    ) -> Result<Self> {
        if affordance.size() != instances.size() {
            return Err(NetsError::InvalidInput {
                name: "affordance".into(),
                reason: format!(
                    "label map is {}, the instance map {}",
                    affordance.size(),
                    instances.size()
                ),
            });
        }
        let mut target = Self {
            boxes: Vec::new(),
            classes: Vec::new(),
            affordance_presence: Vec::new(),
            instance_map: instances.clone(),
            affordance_map: affordance.clone(),
            instance_ids: Vec::new(),
        };
        for &(id, class) in classes {
            if id == 0 {
                return Err(NetsError::InvalidInput {
                    name: "classes".into(),
                    reason: "instance id 0 is the background".into(),
                });
            }
            if class < 1 {
                return Err(NetsError::InvalidInput {
                    name: "classes".into(),
                    reason: format!("instance {id} has class {class}; object classes start at 1"),
                });
            }
            if target.instance_ids.contains(&id) {
                return Err(NetsError::InvalidInput {
                    name: "classes".into(),
                    reason: format!("instance id {id} listed twice"),
                });
            }
            let (w, h) = (instances.width(), instances.height());
            let mut extent: Option<[usize; 4]> = None;
            let mut presence = vec![0.0; num_affordances];
            for y in 0..h {
                for x in 0..w {
                    if instances.get(y, x) != id {
                        continue;
                    }
                    let e = extent.get_or_insert([x, y, x, y]);
                    *e = [e[0].min(x), e[1].min(y), e[2].max(x), e[3].max(y)];
                    let a = usize::from(affordance.get(y, x));
                    if (1..=num_affordances).contains(&a) {
                        presence[a - 1] = 1.0;
                    }
                }
            }
            let Some([x1, y1, x2, y2]) = extent else {
                continue;
            };
            target
                .boxes
                .push([x1 as f32, y1 as f32, (x2 + 1) as f32, (y2 + 1) as f32]);
            target.classes.push(class);
            target.affordance_presence.push(presence);
            target.instance_ids.push(id);
        }
        Ok(target)
    }

    /// The target of an image with no objects (RPN and RoI heads see negatives only).
    pub fn empty(size: ImageSize) -> Self {
        Self {
            boxes: Vec::new(),
            classes: Vec::new(),
            affordance_presence: Vec::new(),
            instance_map: LabelMap::filled(size, 0),
            affordance_map: LabelMap::filled(size, 0),
            instance_ids: Vec::new(),
        }
    }

    /// Number of instances.
    pub fn len(&self) -> usize {
        self.boxes.len()
    }

    /// Whether the image has no instance.
    pub fn is_empty(&self) -> bool {
        self.boxes.is_empty()
    }

    /// The image size of the label maps.
    pub fn size(&self) -> ImageSize {
        self.instance_map.size()
    }

    /// The target of the horizontally mirrored image (augmentation): `x ↦ W − x` on box
    /// edges (so `x1' = W − x2`), and both label maps mirrored column-wise.
    pub fn hflip(&self) -> Self {
        let w = self.instance_map.width() as f32;
        let flip = |m: &LabelMap| {
            let last = m.width() - 1;
            LabelMap::from_fn(m.size(), |y, x| [m.get(y, last - x)])
        };
        Self {
            boxes: self
                .boxes
                .iter()
                .map(|b| [w - b[2], b[1], w - b[0], b[3]])
                .collect(),
            classes: self.classes.clone(),
            affordance_presence: self.affordance_presence.clone(),
            instance_map: flip(&self.instance_map),
            affordance_map: flip(&self.affordance_map),
            instance_ids: self.instance_ids.clone(),
        }
    }

    /// The affordance ids of instance `i` alone (0 on every other pixel): what its mask
    /// target is cut from.
    pub fn instance_affordance(&self, i: usize) -> LabelMap {
        let id = self.instance_ids[i];
        LabelMap::from_fn(self.size(), |y, x| {
            if self.instance_map.get(y, x) == id {
                [self.affordance_map.get(y, x)]
            } else {
                [0]
            }
        })
    }

    /// Checks that the target fits an image of `size` and the model's class counts; `name`
    /// names the target in errors (e.g. `targets[2]`).
    pub fn check(
        &self,
        name: &str,
        size: ImageSize,
        num_object_classes: i64,
        num_affordances: usize,
    ) -> Result<()> {
        let invalid = |reason: String| {
            Err(NetsError::InvalidInput {
                name: name.into(),
                reason,
            })
        };
        for (what, m) in [
            ("instance_map", &self.instance_map),
            ("affordance_map", &self.affordance_map),
        ] {
            if m.size() != size {
                return invalid(format!("{what} is {}, the image {size}", m.size()));
            }
        }
        let n = self.boxes.len();
        if self.classes.len() != n
            || self.affordance_presence.len() != n
            || self.instance_ids.len() != n
        {
            return invalid(format!(
                "{n} boxes but {} classes, {} presence vectors, {} instance ids",
                self.classes.len(),
                self.affordance_presence.len(),
                self.instance_ids.len()
            ));
        }
        if let Some(c) = self
            .classes
            .iter()
            .find(|&&c| !(1..num_object_classes).contains(&c))
        {
            return invalid(format!(
                "class {c} outside 1..{num_object_classes} (0 is the background)"
            ));
        }
        if let Some(p) = self
            .affordance_presence
            .iter()
            .find(|p| p.len() != num_affordances)
        {
            return invalid(format!(
                "presence vector of length {}, expected {num_affordances}",
                p.len()
            ));
        }
        if let Some(b) = self
            .boxes
            .iter()
            .find(|b| b.iter().any(|v| !v.is_finite()) || b[2] <= b[0] || b[3] <= b[1])
        {
            return invalid(format!("box {b:?} is not finite with x2 > x1 and y2 > y1"));
        }
        Ok(())
    }
}

/// Labels of `references` against the ground-truth boxes `gt` by IoU (CPU, as torchvision's
/// `box_iou` followed by its `Matcher`).
pub fn match_boxes(
    gt: &[[f32; 4]],
    references: &[[f32; 4]],
    matcher: &Matcher,
) -> Result<Vec<Match>> {
    let ious: Vec<f32> = gt
        .iter()
        .flat_map(|g| references.iter().map(move |r| iou(g, r)))
        .collect();
    matcher.assign(&ious, gt.len(), references.len())
}

/// torchvision's `BalancedPositiveNegativeSampler` for one image: at most
/// `batch · positive_fraction` positives, then negatives up to `batch` in all, each drawn
/// uniformly at random (`torch.randperm`, so `tch::manual_seed` makes it reproducible).
/// Returns (positive, negative) indices into `matches`; ignored references are never drawn.
pub fn sample_balanced(
    matches: &[Match],
    batch: usize,
    positive_fraction: f64,
) -> Result<(Vec<usize>, Vec<usize>)> {
    let positives: Vec<usize> = (0..matches.len())
        .filter(|&i| matches!(matches[i], Match::Gt(_)))
        .collect();
    let negatives: Vec<usize> = (0..matches.len())
        .filter(|&i| matches[i] == Match::Background)
        .collect();
    let num_pos = positives
        .len()
        .min((batch as f64 * positive_fraction) as usize);
    let num_neg = negatives.len().min(batch - num_pos);
    Ok((
        random_subset(&positives, num_pos)?,
        random_subset(&negatives, num_neg)?,
    ))
}

/// `count` distinct elements of `items` (all of them when `count ≥ items.len()`), in random
/// order (`torch.randperm`).
pub fn random_subset(items: &[usize], count: usize) -> Result<Vec<usize>> {
    let count = count.min(items.len());
    if count == 0 {
        return Ok(Vec::new());
    }
    let perm =
        Tensor::randperm(items.len() as i64, (Kind::Int64, Device::Cpu)).narrow(0, 0, count as i64);
    Ok(Vec::<i64>::try_from(perm)?
        .into_iter()
        .map(|p| items[p as usize])
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 8x6 image: instance 1 (class 3) on rows 1..=3, cols 1..=2 with contain on row 1 and
    /// wrap-grasp below; instance 2 (class 5) a single support pixel at (y 4, x 6); instance
    /// 7 listed but absent.
    fn maps() -> (LabelMap, LabelMap) {
        let size = ImageSize::new(8, 6);
        let inst = LabelMap::from_fn(size, |y, x| match (y, x) {
            (1..=3, 1..=2) => [1],
            (4, 6) => [2],
            _ => [0],
        });
        let aff = LabelMap::from_fn(size, |y, x| match (y, x) {
            (1, 1..=2) => [1],
            (2..=3, 1..=2) => [2],
            (4, 6) => [3],
            (0, 0) => [2], // outside every instance: must not count
            _ => [0],
        });
        (inst, aff)
    }

    #[test]
    fn test_from_labels_boxes_and_presence() {
        let (inst, aff) = maps();
        let t = DetTarget::from_labels(&inst, &aff, &[(1, 3), (2, 5), (7, 1)], 3).unwrap();
        assert_eq!(t.boxes, [[1.0, 1.0, 3.0, 4.0], [6.0, 4.0, 7.0, 5.0]]);
        assert_eq!(t.classes, [3, 5]);
        assert_eq!(t.instance_ids, [1, 2]);
        assert_eq!(
            t.affordance_presence,
            [vec![1.0, 1.0, 0.0], vec![0.0, 0.0, 1.0]]
        );
        let only1 = t.instance_affordance(0);
        assert_eq!(only1.get(1, 1), 1);
        assert_eq!(only1.get(3, 2), 2);
        assert_eq!(only1.get(4, 6), 0);
        assert_eq!(only1.get(0, 0), 0);
        t.check("t", ImageSize::new(8, 6), 9, 3).unwrap();
        assert!(t.check("t", ImageSize::new(8, 5), 9, 3).is_err());
        assert!(t.check("t", ImageSize::new(8, 6), 5, 3).is_err()); // class 5 of 0..5
        assert!(DetTarget::from_labels(&inst, &aff, &[(0, 1)], 3).is_err());
        assert!(DetTarget::from_labels(&inst, &aff, &[(1, 0)], 3).is_err());
        assert!(DetTarget::from_labels(&inst, &aff, &[(1, 1), (1, 2)], 3).is_err());
        let small = LabelMap::filled(ImageSize::new(4, 4), 0);
        assert!(DetTarget::from_labels(&inst, &small, &[], 3).is_err());
    }

    #[test]
    fn test_hflip_mirrors_boxes_and_maps() {
        let (inst, aff) = maps();
        let t = DetTarget::from_labels(&inst, &aff, &[(1, 3), (2, 5)], 3).unwrap();
        let f = t.hflip();
        // W = 8: cols 1..=2 → 5..=6, i.e. edges [5, 7); col 6 → col 1, edges [1, 2).
        assert_eq!(f.boxes, [[5.0, 1.0, 7.0, 4.0], [1.0, 4.0, 2.0, 5.0]]);
        assert_eq!(f.instance_map.get(1, 6), 1);
        assert_eq!(f.affordance_map.get(1, 5), 1);
        assert_eq!(f.affordance_map.get(4, 1), 3);
        assert_eq!(f.affordance_map.get(0, 7), 2);
        // Rebuilding from the mirrored maps gives the mirrored target; flipping twice is
        // the identity.
        let rebuilt =
            DetTarget::from_labels(&f.instance_map, &f.affordance_map, &[(1, 3), (2, 5)], 3)
                .unwrap();
        assert_eq!(rebuilt, f);
        assert_eq!(f.hflip(), t);
    }

    #[test]
    fn test_sampler_caps_and_excludes_ignored() {
        tch::manual_seed(0);
        let mut matches = vec![Match::Gt(0); 10];
        matches.extend(vec![Match::Background; 30]);
        matches.extend(vec![Match::Ignored; 5]);
        let (pos, neg) = sample_balanced(&matches, 16, 0.25).unwrap();
        assert_eq!((pos.len(), neg.len()), (4, 12));
        assert!(pos.iter().all(|&i| i < 10));
        assert!(neg.iter().all(|&i| (10..40).contains(&i)));
        let mut distinct = neg.clone();
        distinct.sort_unstable();
        distinct.dedup();
        assert_eq!(distinct.len(), 12);
        // Few positives: negatives fill the batch.
        let (pos, neg) = sample_balanced(&matches[8..], 16, 0.5).unwrap();
        assert_eq!((pos.len(), neg.len()), (2, 14));
        assert_eq!(
            match_boxes(
                &[[0.0, 0.0, 2.0, 2.0]],
                &[[0.0, 0.0, 2.0, 2.0], [5.0, 5.0, 6.0, 6.0]],
                &Matcher::rpn()
            )
            .unwrap(),
            [Match::Gt(0), Match::Background]
        );
    }
}
