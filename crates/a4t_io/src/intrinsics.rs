//! Camera intrinsics files: ClearGrasp's `camera_intrinsics.yaml`, Open3D's
//! `PinholeCameraIntrinsic` JSON, and a4t's own JSON (serde of [`Intrinsics`]).
//!
//! - ClearGrasp (`data/sample_dataset/real-val/d435/camera_intrinsics.yaml` in
//!   Shreeyak/cleargrasp): `key: value` lines with `#` comments; keys `xres`, `yres`,
//!   `fx`, `fy`, `cx`, `cy` (other keys such as `camera_name` are ignored).
//! - Open3D (`PinholeCameraIntrinsic::ConvertToJsonValue`): `width`, `height` and
//!   `intrinsic_matrix`, the 3x3 matrix as 9 numbers in COLUMN-major order (Eigen's
//!   storage), so fx = m\[0\], fy = m\[4\], cx = m\[6\], cy = m\[7\].
//! - a4t: `{"width", "height", "fx", "fy", "cx", "cy"}`.
//!
//! Every loader validates the result ([`Intrinsics::validate`]) and names the file.

use crate::{
    IoError,
    atomic::{read_json, write_json},
};
use a4t_core::Intrinsics;
use std::path::Path;

/// Loads intrinsics from any of the three formats: `.yaml`/`.yml` → ClearGrasp; JSON
/// (by extension or because the text starts with `{`) → Open3D when it has an
/// `intrinsic_matrix`, else a4t's own.
pub fn load_intrinsics(path: &Path) -> Result<Intrinsics, IoError> {
    let text = std::fs::read_to_string(path).map_err(|e| IoError::io(path, e))?;
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let is_json =
        ext == "json" || (ext != "yaml" && ext != "yml" && text.trim_start().starts_with('{'));
    let k = if is_json {
        let value: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| IoError::decode(path, e))?;
        if value.get("intrinsic_matrix").is_some() {
            open3d_from_value(&value).map_err(|r| IoError::content(path, r))?
        } else {
            serde_json::from_value(value)
                .map_err(|e| IoError::content(path, format!("not a4t intrinsics JSON ({e})")))?
        }
    } else {
        parse_cleargrasp_yaml(&text).map_err(|r| IoError::content(path, r))?
    };
    k.validate().map_err(|e| IoError::content(path, e))?;
    Ok(k)
}

/// Reads ClearGrasp's `camera_intrinsics.yaml`.
pub fn read_cleargrasp_yaml(path: &Path) -> Result<Intrinsics, IoError> {
    let text = std::fs::read_to_string(path).map_err(|e| IoError::io(path, e))?;
    let k = parse_cleargrasp_yaml(&text).map_err(|r| IoError::content(path, r))?;
    k.validate().map_err(|e| IoError::content(path, e))?;
    Ok(k)
}

/// Reads Open3D's `PinholeCameraIntrinsic` JSON.
pub fn read_open3d_json(path: &Path) -> Result<Intrinsics, IoError> {
    let value: serde_json::Value = read_json(path)?;
    let k = open3d_from_value(&value).map_err(|r| IoError::content(path, r))?;
    k.validate().map_err(|e| IoError::content(path, e))?;
    Ok(k)
}

/// Writes Open3D's `PinholeCameraIntrinsic` JSON (column-major matrix), atomically.
pub fn write_open3d_json(path: &Path, k: &Intrinsics) -> Result<(), IoError> {
    k.validate().map_err(|e| IoError::content(path, e))?;
    let value = serde_json::json!({
        "width": k.width,
        "height": k.height,
        "intrinsic_matrix": [k.fx, 0.0, 0.0, 0.0, k.fy, 0.0, k.cx, k.cy, 1.0],
    });
    write_json(path, &value)
}

/// Writes a4t's own intrinsics JSON, atomically; refuses invalid intrinsics.
pub fn save_intrinsics(path: &Path, k: &Intrinsics) -> Result<(), IoError> {
    k.validate().map_err(|e| IoError::content(path, e))?;
    write_json(path, k)
}

/// Parses the `key: value` lines of ClearGrasp's YAML (no nesting, `#` comments).
fn parse_cleargrasp_yaml(text: &str) -> Result<Intrinsics, String> {
    let mut vals: [Option<f64>; 6] = [None; 6];
    const KEYS: [&str; 6] = ["xres", "yres", "fx", "fy", "cx", "cy"];
    for (lineno, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let Some((key, value)) = line.split_once(':') else {
            return Err(format!(
                "line {}: expected `key: value`, found `{raw}`",
                lineno + 1
            ));
        };
        let key = key.trim();
        let Some(slot) = KEYS.iter().position(|k| *k == key) else {
            continue;
        };
        let value = value.trim().trim_matches(|c| c == '\'' || c == '"');
        let v: f64 = value
            .parse()
            .map_err(|_| format!("line {}: {key} = `{value}` is not a number", lineno + 1))?;
        if vals[slot].replace(v).is_some() {
            return Err(format!("line {}: {key} is given twice", lineno + 1));
        }
    }
    let get = |i: usize| vals[i].ok_or_else(|| format!("missing key `{}`", KEYS[i]));
    let (w, h) = (get(0)?, get(1)?);
    Ok(Intrinsics {
        width: pixel_count(w, "xres")?,
        height: pixel_count(h, "yres")?,
        fx: get(2)?,
        fy: get(3)?,
        cx: get(4)?,
        cy: get(5)?,
    })
}

