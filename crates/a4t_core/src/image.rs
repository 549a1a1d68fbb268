//! Typed images: the channel count is part of the type, the size is a value.
//!
//! Layout follows kornia-rs: a row-major HWC buffer, indexed `(y, x)`.

use crate::{CoreError, SizeMismatch};
use serde::{Deserialize, Serialize};

/// Width and height of an image in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct ImageSize {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
}

impl ImageSize {
    /// A size of `width` columns and `height` rows.
    pub const fn new(width: usize, height: usize) -> Self {
        Self { width, height }
    }

    /// Number of pixels.
    pub const fn area(&self) -> usize {
        self.width * self.height
    }

    /// Linear index of pixel `(y, x)`.
    #[inline]
    pub const fn index(&self, y: usize, x: usize) -> usize {
        y * self.width + x
    }

    /// Whether the signed pixel `(y, x)` lies inside the image.
    #[inline]
    pub const fn contains(&self, y: isize, x: isize) -> bool {
        y >= 0 && x >= 0 && (y as usize) < self.height && (x as usize) < self.width
    }
}

impl std::fmt::Display for ImageSize {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{}", self.width, self.height)
    }
}

/// An image of `C` channels of `T`, stored row-major HWC.
#[derive(Debug, Clone, PartialEq)]
pub struct Image<T, const C: usize> {
    size: ImageSize,
    data: Vec<T>,
}

/// Depth in metres; `0` or non-finite means "no measurement".
pub type DepthMap = Image<f32, 1>;
/// Camera-frame unit normals (OpenCV frame, pointing towards the camera); `(0,0,0)` is invalid.
pub type NormalMap = Image<f32, 3>;
/// Per-pixel label ids (affordance, boundary or instance).
pub type LabelMap = Image<u8, 1>;
/// 8-bit sRGB colour.
pub type RgbImage = Image<u8, 3>;

impl<T: Clone, const C: usize> Image<T, C> {
    /// Wraps `data`; fails unless it holds exactly `width * height * C` values.
    pub fn try_new(size: ImageSize, data: Vec<T>) -> Result<Self, CoreError> {
        let expected = size.area() * C;
        if data.len() != expected {
            return Err(CoreError::BufferLength {
                width: size.width,
                height: size.height,
                channels: C,
                expected,
                actual: data.len(),
            });
        }
        Ok(Self { size, data })
    }

    /// An image with every value set to `value`.
    pub fn filled(size: ImageSize, value: T) -> Self {
        Self {
            size,
            data: vec![value; size.area() * C],
        }
    }

    /// Builds an image by calling `f(y, x)` for every pixel.
    pub fn from_fn(size: ImageSize, mut f: impl FnMut(usize, usize) -> [T; C]) -> Self {
        let mut data = Vec::with_capacity(size.area() * C);
        for y in 0..size.height {
            for x in 0..size.width {
                data.extend_from_slice(&f(y, x));
            }
        }
        Self { size, data }
    }

    /// Size in pixels.
    pub fn size(&self) -> ImageSize {
        self.size
    }
    /// Columns.
    pub fn width(&self) -> usize {
        self.size.width
    }
    /// Rows.
    pub fn height(&self) -> usize {
        self.size.height
    }
    /// The raw HWC buffer.
    pub fn as_slice(&self) -> &[T] {
        &self.data
    }
    /// The raw HWC buffer, mutable.
    pub fn as_mut_slice(&mut self) -> &mut [T] {
        &mut self.data
    }
    /// Consumes the image and returns its buffer.
    pub fn into_vec(self) -> Vec<T> {
        self.data
    }

    /// The `C` values of pixel `(y, x)`. Panics outside the image, like slice indexing.
    #[inline]
    pub fn pixel(&self, y: usize, x: usize) -> &[T] {
        let i = self.size.index(y, x) * C;
        &self.data[i..i + C]
    }

    /// The `C` values of pixel `(y, x)`, mutable.
    #[inline]
    pub fn pixel_mut(&mut self, y: usize, x: usize) -> &mut [T] {
        let i = self.size.index(y, x) * C;
        &mut self.data[i..i + C]
    }

    /// Fails unless `self` has `expected` size; `what` names the image in the error.
    pub fn check_size(&self, expected: ImageSize, what: &str) -> Result<(), SizeMismatch> {
        SizeMismatch::check(what.to_string(), expected, self.size)
    }

    /// Applies `f` to every pixel, producing an image of another type or channel count.
    pub fn map<U: Clone, const D: usize>(&self, mut f: impl FnMut(&[T]) -> [U; D]) -> Image<U, D> {
        let mut data = Vec::with_capacity(self.size.area() * D);
        for px in self.data.chunks_exact(C) {
            data.extend_from_slice(&f(px));
        }
        Image {
            size: self.size,
            data,
        }
    }

