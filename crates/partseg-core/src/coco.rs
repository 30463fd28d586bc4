//! COCO instances datasets and results, with partseg's extra fields.
//!
//! A dataset is a folder with `images/` and `annotations.json`. Beyond plain
//! COCO, partseg writes and reads, when present, per annotation:
//! `amodal_segmentation` (RLE of the unoccluded mask), `rbox` (rotated box of
//! the amodal mask, `[cx, cy, w, h, angle°]`), `visible_fraction`, and the
//! decoupled `parts`. Unknown fields of other tools are ignored on load.
//!
//! Loading validates everything later stages rely on, so that a bad file is
//! one clear error naming it instead of a panic deep in training or
//! evaluation: JSON syntax, duplicate ids, unknown image/category ids, RLE
//! counts and sizes, polygons outside the image, missing image files.

use crate::fsio::{read_json, write_json};
use crate::mask::Mask;
use crate::rle::Rle;
use anyhow::{anyhow, Result};
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

/// A whole COCO instances file.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Dataset {
    #[serde(default)]
    pub images: Vec<ImageInfo>,
    #[serde(default)]
    pub annotations: Vec<Annotation>,
    #[serde(default)]
    pub categories: Vec<Category>,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ImageInfo {
    pub id: u64,
    pub file_name: String,
    pub width: u32,
    pub height: u32,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Category {
    pub id: u64,
    pub name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub supercategory: Option<String>,
}

/// A segmentation as COCO stores it: polygons, or RLE (compressed string or
/// uncompressed counts).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum Segmentation {
    Polygons(Vec<Vec<f64>>),
    Rle(RleJson),
}

/// COCO RLE as it appears in JSON: `size` is `[height, width]`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RleJson {
    pub size: [u32; 2],
    pub counts: RleCounts,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum RleCounts {
    /// pycocotools' compressed string form.
    Compressed(String),
    /// Plain run lengths, column-major, starting with a background run.
    Uncompressed(Vec<u64>),
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Annotation {
    pub id: u64,
    pub image_id: u64,
    pub category_id: u64,
    pub segmentation: Segmentation,
    #[serde(default)]
    pub area: f64,
    #[serde(default)]
    pub bbox: [f64; 4],
    #[serde(default)]
    pub iscrowd: u8,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub amodal_segmentation: Option<Segmentation>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rbox: Option<[f64; 5]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub visible_fraction: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parts: Option<Vec<Part>>,
}

/// One decoupled part of an instance (paper III-C). Centres are in pixels,
/// image coordinates (pixel centres at +0.5).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Part {
    /// Visible pixels of the part (part ∩ visible mask); may be empty.
    pub segmentation: RleJson,
    /// φ: centroid of the complete (amodal) part.
    pub centre: [f64; 2],
    /// φ̂: centroid of the visible pixels (equal to φ when fully visible;
    /// equal to φ when nothing is visible, so u = 0 there).
    pub visible_centre: [f64; 2],
    /// u = φ − φ̂.
    pub u: [f64; 2],
    /// v_ij = φ_j − φ_i for every other part j of the instance, in part order.
    pub v: Vec<[f64; 2]>,
    /// Rotated box of the complete part `[cx, cy, w, h, angle°]`.
    pub rbox: [f64; 5],
    /// Visible area in pixels.
    pub area: f64,
    /// Whether the part has enough visible area to be a mask/detection target.
    pub has_mask: bool,
}

/// One entry of a COCO results file.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ResultEntry {
    /// May be absent when `file_name` names the image (it is then 0).
    #[serde(default)]
    pub image_id: u64,
    pub category_id: u64,
    pub segmentation: RleJson,
    pub score: f64,
    /// The image's file name, so results can be matched to any ground truth.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file_name: Option<String>,
}

/// How far (pixels) a polygon vertex may lie outside the image before the
/// polygon counts as wrong: labelling tools put border vertices on the
/// image edge or just beyond it, and rasterisation clips those anyway.
pub const POLYGON_SLACK: f64 = 1.0;

impl Segmentation {
    /// The pixels this segmentation covers in a `height × width` image:
    /// RLE decoded, polygons rasterised and united exactly as pycocotools
    /// (`frPyObjects` + `merge`) does. Bad data is an error, never a panic.
    pub fn to_mask(&self, height: u32, width: u32) -> Result<Mask> {
        Ok(self.to_rle(height, width)?.to_mask())
    }

    /// As [`Segmentation::to_mask`], but as runs.
    pub fn to_rle(&self, height: u32, width: u32) -> Result<Rle> {
        match self {
            Segmentation::Polygons(p) => {
                self.check(height, width).map_err(|e| anyhow!(e))?;
                Ok(Rle::from_polygons(p, height, width))
            }
            Segmentation::Rle(j) => {
                check_rle_size(j, height, width).map_err(|e| anyhow!(e))?;
                Ok(Rle::from_json(j)?)
            }
        }
    }

