//! OpenEXR float images: single-channel depth and 3-channel normals, through the `exr`
//! crate (OpenEXR file layout: <https://openexr.com/en/latest/OpenEXRFileLayout.html>).
//!
//! Readers accept half (f16) and float (f32) samples of the first layer at its largest
//! resolution level. Writers produce float32 scan-line files with ZIP compression, written
//! single-threaded in increasing line order so that the same image always gives the same
//! bytes (the generator's determinism test compares files byte for byte).

use crate::{IoError, atomic::write_atomic};
use a4t_core::{DepthMap, Image, ImageSize, NormalMap};
use exr::prelude::{
    AnyChannel, AnyChannels, Blocks, Compression, Encoding, FlatSamples, Image as ExrImage, Layer,
    LayerAttributes, LineOrder, ReadChannels, ReadLayers, WritableImage,
};
use std::path::Path;

/// The first layer of a file, all channels, as flat samples.
type FlatLayer = Layer<AnyChannels<FlatSamples>>;

/// The most pixels a layer may claim (8192 x 8192, 4.5x a 4K frame): the decoder
/// allocates what the header's data window says before it reads a sample, so a file of a
/// few hundred bytes claiming 100000 x 100000 would ask for 40 GB and abort the process.
pub const MAX_EXR_PIXELS: usize = 1 << 26;

/// Refuses a file whose header claims a layer larger than [`MAX_EXR_PIXELS`] (or more than
/// 16 channels), before anything is decoded.
fn check_claimed_size(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    let meta = exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(bytes), false)
        .map_err(|e| IoError::decode(path, format!("corrupt or truncated OpenEXR header ({e})")))?;
    for header in &meta.headers {
        let (w, h) = (header.layer_size.0, header.layer_size.1);
        let channels = header.channels.list.len();
        let pixels = w.saturating_mul(h);
        if pixels > MAX_EXR_PIXELS || channels > 16 {
            return Err(IoError::content(
                path,
                format!(
                    "the header claims a {w}x{h} layer with {channels} channels; a4t reads at                      most {MAX_EXR_PIXELS} pixels (8192x8192) and 16 channels"
                ),
            ));
        }
    }
    Ok(())
}

/// Reads and decodes the first valid layer of `path`.
fn read_layer(path: &Path) -> Result<FlatLayer, IoError> {
    let bytes = std::fs::read(path).map_err(|e| IoError::io(path, e))?;
    check_claimed_size(path, &bytes)?;
    let image = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .non_parallel()
        .pedantic()
        .from_buffered(std::io::Cursor::new(bytes))
        .map_err(|e| IoError::decode(path, format!("corrupt or truncated OpenEXR file ({e})")))?;
    Ok(image.layer_data)
}

/// The names of the channels of `layer`, for error messages.
fn channel_names(layer: &FlatLayer) -> String {
    let names: Vec<String> = layer
        .channel_data
        .list
        .iter()
        .map(|c| c.name.to_string())
        .collect();
    format!("[{}]", names.join(", "))
}

/// The samples of channel `name` as f32, row-major; `None` if the layer has no such channel.
fn channel_f32(path: &Path, layer: &FlatLayer, name: &str) -> Result<Option<Vec<f32>>, IoError> {
    let Some(ch) = layer.channel_data.list.iter().find(|c| c.name.eq(name)) else {
        return Ok(None);
    };
    if ch.sampling != exr::math::Vec2(1, 1) {
        return Err(IoError::content(
            path,
            format!("channel {name} is subsampled; only full-resolution channels are supported"),
        ));
    }
    let values = match &ch.sample_data {
        FlatSamples::F16(v) => v.iter().map(|h| h.to_f32()).collect(),
        FlatSamples::F32(v) => v.clone(),
        FlatSamples::U32(_) => {
            return Err(IoError::content(
                path,
                format!("channel {name} holds u32 samples; expected half or float"),
            ));
        }
    };
    Ok(Some(values))
}

fn layer_size(layer: &FlatLayer) -> ImageSize {
    ImageSize::new(layer.size.0, layer.size.1)
}

/// Reads depth in metres from an EXR: the `Y` channel if present, else `R` (ClearGrasp
/// stores depth in R). Non-finite values are kept as read; callers sanitise.
pub fn read_depth(path: &Path) -> Result<DepthMap, IoError> {
    let layer = read_layer(path)?;
    let size = layer_size(&layer);
    let values = match channel_f32(path, &layer, "Y")? {
        Some(v) => v,
        None => channel_f32(path, &layer, "R")?.ok_or_else(|| {
            IoError::content(
                path,
                format!(
                    "no depth channel: expected Y or R, found {}",
                    channel_names(&layer)
                ),
            )
        })?,
    };
    Image::try_new(size, values).map_err(|e| IoError::content(path, e))
}

/// Reads a 3-channel float EXR (R, G, B) such as ClearGrasp's normals, as stored.
pub fn read_rgb_f32(path: &Path) -> Result<NormalMap, IoError> {
    let layer = read_layer(path)?;
    let size = layer_size(&layer);
    let mut planes = Vec::with_capacity(3);
    for name in ["R", "G", "B"] {
        let plane = channel_f32(path, &layer, name)?.ok_or_else(|| {
            IoError::content(
                path,
                format!(
                    "missing channel {name}: expected R, G, B, found {}",
                    channel_names(&layer)
                ),
            )
        })?;
        if plane.len() != size.area() {
            return Err(IoError::content(
                path,
                format!(
                    "channel {name} holds {} samples for a {size} image",
                    plane.len()
                ),
            ));
        }
        planes.push(plane);
    }
    let mut data = Vec::with_capacity(size.area() * 3);
    for ((r, g), b) in planes[0].iter().zip(&planes[1]).zip(&planes[2]) {
        data.extend([*r, *g, *b]);
    }
    Image::try_new(size, data).map_err(|e| IoError::content(path, e))
}