    /// Nearest-neighbour resize (right for label ids and masks; ClearGrasp resizes normals
    /// this way too). Source pixel = floor((dst + 0.5) * src / dst), as OpenCV's INTER_NEAREST_EXACT.
    pub fn resize_nearest(&self, dst_size: ImageSize) -> Self {
        let (sw, sh) = (self.size.width, self.size.height);
        Self::from_fn(dst_size, |y, x| {
            let sy = (((y as f64 + 0.5) * sh as f64 / dst_size.height as f64) as usize).min(sh - 1);
            let sx = (((x as f64 + 0.5) * sw as f64 / dst_size.width as f64) as usize).min(sw - 1);
            let p = self.pixel(sy, sx);
            std::array::from_fn(|c| p[c].clone())
        })
    }

    /// The sub-image of rows `y0..y0+size.height` and columns `x0..x0+size.width`.
    /// Panics if the window leaves the image.
    pub fn crop(&self, y0: usize, x0: usize, size: ImageSize) -> Self {
        Self::from_fn(size, |y, x| {
            let p = self.pixel(y0 + y, x0 + x);
            std::array::from_fn(|c| p[c].clone())
        })
    }
}

impl<T: Copy> Image<T, 1> {
    /// The value of single-channel pixel `(y, x)`.
    #[inline]
    pub fn get(&self, y: usize, x: usize) -> T {
        self.data[self.size.index(y, x)]
    }
    /// Sets single-channel pixel `(y, x)`.
    #[inline]
    pub fn set(&mut self, y: usize, x: usize, v: T) {
        let i = self.size.index(y, x);
        self.data[i] = v;
    }
}

impl<T: Copy, const C: usize> Image<T, C> {
    /// The values of pixel `(y, x)` as an array.
    #[inline]
    pub fn at(&self, y: usize, x: usize) -> [T; C] {
        let i = self.size.index(y, x) * C;
        std::array::from_fn(|c| self.data[i + c])
    }
    /// Sets pixel `(y, x)`.
    #[inline]
    pub fn put(&mut self, y: usize, x: usize, v: [T; C]) {
        let i = self.size.index(y, x) * C;
        self.data[i..i + C].copy_from_slice(&v);
    }
}

impl DepthMap {
    /// Whether pixel `(y, x)` holds a measurement (finite and > 0).
    #[inline]
    pub fn is_valid(&self, y: usize, x: usize) -> bool {
        is_valid_depth(self.get(y, x))
    }

    /// A copy with every non-finite or negative value replaced by 0 ("no measurement"),
    /// so that nothing downstream ever sees NaN.
    pub fn sanitized(&self) -> Self {
        self.map(|d| [if is_valid_depth(d[0]) { d[0] } else { 0.0 }])
    }

    /// Fraction of pixels with a measurement.
    pub fn valid_fraction(&self) -> f64 {
        let n = self
            .as_slice()
            .iter()
            .filter(|d| is_valid_depth(**d))
            .count();
        n as f64 / self.size().area().max(1) as f64
    }
}

/// Whether a depth value counts as a measurement: finite and strictly positive.
#[inline]
pub fn is_valid_depth(d: f32) -> bool {
    d.is_finite() && d > 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_try_new_checks_length() {
        let s = ImageSize::new(3, 2);
        assert!(Image::<u8, 3>::try_new(s, vec![0; 18]).is_ok());
        let e = Image::<u8, 3>::try_new(s, vec![0; 17]).unwrap_err();
        assert!(e.to_string().contains("needs 18"), "{e}");
    }

    #[test]
    fn test_indexing_is_row_major_hwc() {
        let img = Image::<u16, 2>::from_fn(ImageSize::new(4, 3), |y, x| [y as u16, x as u16]);
        assert_eq!(img.at(2, 3), [2, 3]);
        assert_eq!(img.as_slice()[(2 * 4 + 3) * 2], 2);
    }

    #[test]
    fn test_resize_nearest_halves() {
        let img = Image::<u8, 1>::from_fn(ImageSize::new(4, 4), |y, x| [(y * 4 + x) as u8]);
        let r = img.resize_nearest(ImageSize::new(2, 2));
        // floor((0+0.5)*2)=1, floor((1+0.5)*2)=3
        assert_eq!(r.as_slice(), &[5, 7, 13, 15]);
    }

    #[test]
    fn test_sanitized_removes_non_finite() {
        let d = DepthMap::try_new(
            ImageSize::new(4, 1),
            vec![1.0, f32::NAN, f32::INFINITY, -2.0],
        )
        .unwrap();
        assert_eq!(d.sanitized().as_slice(), &[1.0, 0.0, 0.0, 0.0]);
        assert!((d.valid_fraction() - 0.25).abs() < 1e-12);
    }
}