    /// Why this segmentation cannot belong to a `height × width` image, if so.
    ///
    /// Polygons need at least 3 points (pycocotools reads a 4-number polygon
    /// as a box) and vertices within [`POLYGON_SLACK`] of the image.
    pub fn check(&self, height: u32, width: u32) -> Result<(), String> {
        match self {
            Segmentation::Polygons(polys) => {
                if polys.is_empty() {
                    return Err("segmentation is an empty polygon list".into());
                }
                polys.iter().enumerate().try_for_each(|(i, p)| {
                    check_polygon(p, height, width).map_err(|e| format!("polygon {i}: {e}"))
                })
            }
            Segmentation::Rle(j) => check_rle(j, height, width),
        }
    }
}

fn check_polygon(p: &[f64], height: u32, width: u32) -> Result<(), String> {
    if p.len() % 2 == 1 || p.len() < 6 {
        return Err(format!(
            "has {} coordinates; a polygon needs an even number, at least 6 (3 points)",
            p.len()
        ));
    }
    let (w, h) = (width as f64, height as f64);
    for v in p.chunks(2) {
        let (x, y) = (v[0], v[1]);
        let inside =
            |c: f64, hi: f64| c.is_finite() && c >= -POLYGON_SLACK && c <= hi + POLYGON_SLACK;
        if !inside(x, w) || !inside(y, h) {
            return Err(format!(
                "vertex ({x}, {y}) lies outside the {width}x{height} image by more than {POLYGON_SLACK} px"
            ));
        }
    }
    Ok(())
}

fn check_rle_size(j: &RleJson, height: u32, width: u32) -> Result<(), String> {
    if j.size != [height, width] {
        return Err(format!(
            "RLE size [{}, {}] does not match the image's [height, width] = [{height}, {width}]",
            j.size[0], j.size[1]
        ));
    }
    Ok(())
}

fn check_rle(j: &RleJson, height: u32, width: u32) -> Result<(), String> {
    check_rle_size(j, height, width)?;
    Rle::from_json(j).map(|_| ()).map_err(|e| e.to_string())
}

impl Annotation {
    /// Everything that must hold for this annotation inside image `img`.
    fn check(&self, img: &ImageInfo) -> Result<(), String> {
        let (h, w) = (img.height, img.width);
        self.segmentation
            .check(h, w)
            .map_err(|e| format!("segmentation: {e}"))?;
        if let Some(a) = &self.amodal_segmentation {
            a.check(h, w)
                .map_err(|e| format!("amodal_segmentation: {e}"))?;
        }
        for (i, part) in self.parts.iter().flatten().enumerate() {
            check_rle(&part.segmentation, h, w).map_err(|e| format!("part {i}: {e}"))?;
        }
        if self.iscrowd > 1 {
            return Err(format!("iscrowd is {}, not 0 or 1", self.iscrowd));
        }
        Ok(())
    }
}

/// The first id that occurs twice, if any.
fn duplicate<T: std::hash::Hash + Eq + Copy>(ids: impl Iterator<Item = T>) -> Option<T> {
    let mut seen = HashSet::new();
    ids.into_iter().find(|&id| !seen.insert(id))
}

impl Dataset {
    /// Reads and validates a COCO instances file (see [`Dataset::validate`]);
    /// every error is one line naming the file.
    pub fn load(path: &Path) -> Result<Dataset> {
        let d: Dataset = read_json(path)?;
        d.validate()
            .map_err(|e| anyhow!("{}: {e}", path.display()))?;
        Ok(d)
    }

    /// Writes the file atomically (a reader never sees half of it).
    pub fn save(&self, path: &Path) -> Result<()> {
        write_json(path, self)
    }

    /// Consistency of the whole file: at least one image, unique ids, known
    /// image and category ids, and every segmentation valid for its image.
    pub fn validate(&self) -> Result<(), String> {
        if self.images.is_empty() {
            return Err("dataset is empty (no images)".into());
        }
        if let Some(id) = duplicate(self.images.iter().map(|i| i.id)) {
            return Err(format!("duplicate image id {id}"));
        }
        if let Some(id) = duplicate(self.categories.iter().map(|c| c.id)) {
            return Err(format!("duplicate category id {id}"));
        }
        if let Some(id) = duplicate(self.annotations.iter().map(|a| a.id)) {
            return Err(format!("duplicate annotation id {id}"));
        }
        if let Some(img) = self.images.iter().find(|i| i.width == 0 || i.height == 0) {
            return Err(format!(
                "image {} ({}) has size {}x{}",
                img.id, img.file_name, img.width, img.height
            ));
        }
        let images: HashMap<u64, &ImageInfo> = self.images.iter().map(|i| (i.id, i)).collect();
        let cats: HashSet<u64> = self.categories.iter().map(|c| c.id).collect();
        for a in &self.annotations {
            let img = images
                .get(&a.image_id)
                .ok_or_else(|| format!("annotation {}: unknown image id {}", a.id, a.image_id))?;
            if !cats.contains(&a.category_id) {
                return Err(format!(
                    "annotation {}: unknown category id {}",
                    a.id, a.category_id
                ));
            }
            a.check(img)
                .map_err(|e| format!("annotation {} (image {}): {e}", a.id, img.file_name))?;
        }
        Ok(())
    }

