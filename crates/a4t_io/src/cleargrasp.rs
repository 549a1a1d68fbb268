//! The ClearGrasp dataset (Sajjan et al., "ClearGrasp: 3D Shape Estimation of Transparent
//! Objects for Manipulation", ICRA 2020; files as in Shreeyak/cleargrasp's
//! `data/sample_dataset`), both layouts:
//!
//! ```text
//! real (one folder per camera):          synthetic (one folder per object set):
//!   <id>-transparent-rgb-img.jpg           rgb-imgs/<id>-rgb.jpg
//!   <id>-transparent-depth-img.exr (raw)   depth-imgs-rectified/<id>-depth-rectified.exr
//!   <id>-opaque-depth-img.exr (truth)      camera-normals/<id>-cameraNormals.exr
//!   <id>-normals.exr                       outlines/<id>-outlineSegmentation.png
//!   <id>-mask.png                          segmentation-masks/<id>-segmentation-mask.png
//!   camera_intrinsics.yaml                 json-files/<id>-masks.json (camera FOV)
//! ```
//!
//! Everything is converted once, here, to a4t's conventions: depth in metres with 0 for
//! "missing" (the files use NaN/inf in some frames and 0 in others, both mean missing);
//! normals from ClearGrasp's frame (x right, y up, z towards the camera) to OpenCV's, with
//! `(0,0,0)` where the file says invalid (`(-1,-1,-1)`); every image of a sample must have
//! the same size.
//!
//! Synthetic intrinsics: the synthetic folders have no intrinsics file. The render camera
//! is described per frame in `json-files/<id>-masks.json` (`camera.field_of_view.x_axis_rads`,
//! `y_axis_rads`, `image.width_px`, `height_px`); as in the ClearGrasp loader of TransCG
//! (Fang et al., RA-L 2022, `dataset/cleargrasp_dataset.py`) fx = (W/2)/tan(fov_x/2) and
//! fy = (H/2)/tan(fov_y/2). The principal point is the image centre, which with a4t's
//! pixel centres at integer coordinates is ((W−1)/2, (H−1)/2) (TransCG uses W/2, H/2: half
//! a pixel off). Without that file the sample's intrinsics are `None` unless given with
//! [`ClearGraspDataset::with_intrinsics`].

use crate::{IoError, exr, intrinsics, png};
use a4t_core::{DepthMap, ImageSize, Intrinsics, LabelMap, NormalMap, RgbImage, normals};
use std::path::{Path, PathBuf};

/// Which of ClearGrasp's two folder layouts a dataset uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// Real captures: flat folder, raw and ground-truth depth, `camera_intrinsics.yaml`.
    Real,
    /// Rendered frames: one sub-folder per modality, no raw sensor depth.
    Synthetic,
}

/// One ClearGrasp frame in a4t's conventions (see the module docs).
#[derive(Debug, Clone)]
pub struct ClearGraspSample {
    /// The frame id, e.g. `"000000080"`.
    pub id: String,
    /// Colour of the transparent scene.
    pub rgb: RgbImage,
    /// Raw sensor depth (real layout only), metres, 0 = missing.
    pub raw_depth: Option<DepthMap>,
    /// Ground-truth depth (the opaque twin, or the render), metres, 0 = missing.
    pub gt_depth: DepthMap,
    /// Unit normals, OpenCV camera frame, facing the camera; `(0,0,0)` = invalid.
    pub normals: NormalMap,
    /// Transparent-object mask: > 0 on transparent objects (values as in the file).
    pub mask: LabelMap,
    /// Boundary labels (synthetic only): 0 background, 1 occlusion boundary, 2 contact edge.
    pub outlines: Option<LabelMap>,
    /// The camera at this sample's resolution, when known.
    pub intrinsics: Option<Intrinsics>,
}

/// A ClearGrasp folder: its layout, its frame ids, and where its files are.
#[derive(Debug, Clone)]
pub struct ClearGraspDataset {
    root: PathBuf,
    layout: Layout,
    ids: Vec<String>,
    /// Real: from `camera_intrinsics.yaml`; either layout: set by `with_intrinsics`.
    intrinsics: Option<Intrinsics>,
    /// Whether `intrinsics` was given by the caller (then it wins over per-frame JSON).
    intrinsics_given: bool,
}

const REAL_RGB: &str = "-transparent-rgb-img.jpg";
const SYN_RGB_DIR: &str = "rgb-imgs";
const SYN_RGB: &str = "-rgb.jpg";
/// Sub-folders whose presence marks the synthetic layout.
const SYN_DIRS: [&str; 2] = [SYN_RGB_DIR, "depth-imgs-rectified"];
/// ClearGrasp's real-layout intrinsics file.
pub const REAL_INTRINSICS_FILE: &str = "camera_intrinsics.yaml";