/// A whole, positive pixel count from a number.
fn pixel_count(v: f64, name: &str) -> Result<usize, String> {
    if v.is_finite() && v >= 1.0 && v.fract() == 0.0 && v < 1e9 {
        Ok(v as usize)
    } else {
        Err(format!(
            "{name} = {v} is not a positive whole number of pixels"
        ))
    }
}

fn open3d_from_value(value: &serde_json::Value) -> Result<Intrinsics, String> {
    let num = |key: &str| {
        value
            .get(key)
            .and_then(serde_json::Value::as_f64)
            .ok_or_else(|| format!("missing or non-numeric `{key}`"))
    };
    let m: Vec<f64> = value
        .get("intrinsic_matrix")
        .and_then(serde_json::Value::as_array)
        .ok_or("`intrinsic_matrix` is not a list")?
        .iter()
        .map(|v| v.as_f64().ok_or("`intrinsic_matrix` holds a non-number"))
        .collect::<Result<_, _>>()?;
    if m.len() != 9 {
        return Err(format!(
            "`intrinsic_matrix` has {} numbers, expected 9",
            m.len()
        ));
    }
    // Column-major: m[1], m[2], m[3], m[5] are the off-diagonal zeros, m[8] is 1. A
    // row-major matrix would put cx, cy at m[2], m[5]: say so instead of misreading it.
    if m[2] != 0.0 || m[5] != 0.0 || m[8] != 1.0 {
        return Err(format!(
            "`intrinsic_matrix` {m:?} is not a column-major pinhole matrix \
             (expected [fx,0,0, 0,fy,0, cx,cy,1])"
        ));
    }
    Ok(Intrinsics {
        width: pixel_count(num("width")?, "width")?,
        height: pixel_count(num("height")?, "height")?,
        fx: m[0],
        fy: m[4],
        cx: m[6],
        cy: m[7],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_open3d_primesense_default() {
        // Open3D's PrimeSenseDefault written by Open3D itself (column-major):
        // fx = fy = 525, cx = 319.5, cy = 239.5 at 640x480.
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("camera_primesense.json");
        std::fs::write(
            &p,
            r#"{"width": 640, "height": 480,
               "intrinsic_matrix": [525.0, 0.0, 0.0, 0.0, 525.0, 0.0, 319.5, 239.5, 1.0]}"#,
        )
        .unwrap();
        let k = load_intrinsics(&p).unwrap();
        assert_eq!(
            (k.width, k.height, k.fx, k.fy, k.cx, k.cy),
            (640, 480, 525.0, 525.0, 319.5, 239.5)
        );
        let q = dir.path().join("o3d.json");
        write_open3d_json(&q, &k).unwrap();
        assert_eq!(read_open3d_json(&q).unwrap(), k);
    }

    #[test]
    fn test_row_major_matrix_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("rowmajor.json");
        std::fs::write(
            &p,
            r#"{"width": 640, "height": 480,
               "intrinsic_matrix": [525.0, 0.0, 319.5, 0.0, 525.0, 239.5, 0.0, 0.0, 1.0]}"#,
        )
        .unwrap();
        let e = load_intrinsics(&p).unwrap_err().to_string();
        assert!(
            e.contains("rowmajor.json") && e.contains("column-major"),
            "{e}"
        );
    }

    #[test]
    fn test_own_json_round_trip_and_validation() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("k.json");
        let k = Intrinsics::d415_like(a4t_core::ImageSize::new(640, 360));
        save_intrinsics(&p, &k).unwrap();
        assert_eq!(load_intrinsics(&p).unwrap(), k);
        std::fs::write(&p, r#"{"width":4,"height":4,"fx":-1,"fy":1,"cx":0,"cy":0}"#).unwrap();
        let e = load_intrinsics(&p).unwrap_err().to_string();
        assert!(e.contains("k.json") && e.contains("fx"), "{e}");
    }

    #[test]
    fn test_yaml_errors_name_key() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("camera_intrinsics.yaml");
        std::fs::write(&p, "xres: 640\nyres: 480\nfx: 500\nfy: 500\ncx: 320 # c\n").unwrap();
        let e = load_intrinsics(&p).unwrap_err().to_string();
        assert!(
            e.contains("camera_intrinsics.yaml") && e.contains("missing key `cy`"),
            "{e}"
        );
        std::fs::write(
            &p,
            "xres: 640\nyres: 480\nfx: abc\nfy: 500\ncx: 320\ncy: 2\n",
        )
        .unwrap();
        let e = load_intrinsics(&p).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("fx"), "{e}");
    }
}