    /// The image with this id.
    pub fn image(&self, id: u64) -> Option<&ImageInfo> {
        self.images.iter().find(|i| i.id == id)
    }
}

/// A dataset folder: `annotations.json` plus the images it names.
#[derive(Clone, Debug)]
pub struct DatasetDir {
    pub root: PathBuf,
    pub coco: Dataset,
}

impl DatasetDir {
    /// The annotations file's name inside a dataset folder.
    pub const ANNOTATIONS: &'static str = "annotations.json";

    /// Loads and validates a dataset folder (or, given a `.json` file, that
    /// file with its folder as the root). Beyond [`Dataset::validate`], every
    /// image file must exist.
    pub fn load(dir: impl AsRef<Path>) -> Result<DatasetDir> {
        let dir = dir.as_ref();
        let (root, file) = if dir.is_file() {
            let root = dir
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .unwrap_or(Path::new("."));
            (root.to_path_buf(), dir.to_path_buf())
        } else {
            (dir.to_path_buf(), dir.join(Self::ANNOTATIONS))
        };
        let coco = Dataset::load(&file)?;
        let d = DatasetDir { root, coco };
        if let Some(img) = d.coco.images.iter().find(|i| !d.image_path(i).is_file()) {
            anyhow::bail!(
                "{}: image {} file {} does not exist",
                file.display(),
                img.id,
                d.image_path(img).display()
            );
        }
        Ok(d)
    }

    pub fn annotations_path(&self) -> PathBuf {
        self.root.join(Self::ANNOTATIONS)
    }

    /// Where an image's file lies: `root/images/<file_name>` (partseg's own
    /// layout), or `root/<file_name>` when only that exists (COCO files of
    /// other tools often store `images/x.png` or a path of their own).
    pub fn image_path(&self, img: &ImageInfo) -> PathBuf {
        let inside = self.root.join("images").join(&img.file_name);
        let direct = self.root.join(&img.file_name);
        if !inside.is_file() && direct.is_file() {
            direct
        } else {
            inside
        }
    }

    /// Writes `annotations.json` atomically (images are written by their producer).
    pub fn save(&self) -> Result<()> {
        self.coco.save(&self.annotations_path())
    }
}

/// Writes a COCO results file atomically.
pub fn save_results(path: &Path, results: &[ResultEntry]) -> Result<()> {
    write_json(path, &results)
}

/// Reads a COCO results file; each entry's RLE and score must be valid.
pub fn load_results(path: &Path) -> Result<Vec<ResultEntry>> {
    let results: Vec<ResultEntry> = read_json(path)?;
    for (i, r) in results.iter().enumerate() {
        let [h, w] = r.segmentation.size;
        let check = if r.score.is_finite() {
            check_rle(&r.segmentation, h, w)
        } else {
            Err(format!("score is {}", r.score))
        };
        check.map_err(|e| anyhow!("{}: result {i}: {e}", path.display()))?;
    }
    Ok(results)
}

/// Finds the ground-truth image of result entries: by `file_name` when the
/// entry has one, else by `image_id`.
pub struct ResultResolver<'a> {
    by_id: HashMap<u64, &'a ImageInfo>,
    by_name: HashMap<&'a str, &'a ImageInfo>,
    cats: HashSet<u64>,
}

impl<'a> ResultResolver<'a> {
    pub fn new(gt: &'a Dataset) -> Self {
        ResultResolver {
            by_id: gt.images.iter().map(|i| (i.id, i)).collect(),
            by_name: gt
                .images
                .iter()
                .map(|i| (i.file_name.as_str(), i))
                .collect(),
            cats: gt.categories.iter().map(|c| c.id).collect(),
        }
    }

    /// The entry's image, or what is wrong with the entry.
    pub fn image(&self, r: &ResultEntry) -> std::result::Result<&'a ImageInfo, String> {
        let img = match &r.file_name {
            Some(f) => self
                .by_name
                .get(f.as_str())
                .ok_or(format!("unknown image file_name '{f}'"))?,
            None => self
                .by_id
                .get(&r.image_id)
                .ok_or(format!("unknown image id {}", r.image_id))?,
        };
        Ok(img)
    }

    /// Whether the ground truth has the entry's category. COCOeval
    /// evaluates the ground truth's categories only and ignores results of
    /// others (a model of six objects scored on a set of one), and so does
    /// [`crate::eval::evaluate`].
    pub fn has_category(&self, r: &ResultEntry) -> bool {
        self.cats.contains(&r.category_id)
    }
}

/// Checks results against their ground truth: known images
/// ([`ResultResolver`]) and masks the size of their image. `path` names the
/// results file in errors.
pub fn check_results(path: &Path, results: &[ResultEntry], gt: &Dataset) -> Result<()> {
    let resolver = ResultResolver::new(gt);
    for (i, r) in results.iter().enumerate() {
        let problem = match resolver.image(r) {
            Err(e) => Some(e),
            Ok(img) => check_rle(&r.segmentation, img.height, img.width).err(),
        };
        if let Some(p) = problem {
            anyhow::bail!("{}: result {i}: {p}", path.display());
        }
    }
    Ok(())
}
