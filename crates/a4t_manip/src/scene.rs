//! A frame's inputs to the proposals, checked once, and each object's pixels per
//! affordance class.

use crate::ManipError;
use a4t_core::labels::Affordance;
use a4t_core::normals::is_valid_normal;
use a4t_core::{DepthMap, Intrinsics, LabelMap, NormalMap, Pose};
use a4t_geom::Plane;

/// Everything the proposals read. Any depth works (ground truth, raw, a reconstruction),
/// so that each stage can be measured alone.
#[derive(Debug, Clone, Copy)]
pub struct SceneInputs<'a> {
    /// Depth, metres, 0 or non-finite = missing.
    pub depth: &'a DepthMap,
    /// 0 background, k = object k.
    pub instances: &'a LabelMap,
    /// 0 background, 1 contain, 2 wrap-grasp, 3 support.
    pub affordance: &'a LabelMap,
    /// Camera-frame unit normals (OpenCV frame, towards the camera); (0,0,0) = unknown.
    pub normals: &'a NormalMap,
    /// The camera.
    pub intrinsics: &'a Intrinsics,
    /// The table plane (camera frame), if known: it defines "vertical" and the table
    /// checks.
    pub table: Option<&'a Plane>,
    /// `robot_from_camera`, if known: every pose is then given in the robot frame too.
    pub robot_from_camera: Option<&'a Pose>,
}

impl SceneInputs<'_> {
    /// Fails unless every map has the intrinsics' size and the intrinsics are valid.
    pub fn validate(&self) -> Result<(), ManipError> {
        self.intrinsics.validate()?;
        let expected = self.intrinsics.size();
        for (what, got) in [
            ("depth", self.depth.size()),
            ("instance map", self.instances.size()),
            ("affordance map", self.affordance.size()),
            ("normal map", self.normals.size()),
        ] {
            a4t_core::SizeMismatch::check(what, expected, got)?;
        }
        Ok(())
    }

    /// The camera-frame point of pixel `i` (row-major index), if its depth is valid.
    pub fn point(&self, i: usize) -> Option<[f64; 3]> {
        let w = self.depth.width();
        let d = self.depth.as_slice()[i];
        (d.is_finite() && d > 0.0).then(|| {
            self.intrinsics
                .unproject((i % w) as f64, (i / w) as f64, d as f64)
        })
    }

    /// The unit normal of pixel `i`, if valid.
    pub fn normal(&self, i: usize) -> Option<[f64; 3]> {
        let s = &self.normals.as_slice()[3 * i..3 * i + 3];
        let n = [s[0], s[1], s[2]];
        is_valid_normal(n).then(|| n.map(f64::from))
    }

    /// 4-neighbours of pixel `i`.
    pub fn neighbours(&self, i: usize) -> impl Iterator<Item = usize> {
        let (w, h) = (self.depth.width(), self.depth.height());
        let (y, x) = (i / w, i % w);
        [
            (y > 0).then(|| i - w),
            (y + 1 < h).then(|| i + w),
            (x > 0).then(|| i - 1),
            (x + 1 < w).then(|| i + 1),
        ]
        .into_iter()
        .flatten()
    }
}

/// One object's pixels (row-major indices), all and per affordance class.
#[derive(Debug, Clone, Default)]
pub struct ObjectPixels {
    /// Instance id.
    pub id: u8,
    /// Every pixel of the instance.
    pub all: Vec<usize>,
    /// Pixels per affordance id (index 0 = background label on the instance).
    pub by_class: [Vec<usize>; 4],
}

impl ObjectPixels {
    /// The pixels of one class.
    pub fn class(&self, a: Affordance) -> &[usize] {
        &self.by_class[a.id() as usize]
    }
}

