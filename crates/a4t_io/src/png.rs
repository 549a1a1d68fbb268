//! PNG (and JPEG for reading colour) through the `image` crate.

use crate::{IoError, atomic::write_atomic};
use a4t_core::{DepthMap, Image, ImageSize, LabelMap, RgbImage};
use image::{DynamicImage, ImageFormat};
use std::path::Path;

fn open(path: &Path) -> Result<DynamicImage, IoError> {
    let bytes = std::fs::read(path).map_err(|e| IoError::io(path, e))?;
    image::load_from_memory(&bytes).map_err(|e| IoError::decode(path, e))
}

fn size_of(img: &DynamicImage) -> ImageSize {
    ImageSize::new(img.width() as usize, img.height() as usize)
}

/// Reads an 8-bit colour image (PNG or JPEG); grey images are expanded to RGB, alpha dropped.
pub fn read_rgb(path: &Path) -> Result<RgbImage, IoError> {
    let img = open(path)?;
    let size = size_of(&img);
    if img.color().bytes_per_pixel() / img.color().channel_count() > 1 {
        return Err(IoError::content(
            path,
            format!("expected an 8-bit colour image, found {:?}", img.color()),
        ));
    }
    Image::try_new(size, img.into_rgb8().into_raw()).map_err(|e| IoError::content(path, e))
}

/// Reads an 8-bit colour image (PNG or JPEG) that must be RGB (an alpha channel is
/// dropped): unlike [`read_rgb`], a grey or 16-bit image is an error, for inputs where a
/// grey image means the wrong file (a depth or label map given as the colour frame).
pub fn read_rgb8_strict(path: &Path) -> Result<RgbImage, IoError> {
    let img = open(path)?;
    let size = size_of(&img);
    match img.color() {
        image::ColorType::Rgb8 | image::ColorType::Rgba8 => {
            Image::try_new(size, img.into_rgb8().into_raw()).map_err(|e| IoError::content(path, e))
        }
        other => Err(IoError::content(
            path,
            format!("expected an 8-bit RGB colour image, found {other:?}"),
        )),
    }
}

/// Reads an 8-bit single-channel label PNG (instance ids, affordances, boundaries).
pub fn read_labels(path: &Path) -> Result<LabelMap, IoError> {
    let img = open(path)?;
    let size = size_of(&img);
    match img {
        DynamicImage::ImageLuma8(g) => {
            Image::try_new(size, g.into_raw()).map_err(|e| IoError::content(path, e))
        }
        other => Err(IoError::content(
            path,
            format!(
                "expected an 8-bit single-channel label PNG, found {:?}",
                other.color()
            ),
        )),
    }
}

/// Reads a 16-bit single-channel PNG as raw integers.
pub fn read_u16(path: &Path) -> Result<Image<u16, 1>, IoError> {
    let img = open(path)?;
    let size = size_of(&img);
    match img {
        DynamicImage::ImageLuma16(g) => {
            Image::try_new(size, g.into_raw()).map_err(|e| IoError::content(path, e))
        }
        other => Err(IoError::content(
            path,
            format!(
                "expected a 16-bit single-channel PNG, found {:?}",
                other.color()
            ),
        )),
    }
}

/// Reads a 16-bit depth PNG: metres = value / `units_per_m`; 0 stays 0 (no measurement).
pub fn read_depth_u16(path: &Path, units_per_m: f64) -> Result<DepthMap, IoError> {
    if !(units_per_m.is_finite() && units_per_m > 0.0) {
        return Err(IoError::content(
            path,
            format!("depth scale {units_per_m} must be finite and > 0"),
        ));
    }
    let raw = read_u16(path)?;
    Ok(raw.map(|v| [(v[0] as f64 / units_per_m) as f32]))
}

/// Converts depth in metres to 16-bit units: round to nearest, clip to [0, 65535],
/// invalid → 0.
pub fn depth_to_u16(depth: &DepthMap, units_per_m: f64) -> Image<u16, 1> {
    depth.map(|d| {
        let d = d[0] as f64;
        [if d.is_finite() && d > 0.0 {
            (d * units_per_m).round().clamp(0.0, 65535.0) as u16
        } else {
            0
        }]
    })
}

fn save(path: &Path, img: DynamicImage) -> Result<(), IoError> {
    write_atomic(path, |tmp| {
        img.save_with_format(tmp, ImageFormat::Png)
            .map_err(|e| IoError::decode(tmp, e))
    })
}

/// Writes a 16-bit single-channel PNG.
pub fn write_u16(path: &Path, img: &Image<u16, 1>) -> Result<(), IoError> {
    let buf = image::ImageBuffer::<image::Luma<u16>, _>::from_raw(
        img.width() as u32,
        img.height() as u32,
        img.as_slice().to_vec(),
    )
    .ok_or_else(|| IoError::content(path, "buffer size does not match image size"))?;
    save(path, DynamicImage::ImageLuma16(buf))
}

/// Writes depth in metres as a 16-bit PNG with `units_per_m` (see [`depth_to_u16`]).
pub fn write_depth_u16(path: &Path, depth: &DepthMap, units_per_m: f64) -> Result<(), IoError> {
    write_u16(path, &depth_to_u16(depth, units_per_m))
}

/// Writes an 8-bit single-channel PNG.
pub fn write_labels(path: &Path, img: &LabelMap) -> Result<(), IoError> {
    let buf = image::GrayImage::from_raw(
        img.width() as u32,
        img.height() as u32,
        img.as_slice().to_vec(),
    )
    .ok_or_else(|| IoError::content(path, "buffer size does not match image size"))?;
    save(path, DynamicImage::ImageLuma8(buf))
}

/// Writes an 8-bit RGB PNG.
pub fn write_rgb(path: &Path, img: &RgbImage) -> Result<(), IoError> {
    let buf = image::RgbImage::from_raw(
        img.width() as u32,
        img.height() as u32,
        img.as_slice().to_vec(),
    )
    .ok_or_else(|| IoError::content(path, "buffer size does not match image size"))?;
    save(path, DynamicImage::ImageRgb8(buf))
}