/// Encodes `channels` (name, row-major f32 plane) as one float32 ZIP scan-line layer and
/// writes it atomically. Single-threaded and in increasing line order: deterministic bytes.
fn write_channels(
    path: &Path,
    size: ImageSize,
    channels: Vec<(&str, Vec<f32>)>,
) -> Result<(), IoError> {
    if size.area() == 0 {
        return Err(IoError::content(
            path,
            format!("cannot write an empty {size} image as OpenEXR"),
        ));
    }
    let list = channels
        .into_iter()
        .map(|(name, v)| AnyChannel::new(name, FlatSamples::F32(v)))
        .collect();
    let encoding = Encoding {
        compression: Compression::ZIP16,
        blocks: Blocks::ScanLines,
        line_order: LineOrder::Increasing,
    };
    let layer = Layer::new(
        (size.width, size.height),
        LayerAttributes::default(),
        encoding,
        AnyChannels::sort(list),
    );
    let image = ExrImage::from_layer(layer);
    write_atomic(path, |tmp| {
        let mut bytes = std::io::Cursor::new(Vec::new());
        image
            .write()
            .non_parallel()
            .to_buffered(&mut bytes)
            .map_err(|e| IoError::content(path, format!("cannot encode OpenEXR: {e}")))?;
        std::fs::write(tmp, bytes.into_inner()).map_err(|e| IoError::io(tmp, e))
    })
}

/// Writes depth in metres as a single-channel float32 EXR (channel `Y`), atomically.
pub fn write_depth(path: &Path, depth: &DepthMap) -> Result<(), IoError> {
    write_channels(path, depth.size(), vec![("Y", depth.as_slice().to_vec())])
}

/// Writes a 3-channel float32 EXR (R, G, B), atomically.
pub fn write_rgb_f32(path: &Path, img: &NormalMap) -> Result<(), IoError> {
    let px = img.as_slice();
    let plane = |c: usize| px.iter().skip(c).step_by(3).copied().collect::<Vec<f32>>();
    write_channels(
        path,
        img.size(),
        vec![("R", plane(0)), ("G", plane(1)), ("B", plane(2))],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn depth_fixture() -> DepthMap {
        DepthMap::from_fn(ImageSize::new(37, 23), |y, x| {
            [match (y * 37 + x) % 11 {
                0 => 0.0,
                1 => f32::NAN,
                2 => f32::INFINITY,
                k => 0.3 + 0.0137 * (y as f32) + 1e-4 * (x as f32) + k as f32 * 1e-7,
            }]
        })
    }

    fn bits(img: &[f32]) -> Vec<u32> {
        img.iter().map(|v| v.to_bits()).collect()
    }

    #[test]
    fn test_depth_round_trip_is_exact_and_deterministic() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.exr"), dir.path().join("b.exr"));
        let d = depth_fixture();
        write_depth(&a, &d).unwrap();
        write_depth(&b, &d).unwrap();
        let back = read_depth(&a).unwrap();
        assert_eq!(back.size(), d.size());
        // NaN != NaN, so compare bit patterns.
        assert_eq!(bits(back.as_slice()), bits(d.as_slice()));
        assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    }

    #[test]
    fn test_rgb_round_trip_is_exact() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("n.exr");
        let n = NormalMap::from_fn(ImageSize::new(19, 41), |y, x| {
            let a = (y * 19 + x) as f32 * 0.01;
            [a.cos() * 0.6, a.sin() * 0.6, -0.8]
        });
        write_rgb_f32(&p, &n).unwrap();
        let back = read_rgb_f32(&p).unwrap();
        assert_eq!(back, n);
        // The channel order R, G, B survives the alphabetical sort of the file.
        assert_eq!(back.at(0, 1), n.at(0, 1));
    }

    #[test]
    fn test_f16_r_channel_is_read_as_depth() {
        // An RGB half-float file as ClearGrasp writes it: depth in R, no Y.
        use exr::prelude::f16;
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("half.exr");
        let vals: Vec<f32> = (0..12).map(|i| 0.25 * i as f32).collect(); // exact in f16
        let ch = |name: &str, v: &[f32]| {
            AnyChannel::new(
                name,
                FlatSamples::F16(v.iter().map(|x| f16::from_f32(*x)).collect()),
            )
        };
        let zeros = vec![0.0; 12];
        let layer = Layer::new(
            (4, 3),
            LayerAttributes::default(),
            Encoding::default(),
            AnyChannels::sort(
                [ch("R", &vals), ch("G", &zeros), ch("B", &zeros)]
                    .into_iter()
                    .collect(),
            ),
        );
        ExrImage::from_layer(layer).write().to_file(&p).unwrap();
        let d = read_depth(&p).unwrap();
        assert_eq!(d.size(), ImageSize::new(4, 3));
        assert_eq!(d.as_slice(), &vals[..]);
        assert_eq!(d.get(2, 3), 2.75);
    }
}