/// Every instance present, ascending id (one pass over the maps).
pub fn object_pixels(inputs: &SceneInputs<'_>) -> Vec<ObjectPixels> {
    let mut by_id: Vec<Option<ObjectPixels>> = vec![None; 256];
    for (i, (&k, &a)) in inputs
        .instances
        .as_slice()
        .iter()
        .zip(inputs.affordance.as_slice())
        .enumerate()
    {
        if k == 0 {
            continue;
        }
        let o = by_id[k as usize].get_or_insert_with(|| ObjectPixels {
            id: k,
            ..ObjectPixels::default()
        });
        o.all.push(i);
        if let Some(list) = o.by_class.get_mut(a as usize) {
            list.push(i);
        }
    }
    by_id.into_iter().flatten().collect()
}

/// The rim pixels of an object: its non-contain pixels 4-adjacent to its contain region.
///
/// The contain region's boundary [A4T, Sec. III-D] is taken on the rim's side: on the
/// near side of the opening the contain pixels next to the rim see the inside of the
/// cavity, centimetres below the rim, while the pixels across the edge see the rim itself
/// (the multi-step reconstruction fits its rim plane to the same pixels).
pub fn rim_pixels(inputs: &SceneInputs<'_>, object: &ObjectPixels) -> Vec<usize> {
    let contain = Affordance::Contain.id();
    let (inst, aff) = (inputs.instances.as_slice(), inputs.affordance.as_slice());
    let mut rim: Vec<usize> = object
        .class(Affordance::Contain)
        .iter()
        .flat_map(|&c| inputs.neighbours(c))
        .filter(|&n| inst[n] == object.id && aff[n] != contain)
        .collect();
    rim.sort_unstable();
    rim.dedup();
    rim
}

#[cfg(test)]
mod tests {
    use super::*;
    use a4t_core::ImageSize;

    #[test]
    fn test_rim_is_the_ring_around_contain_on_the_same_instance() {
        let size = ImageSize::new(5, 5);
        // Instance 1 covers everything but the last column (instance 2); contain is the
        // centre pixel (2, 2) and (2, 3); (2, 4) belongs to the other instance.
        let inst = LabelMap::from_fn(size, |_, x| [if x == 4 { 2 } else { 1 }]);
        let aff = LabelMap::from_fn(size, |y, x| {
            [if y == 2 && (x == 2 || x == 3) { 1 } else { 2 }]
        });
        let depth = DepthMap::filled(size, 1.0);
        let normals = NormalMap::filled(size, 0.0);
        let k = Intrinsics::try_new(size, 10.0, 10.0, 2.0, 2.0).unwrap();
        let inputs = SceneInputs {
            depth: &depth,
            instances: &inst,
            affordance: &aff,
            normals: &normals,
            intrinsics: &k,
            table: None,
            robot_from_camera: None,
        };
        inputs.validate().unwrap();
        let objects = object_pixels(&inputs);
        assert_eq!(objects.len(), 2);
        let rim = rim_pixels(&inputs, &objects[0]);
        let idx = |y: usize, x: usize| y * 5 + x;
        assert_eq!(
            rim,
            vec![idx(1, 2), idx(1, 3), idx(2, 1), idx(3, 2), idx(3, 3)]
        );
        assert!(inputs.normal(0).is_none());
        let p = inputs.point(idx(2, 2)).unwrap();
        assert_eq!(p, [0.0, 0.0, 1.0]);
    }

    #[test]
    fn test_size_mismatch_is_named() {
        let k = Intrinsics::try_new(ImageSize::new(4, 4), 10.0, 10.0, 2.0, 2.0).unwrap();
        let depth = DepthMap::filled(ImageSize::new(4, 3), 1.0);
        let labels = LabelMap::filled(ImageSize::new(4, 4), 0);
        let normals = NormalMap::filled(ImageSize::new(4, 4), 0.0);
        let e = SceneInputs {
            depth: &depth,
            instances: &labels,
            affordance: &labels,
            normals: &normals,
            intrinsics: &k,
            table: None,
            robot_from_camera: None,
        }
        .validate()
        .unwrap_err();
        assert!(e.to_string().contains("depth is 4x3"), "{e}");
    }
}