/// Sorted ids of the files in `dir` whose names end with `suffix`.
fn ids_with_suffix(dir: &Path, suffix: &str) -> Result<Vec<String>, IoError> {
    let mut ids = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| IoError::io(dir, e))? {
        let entry = entry.map_err(|e| IoError::io(dir, e))?;
        let name = entry.file_name();
        if let Some(id) = name.to_str().and_then(|n| n.strip_suffix(suffix))
            && !id.is_empty()
        {
            ids.push(id.to_string());
        }
    }
    ids.sort();
    Ok(ids)
}

impl ClearGraspDataset {
    /// Opens `dir`, detecting the layout: the synthetic one has `rgb-imgs/` and
    /// `depth-imgs-rectified/`, the real one has `*-transparent-rgb-img.jpg` files. Reads
    /// `camera_intrinsics.yaml` if the real folder has one.
    pub fn open(dir: &Path) -> Result<Self, IoError> {
        if !dir.is_dir() {
            return Err(IoError::content(dir, "not a folder"));
        }
        let (layout, ids) = if SYN_DIRS.iter().all(|d| dir.join(d).is_dir()) {
            (
                Layout::Synthetic,
                ids_with_suffix(&dir.join(SYN_RGB_DIR), SYN_RGB)?,
            )
        } else {
            (Layout::Real, ids_with_suffix(dir, REAL_RGB)?)
        };
        if ids.is_empty() {
            return Err(IoError::content(
                dir,
                format!(
                    "not a ClearGrasp folder: no `*{REAL_RGB}` (real layout) and no \
                     `{SYN_RGB_DIR}/*{SYN_RGB}` (synthetic layout)"
                ),
            ));
        }
        let yaml = dir.join(REAL_INTRINSICS_FILE);
        let intrinsics = if layout == Layout::Real && yaml.is_file() {
            Some(intrinsics::read_cleargrasp_yaml(&yaml)?)
        } else {
            None
        };
        Ok(Self {
            root: dir.to_path_buf(),
            layout,
            ids,
            intrinsics,
            intrinsics_given: false,
        })
    }

    /// Uses `k` for every sample (scaled to the sample's size if it differs), instead of
    /// the folder's own intrinsics. Needed for synthetic folders without `json-files/`.
    pub fn with_intrinsics(mut self, k: Intrinsics) -> Self {
        self.intrinsics = Some(k);
        self.intrinsics_given = true;
        self
    }

    /// The folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The detected layout.
    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// Frame ids, sorted.
    pub fn ids(&self) -> &[String] {
        &self.ids
    }

    /// The path of each file of frame `id`, in this layout.
    fn paths(&self, id: &str) -> SamplePaths {
        let r = &self.root;
        match self.layout {
            Layout::Real => SamplePaths {
                rgb: r.join(format!("{id}{REAL_RGB}")),
                raw_depth: Some(r.join(format!("{id}-transparent-depth-img.exr"))),
                gt_depth: r.join(format!("{id}-opaque-depth-img.exr")),
                normals: r.join(format!("{id}-normals.exr")),
                mask: r.join(format!("{id}-mask.png")),
                outlines: None,
                camera_json: None,
            },
            Layout::Synthetic => SamplePaths {
                rgb: r.join(SYN_RGB_DIR).join(format!("{id}{SYN_RGB}")),
                raw_depth: None,
                gt_depth: r
                    .join("depth-imgs-rectified")
                    .join(format!("{id}-depth-rectified.exr")),
                normals: r
                    .join("camera-normals")
                    .join(format!("{id}-cameraNormals.exr")),
                mask: r
                    .join("segmentation-masks")
                    .join(format!("{id}-segmentation-mask.png")),
                outlines: Some(
                    r.join("outlines")
                        .join(format!("{id}-outlineSegmentation.png")),
                ),
                camera_json: Some(r.join("json-files").join(format!("{id}-masks.json"))),
            },
        }
    }

