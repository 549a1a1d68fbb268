//! PLY point clouds (Turk, "The PLY Polygon File Format", 1994; the property names are
//! those Open3D, MeshLab and CloudCompare use: `x y z`, `red green blue`, `nx ny nz`).
//!
//! [`write_ply`] writes `binary_little_endian 1.0` with float positions, optional uchar
//! colours and optional float normals. [`read_ply`] reads `binary_little_endian` and
//! `ascii` files whose first element is `vertex`, with any scalar property types; other
//! properties and later elements (faces) are skipped. Non-finite positions are rejected
//! on both sides: NaN must never reach a solver (DESIGN.md, "Conventions").

use crate::{IoError, atomic::write_bytes};
use a4t_core::PointCloud;
use std::path::Path;

/// Writes `cloud` as binary little-endian PLY, atomically.
pub fn write_ply(path: &Path, cloud: &PointCloud) -> Result<(), IoError> {
    let n = cloud.points.len();
    for (what, len) in [
        ("colours", cloud.colors.as_ref().map(Vec::len)),
        ("normals", cloud.normals.as_ref().map(Vec::len)),
    ] {
        if let Some(len) = len.filter(|l| *l != n) {
            return Err(IoError::content(
                path,
                format!("point cloud has {n} points but {len} {what}"),
            ));
        }
    }
    if let Some(i) = cloud
        .points
        .iter()
        .position(|p| p.iter().any(|v| !v.is_finite()))
    {
        return Err(IoError::content(
            path,
            format!(
                "point {i} has a non-finite coordinate {:?}",
                cloud.points[i]
            ),
        ));
    }
    let mut header = String::from("ply\nformat binary_little_endian 1.0\ncomment a4t\n");
    header.push_str(&format!("element vertex {n}\n"));
    header.push_str("property float x\nproperty float y\nproperty float z\n");
    if cloud.colors.is_some() {
        header.push_str("property uchar red\nproperty uchar green\nproperty uchar blue\n");
    }
    if cloud.normals.is_some() {
        header.push_str("property float nx\nproperty float ny\nproperty float nz\n");
    }
    header.push_str("end_header\n");
    let stride =
        12 + cloud.colors.as_ref().map_or(0, |_| 3) + cloud.normals.as_ref().map_or(0, |_| 12);
    let mut bytes = Vec::with_capacity(header.len() + n * stride);
    bytes.extend_from_slice(header.as_bytes());
    for i in 0..n {
        for v in cloud.points[i] {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        if let Some(c) = &cloud.colors {
            bytes.extend_from_slice(&c[i]);
        }
        if let Some(nm) = &cloud.normals {
            for v in nm[i] {
                bytes.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    write_bytes(path, &bytes)
}

/// A PLY scalar type.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    /// Both the 1994 names and the sized aliases (`float32`, `uint8`, …).
    fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }

    /// Decodes one little-endian value; `b` has exactly `size()` bytes.
    fn decode_le(self, b: &[u8]) -> f64 {
        match self {
            Self::I8 => b[0] as i8 as f64,
            Self::U8 => b[0] as f64,
            Self::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Self::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Self::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Self::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Self::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Self::F64 => f64::from_le_bytes(std::array::from_fn(|i| b[i])),
        }
    }
}

/// The parts of a PLY header this reader needs.
struct Header {
    ascii: bool,
    vertices: usize,
    /// Vertex properties in file order.
    props: Vec<(String, Scalar)>,
    /// Byte offset of the body.
    body: usize,
}

fn parse_header(bytes: &[u8]) -> Result<Header, String> {
    const END: &[u8] = b"end_header";
    let end = bytes
        .windows(END.len())
        .position(|w| w == END)
        .ok_or("no `end_header` line: not a PLY file or a truncated header")?;
    let mut body = end + END.len();
    // The header ends with "\n" (or "\r\n").
    if bytes.get(body) == Some(&b'\r') {
        body += 1;
    }
    if bytes.get(body) != Some(&b'\n') {
        return Err("`end_header` is not followed by a newline".into());
    }
    body += 1;
    let text = std::str::from_utf8(&bytes[..end]).map_err(|_| "header is not text")?;
    let mut lines = text.lines().map(str::trim);
    if lines.next() != Some("ply") {
        return Err("does not start with `ply` (bad magic)".into());
    }
    let mut format = None;
    let mut vertices = None;
    let mut props = Vec::new();
    // Which element the current `property` lines belong to: 0 = before any, 1 = vertex
    // (which must come first), 2 = a later element.
    let mut current = 0;
    for line in lines {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            [] | ["comment", ..] | ["obj_info", ..] => {}
            ["format", f, version] => {
                if *version != "1.0" {
                    return Err(format!("unsupported PLY version {version}"));
                }
                format = Some(match *f {
                    "ascii" => true,
                    "binary_little_endian" => false,
                    other => {
                        return Err(format!(
                            "format {other} is not supported (ascii or binary_little_endian)"
                        ));
                    }
                });
            }
            ["element", name, count] => {
                let count: usize = count
                    .parse()
                    .map_err(|_| format!("bad element count `{count}` for {name}"))?;
                if vertices.is_none() {
                    if *name != "vertex" {
                        return Err(format!("first element is `{name}`, expected `vertex`"));
                    }
                    vertices = Some(count);
                    current = 1;
                } else {
                    current = 2;
                }
            }
            ["property", "list", ..] if current == 1 => {
                return Err("list properties on vertices are not supported".into());
            }
            ["property", ty, name] if current == 1 => {
                let ty =
                    Scalar::parse(ty).ok_or_else(|| format!("unknown property type `{ty}`"))?;
                props.push((name.to_string(), ty));
            }
            ["property", ..] if current == 2 => {}
            _ => return Err(format!("unexpected header line `{line}`")),
        }
    }
    Ok(Header {
        ascii: format.ok_or("no `format` line")?,
        vertices: vertices.ok_or("no `element vertex` line")?,
        props,
        body,
    })
}

/// Reads a PLY point cloud (binary little-endian or ASCII). Colours are read when
/// `red green blue` are all present, normals when `nx ny nz` are.
pub fn read_ply(path: &Path) -> Result<PointCloud, IoError> {
    let bytes = std::fs::read(path).map_err(|e| IoError::io(path, e))?;
    let h = parse_header(&bytes).map_err(|r| IoError::decode(path, format!("PLY header: {r}")))?;
    let find = |name: &str| h.props.iter().position(|(n, _)| n == name);
    let group = |names: [&str; 3]| -> Option<[usize; 3]> {
        Some([find(names[0])?, find(names[1])?, find(names[2])?])
    };
    let xyz = group(["x", "y", "z"])
        .ok_or_else(|| IoError::content(path, "vertex element lacks x, y, z properties"))?;
    let rgb = group(["red", "green", "blue"]);
    let nrm = group(["nx", "ny", "nz"]);
    let body = &bytes[h.body..];
    let stride: usize = h.props.iter().map(|(_, t)| t.size()).sum();
    // Check the vertex count against the file before allocating: a corrupt count must
    // give an error, not an allocation failure.
    let needed = h.vertices.checked_mul(stride);
    if !h.ascii && needed.is_none_or(|n| n > body.len()) {
        return Err(IoError::decode(
            path,
            format!(
                "truncated: {} bytes of vertex data, {} vertices of {stride} bytes need more",
                body.len(),
                h.vertices
            ),
        ));
    }
    // An ASCII vertex takes at least 2 bytes ("0\n").
    let cap = h.vertices.min(body.len() / 2 + 1);
    let mut cloud = PointCloud {
        points: Vec::with_capacity(cap),
        colors: rgb.map(|_| Vec::with_capacity(cap)),
        normals: nrm.map(|_| Vec::with_capacity(cap)),
    };
    let mut row = vec![0.0f64; h.props.len()];
    // ASCII vertex lines; anything after the last decodable UTF-8 byte (e.g. a binary
    // face block) is ignored, a short file is reported below as truncated.
    let text = match std::str::from_utf8(if h.ascii { body } else { &[] }) {
        Ok(t) => t,
        Err(e) => std::str::from_utf8(&body[..e.valid_up_to()]).unwrap_or(""),
    };
    let mut ascii_lines = text.lines().filter(|l| !l.trim().is_empty());
    for i in 0..h.vertices {
        if h.ascii {
            let line = ascii_lines.next().ok_or_else(|| {
                IoError::decode(path, format!("truncated: {i} of {} vertices", h.vertices))
            })?;
            let mut words = line.split_whitespace();
            for v in row.iter_mut() {
                let w = words.next().ok_or_else(|| {
                    IoError::decode(path, format!("vertex {i}: too few values in `{line}`"))
                })?;
                *v = w.parse().map_err(|_| {
                    IoError::decode(path, format!("vertex {i}: `{w}` is not a number"))
                })?;
            }
        } else {
            let rec = body.get(i * stride..(i + 1) * stride).ok_or_else(|| {
                IoError::decode(
                    path,
                    format!(
                        "truncated: {} bytes of vertex data, {} vertices of {stride} bytes need {}",
                        body.len(),
                        h.vertices,
                        h.vertices * stride
                    ),
                )
            })?;
            let mut off = 0;
            for (v, (_, t)) in row.iter_mut().zip(&h.props) {
                *v = t.decode_le(&rec[off..off + t.size()]);
                off += t.size();
            }
        }
        let p = xyz.map(|k| row[k] as f32);
        if p.iter().any(|v| !v.is_finite()) {
            return Err(IoError::content(
                path,
                format!("vertex {i} has a non-finite coordinate {p:?}"),
            ));
        }
        cloud.points.push(p);
        if let (Some(c), Some(idx)) = (cloud.colors.as_mut(), rgb) {
            c.push(idx.map(|k| row[k].clamp(0.0, 255.0) as u8));
        }
        if let (Some(nv), Some(idx)) = (cloud.normals.as_mut(), nrm) {
            nv.push(idx.map(|k| row[k] as f32));
        }
    }
    Ok(cloud)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud() -> PointCloud {
        PointCloud {
            points: vec![[0.1, -0.2, 0.7], [1e-3, 2.5, 1.25], [-3.0, 0.0, 0.5]],
            colors: Some(vec![[255, 0, 7], [1, 2, 3], [128, 64, 32]]),
            normals: Some(vec![[0.0, 0.0, -1.0], [0.6, 0.0, -0.8], [0.0, 1.0, 0.0]]),
        }
    }

    #[test]
    fn test_binary_round_trip_all_combinations() {
        let dir = tempfile::tempdir().unwrap();
        for (colors, normals) in [(true, true), (true, false), (false, true), (false, false)] {
            let mut c = cloud();
            if !colors {
                c.colors = None;
            }
            if !normals {
                c.normals = None;
            }
            let p = dir.path().join(format!("c{colors}{normals}.ply"));
            write_ply(&p, &c).unwrap();
            assert_eq!(read_ply(&p).unwrap(), c);
        }
    }

    #[test]
    fn test_binary_layout_matches_spec() {
        // Header text then packed records: 3 f32 + 3 u8 + 3 f32 = 27 bytes per vertex.
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.ply");
        write_ply(&p, &cloud()).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        let text = String::from_utf8_lossy(&bytes);
        let end = text.find("end_header\n").unwrap() + "end_header\n".len();
        assert_eq!(bytes.len() - end, 3 * 27);
        assert_eq!(&bytes[end..end + 4], &0.1f32.to_le_bytes());
        assert_eq!(&bytes[end + 12..end + 15], &[255, 0, 7]);
    }

    #[test]
    fn test_ascii_with_extra_properties_and_faces() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.ply");
        let text = "ply\nformat ascii 1.0\ncomment made by hand\nelement vertex 2\n\
            property double x\nproperty double y\nproperty double z\nproperty float intensity\n\
            property uchar red\nproperty uchar green\nproperty uchar blue\n\
            element face 1\nproperty list uchar int vertex_indices\nend_header\n\
            1 2 3 0.5 10 20 30\n-1.5 0 4 0.25 0 0 255\n3 0 1 1\n";
        std::fs::write(&p, text).unwrap();
        let c = read_ply(&p).unwrap();
        assert_eq!(c.points, vec![[1.0, 2.0, 3.0], [-1.5, 0.0, 4.0]]);
        assert_eq!(c.colors, Some(vec![[10, 20, 30], [0, 0, 255]]));
        assert_eq!(c.normals, None);
    }

    #[test]
    fn test_corrupt_header_and_truncated_body_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("broken.ply");
        std::fs::write(
            &p,
            "ply\nformat binary_big_endian 1.0\nelement vertex 1\nend_header\n",
        )
        .unwrap();
        let e = read_ply(&p).unwrap_err().to_string();
        assert!(
            e.contains("broken.ply") && e.contains("binary_big_endian"),
            "{e}"
        );
        std::fs::write(&p, "plx\nformat ascii 1.0\nend_header\n").unwrap();
        let e = read_ply(&p).unwrap_err().to_string();
        assert!(e.contains("broken.ply") && e.contains("magic"), "{e}");
        std::fs::write(&p, "ply\nformat ascii 1.0\nelement vertex 3\n").unwrap();
        let e = read_ply(&p).unwrap_err().to_string();
        assert!(e.contains("broken.ply") && e.contains("end_header"), "{e}");
        for format in ["binary_little_endian", "ascii"] {
            let huge = format!(
                "ply\nformat {format} 1.0\nelement vertex {}\nproperty float x\n\
                 property float y\nproperty float z\nend_header\n0 0 1\n",
                usize::MAX
            );
            std::fs::write(&p, huge).unwrap();
            let e = read_ply(&p).unwrap_err().to_string();
            assert!(e.contains("broken.ply") && e.contains("truncated"), "{e}");
        }
        write_ply(&p, &cloud()).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        std::fs::write(&p, &bytes[..bytes.len() - 5]).unwrap();
        let e = read_ply(&p).unwrap_err().to_string();
        assert!(e.contains("broken.ply") && e.contains("truncated"), "{e}");
    }

    #[test]
    fn test_non_finite_and_length_mismatch_rejected() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.ply");
        let mut c = cloud();
        c.points[1][2] = f32::NAN;
        let e = write_ply(&p, &c).unwrap_err().to_string();
        assert!(e.contains("point 1") && e.contains("non-finite"), "{e}");
        let mut c = cloud();
        c.normals.as_mut().unwrap().pop();
        let e = write_ply(&p, &c).unwrap_err().to_string();
        assert!(e.contains("3 points but 2 normals"), "{e}");
        assert!(!p.exists());
    }
}
