//! Hand-drawn scenes shared by the detector tests: flat "containers" on a textured
//! background, each a box with a contain band on top, wrap-grasp in the middle and support at
//! the bottom, coloured by affordance so that the masks are learnable by a tiny network.

use a4t_core::{ImageSize, LabelMap};
use a4t_nets::det::DetTarget;
use tch::Tensor;

/// Image size of the scenes.
pub const SIZE: ImageSize = ImageSize::new(128, 96);

/// One object: pixel extents `[x0, x1) x [y0, y1)`, its class, and whether it has a
/// contain band.
#[derive(Debug, Clone, Copy)]
pub struct Object {
    pub x0: usize,
    pub y0: usize,
    pub x1: usize,
    pub y1: usize,
    pub class: i64,
    pub contain: bool,
}

/// The affordance id of pixel row `y` of `o`: the top quarter contain (if any), the bottom
/// fifth support, wrap-grasp between.
fn band(o: &Object, y: usize) -> u8 {
    let h = o.y1 - o.y0;
    if o.contain && y < o.y0 + h / 4 {
        1
    } else if y >= o.y1 - h / 5 {
        3
    } else {
        2
    }
}

/// The scene's RGB image `[3, H, W]` in [0, 1] and its target (instance ids 1, 2, ...).
pub fn scene(objects: &[Object]) -> (Tensor, DetTarget) {
    let (w, h) = (SIZE.width, SIZE.height);
    let mut inst = LabelMap::filled(SIZE, 0);
    let mut aff = LabelMap::filled(SIZE, 0);
    for (k, o) in objects.iter().enumerate() {
        for y in o.y0..o.y1 {
            for x in o.x0..o.x1 {
                inst.set(y, x, k as u8 + 1);
                aff.set(y, x, band(o, y));
            }
        }
    }
    let colours = [[0.9f32, 0.25, 0.2], [0.25, 0.8, 0.3], [0.2, 0.3, 0.95]];
    let mut rgb = vec![0f32; 3 * w * h];
    for y in 0..h {
        for x in 0..w {
            let a = aff.get(y, x);
            let c = if a == 0 {
                // Grey checkerboard with a gradient, so the background is not flat.
                let v = 0.35 + 0.1 * (((x / 8) + (y / 8)) % 2) as f32 + 0.1 * x as f32 / w as f32;
                [v, v, v]
            } else {
                colours[a as usize - 1]
            };
            for ch in 0..3 {
                rgb[ch * w * h + y * w + x] = c[ch];
            }
        }
    }
    let classes: Vec<(u8, i64)> = objects
        .iter()
        .enumerate()
        .map(|(k, o)| (k as u8 + 1, o.class))
        .collect();
    let target = DetTarget::from_labels(&inst, &aff, &classes, 3).expect("valid scene");
    let image = Tensor::from_slice(&rgb).view([3, h as i64, w as i64]);
    (image, target)
}

/// Two fixed scenes of two objects each: tall containers (class 2) with all three
/// affordances, square ones (class 5) without contain.
pub fn two_scenes() -> Vec<(Tensor, DetTarget)> {
    let tall = |x0, y0| Object {
        x0,
        y0,
        x1: x0 + 36,
        y1: y0 + 64,
        class: 2,
        contain: true,
    };
    let square = |x0, y0| Object {
        x0,
        y0,
        x1: x0 + 40,
        y1: y0 + 40,
        class: 5,
        contain: false,
    };
    vec![
        scene(&[tall(10, 14), square(72, 34)]),
        scene(&[square(14, 8), tall(80, 26)]),
    ]
}