    /// Loads frame `id`, converted to a4t's conventions (see the module docs). Fails,
    /// naming the file, if a file is missing or corrupt, if an image's size differs from
    /// the RGB image's, or if outline ids are outside {0, 1, 2}.
    pub fn load(&self, id: &str) -> Result<ClearGraspSample, IoError> {
        let p = self.paths(id);
        let rgb = png::read_rgb(&p.rgb)?;
        let size = rgb.size();
        let same_size = |file: &Path, actual: ImageSize| {
            if actual == size {
                Ok(())
            } else {
                Err(IoError::content(
                    file,
                    format!(
                        "size mismatch: image is {actual}, but the sample's RGB image {} is {size}",
                        p.rgb.display()
                    ),
                ))
            }
        };
        let raw_depth = match &p.raw_depth {
            Some(f) => {
                let d = exr::read_depth(f)?;
                same_size(f, d.size())?;
                Some(d.sanitized())
            }
            None => None,
        };
        let gt = exr::read_depth(&p.gt_depth)?;
        same_size(&p.gt_depth, gt.size())?;
        let gt_depth = gt.sanitized();
        let n = exr::read_rgb_f32(&p.normals)?;
        same_size(&p.normals, n.size())?;
        let normals = normals::map_from_cleargrasp(&n);
        let mask = png::read_labels(&p.mask)?;
        same_size(&p.mask, mask.size())?;
        let outlines = match &p.outlines {
            Some(f) => {
                let o = png::read_labels(f)?;
                same_size(f, o.size())?;
                if let Some(v) = o.as_slice().iter().find(|v| **v > 2) {
                    return Err(IoError::content(
                        f,
                        format!(
                            "outline id {v} is not 0 (background), 1 (occlusion) or 2 (contact)"
                        ),
                    ));
                }
                Some(o)
            }
            None => None,
        };
        let intrinsics = self.intrinsics_for(&p, size)?;
        Ok(ClearGraspSample {
            id: id.to_string(),
            rgb,
            raw_depth,
            gt_depth,
            normals,
            mask,
            outlines,
            intrinsics,
        })
    }

    /// The camera of a sample of `size`.
    fn intrinsics_for(
        &self,
        p: &SamplePaths,
        size: ImageSize,
    ) -> Result<Option<Intrinsics>, IoError> {
        if let Some(k) = self.intrinsics {
            if self.intrinsics_given {
                return Ok(Some(k.scaled_to(size)));
            }
            // The real folder's own file must describe these images.
            if k.size() != size {
                return Err(IoError::content(
                    self.root.join(REAL_INTRINSICS_FILE),
                    format!("intrinsics are for {}, but the images are {size}", k.size()),
                ));
            }
            return Ok(Some(k));
        }
        match &p.camera_json {
            Some(f) if f.is_file() => Ok(Some(synthetic_intrinsics(f)?.scaled_to(size))),
            _ => Ok(None),
        }
    }
}

/// Where the files of one frame are.
struct SamplePaths {
    rgb: PathBuf,
    raw_depth: Option<PathBuf>,
    gt_depth: PathBuf,
    normals: PathBuf,
    mask: PathBuf,
    outlines: Option<PathBuf>,
    camera_json: Option<PathBuf>,
}

/// The render camera of a synthetic frame from its `json-files/<id>-masks.json`, at the
/// resolution the JSON states (see the module docs for the formula and its source).
pub fn synthetic_intrinsics(path: &Path) -> Result<Intrinsics, IoError> {
    let v: serde_json::Value = crate::atomic::read_json(path)?;
    let num = |ptr: &str| {
        v.pointer(ptr)
            .and_then(serde_json::Value::as_f64)
            .ok_or_else(|| IoError::content(path, format!("missing or non-numeric {ptr}")))
    };
    let fov_x = num("/camera/field_of_view/x_axis_rads")?;
    let fov_y = num("/camera/field_of_view/y_axis_rads")?;
    let (w, h) = (num("/image/width_px")?, num("/image/height_px")?);
    for (name, fov) in [("x_axis_rads", fov_x), ("y_axis_rads", fov_y)] {
        if !(fov > 0.0 && fov < std::f64::consts::PI) {
            return Err(IoError::content(
                path,
                format!("field of view {name} = {fov} is not in (0, π)"),
            ));
        }
    }
    if !(w >= 1.0 && h >= 1.0 && w.fract() == 0.0 && h.fract() == 0.0 && w < 1e9 && h < 1e9) {
        return Err(IoError::content(
            path,
            format!("image size {w}x{h} is not a positive whole number of pixels"),
        ));
    }
    let k = Intrinsics {
        width: w as usize,
        height: h as usize,
        fx: 0.5 * w / (0.5 * fov_x).tan(),
        fy: 0.5 * h / (0.5 * fov_y).tan(),
        cx: 0.5 * (w - 1.0),
        cy: 0.5 * (h - 1.0),
    };
    k.validate().map_err(|e| IoError::content(path, e))?;
    Ok(k)
}
