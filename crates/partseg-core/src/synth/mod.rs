//! Copy-paste training scenes (paper III, "Dataset description"): fully
//! visible objects pasted 20–100 times per scene on a bin background with
//! random rotation, position and flip, so that they pack and occlude, with
//! each instance's exact visible and amodal masks.
//!
//! Objects come from the built-in [`catalog`] (parametric top views of the
//! paper's six parts and two compact ones) or from the user's [`templates`]
//! (PNG cut-outs or labelme polygons on their own photos); backgrounds are
//! procedural bins or crops of the user's photos.
//!
//! Every scene draws from its own ChaCha stream (the dataset seed, stream =
//! scene index), so a dataset is byte-identical whatever the thread count and
//! any scene can be regenerated alone.

pub mod background;
pub mod catalog;
pub mod contact_sheet;
pub mod photometric;
pub mod render;
pub mod scene;
pub mod shape;
pub mod templates;

pub use scene::{ClassSource, Instance, ObjectClass, Scene, SceneSpec};

use crate::coco::{Annotation, Category, Dataset, ImageInfo, Segmentation};
use crate::mask::Mask;
use crate::rbox::{solidity, RBox};
use crate::rle::mask_to_json;
use anyhow::{bail, Result};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::path::Path;

/// Scene size, crowding, seed and labelling rule of a dataset.
#[derive(Clone, Debug)]
pub struct SynthConfig {
    pub width: u32,
    pub height: u32,
    /// Inclusive range of objects per scene (the paper: 20–100).
    pub per_scene: (u32, u32),
    pub seed: u64,
    /// Mix classes inside a scene (else one class per scene, round robin).
    pub mixed: bool,
    /// Instances whose visible fraction is below this are marked `iscrowd`
    /// (ignored by COCO evaluation) instead of being dropped: their amodal
    /// mask still tells decoupling where the hidden object lies.
    pub min_visible: f64,
}

impl Default for SynthConfig {
    fn default() -> Self {
        SynthConfig {
            width: 640,
            height: 480,
            per_scene: (20, 100),
            seed: 0,
            mixed: false,
            min_visible: 0.15,
        }
    }
}

/// How many scenes the contact sheet shows.
pub const SHEET_SCENES: usize = 4;

/// The catalog classes named in `names` (`all` for the whole catalog); an
/// unknown name is an error listing the known ones.
pub fn catalog_classes(names: &[String]) -> Result<Vec<ObjectClass>> {
    let mut out: Vec<ObjectClass> = Vec::new();
    for name in names {
        let entries: Vec<&'static catalog::CatalogEntry> = if name == "all" {
            catalog::CATALOG.iter().collect()
        } else {
            match catalog::lookup(name) {
                Some(e) => vec![e],
                None => bail!(
                    "unknown object '{name}' (the catalog has: {}, or all)",
                    catalog::CATALOG
                        .iter()
                        .map(|e| e.name)
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            }
        };
        for e in entries {
            if !out.iter().any(|c| c.name == e.name) {
                out.push(ObjectClass {
                    name: e.name.to_string(),
                    source: ClassSource::Catalog(e),
                });
            }
        }
    }
    Ok(out)
}

/// The template classes of a folder (see [`templates`]).
pub fn template_classes(dir: &Path) -> Result<Vec<ObjectClass>> {
    Ok(templates::load_folder(dir)?
        .into_iter()
        .map(|(name, ts)| ObjectClass {
            name,
            source: ClassSource::Templates(ts),
        })
        .collect())
}

/// The background photos of a folder, each at least `width × height`.
pub fn load_backgrounds(dir: &Path, width: u32, height: u32) -> Result<Vec<image::GrayImage>> {
    let paths = crate::fsio::image_files(dir)?;
    if paths.is_empty() {
        bail!("{}: backgrounds folder holds no images", dir.display());
    }
    paths
        .iter()
        .map(|p| {
            let img = crate::fsio::load_gray(p)?;
            if img.width() < width || img.height() < height {
                bail!(
                    "{}: background is {}x{}, smaller than the {width}x{height} scene",
                    p.display(),
                    img.width(),
                    img.height()
                );
            }
            Ok(img)
        })
        .collect()
}

/// Solidity (DESIGN.md: the worst-orientation fill of an axis-aligned box) of a catalog
/// object: of its nominal shape, and the lowest and highest over `samples`
/// jittered instances.
pub fn catalog_solidity(entry: &catalog::CatalogEntry, samples: u32) -> (f64, f64, f64) {
    let measure = |shape: &shape::Shape| -> f64 {
        let (w, h) = (400, 400);
        let pose = render::Pose {
            centre: (200.0, 200.0),
            angle: 0.3,
            flip: false,
            scale: 1.0,
        };
        let mat = render::Material {
            albedo: 0.5,
            gloss: 0.0,
            grain_seed: 0,
            tilt: (0.0, 0.0),
        };
        let light = render::Light {
            dir: [0.0, 0.0, 1.0],
        };
        solidity(&render::Sprite::of_shape(shape, &pose, &mat, &light, w, h).mask(w, h))
    };
    let nominal = measure(&entry.shape(&mut catalog::Jitter::nominal()));
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let (mut lo, mut hi) = (nominal, nominal);
    for _ in 0..samples {
        let s = measure(&entry.shape(&mut catalog::Jitter::random(&mut rng)));
        lo = lo.min(s);
        hi = hi.max(s);
    }
    (nominal, lo, hi)
}

/// A configured generator.
pub struct Generator {
    cfg: SynthConfig,
    classes: Vec<ObjectClass>,
    backgrounds: Vec<image::GrayImage>,
}

impl Generator {
    /// Checks the configuration (and that every background is big enough).
    pub fn new(
        cfg: SynthConfig,
        classes: Vec<ObjectClass>,
        backgrounds: Vec<image::GrayImage>,
    ) -> Result<Generator> {
        if classes.is_empty() {
            bail!("no objects to paste: name catalog objects or give a templates folder");
        }
        if cfg.width < 32 || cfg.height < 32 {
            bail!(
                "scene size {}x{} is too small (at least 32x32)",
                cfg.width,
                cfg.height
            );
        }
        let (lo, hi) = cfg.per_scene;
        if lo > hi || hi > u16::MAX as u32 {
            bail!(
                "objects per scene {lo}-{hi}: need low <= high <= {}",
                u16::MAX
            );
        }
        if !(0.0..=1.0).contains(&cfg.min_visible) {
            bail!("visibility threshold {} is not in [0, 1]", cfg.min_visible);
        }
        if let Some(b) = backgrounds
            .iter()
            .find(|b| b.width() < cfg.width || b.height() < cfg.height)
        {
            bail!(
                "a background is {}x{}, smaller than the {}x{} scene",
                b.width(),
                b.height(),
                cfg.width,
                cfg.height
            );
        }
        Ok(Generator {
            cfg,
            classes,
            backgrounds,
        })
    }

    pub fn config(&self) -> &SynthConfig {
        &self.cfg
    }
    pub fn classes(&self) -> &[ObjectClass] {
        &self.classes
    }

    /// Scene number `index` of the dataset (independent of every other scene).
    pub fn scene(&self, index: u64) -> Scene {
        let mut rng = ChaCha8Rng::seed_from_u64(self.cfg.seed);
        rng.set_stream(index);
        let spec = SceneSpec {
            width: self.cfg.width,
            height: self.cfg.height,
            per_scene: self.cfg.per_scene,
            classes: &self.classes,
            mixed: self.cfg.mixed,
            backgrounds: &self.backgrounds,
        };
        let class = (index % self.classes.len() as u64) as usize;
        scene::compose(&spec, class, &mut rng)
    }

    /// The COCO category id of class `k`: a catalog object's number in the
    /// catalog (t-screw 1 … bushing 8), so that every synth set of catalog
    /// objects shares ids whichever of them it holds (a model trained on
    /// six objects scores on a set of one); template classes come after the
    /// catalog (`CATALOG.len() + 1 + k`).
    pub fn category_id(&self, k: usize) -> u64 {
        let after = catalog::CATALOG.len() as u64 + 1 + k as u64;
        match &self.classes[k].source {
            ClassSource::Catalog(e) => catalog::CATALOG
                .iter()
                .position(|c| c.name == e.name)
                .map_or(after, |i| i as u64 + 1),
            ClassSource::Templates(_) => after,
        }
    }

    /// The COCO annotations of a scene, one per pasted object (ids 0:
    /// numbered by the caller). `bbox` and `area` are of the visible mask, as
    /// COCO wants; `rbox` is of the amodal mask. An object hidden entirely is
    /// kept too (iscrowd, empty segmentation, zero bbox): its amodal mask is
    /// still a true fact about the scene.
    pub fn annotations(&self, scene: &Scene, image_id: u64) -> Vec<Annotation> {
        scene
            .instances
            .iter()
            .map(|inst| {
                let frac = inst.visible_fraction();
                Annotation {
                    id: 0,
                    image_id,
                    category_id: self.category_id(inst.class),
                    segmentation: Segmentation::Rle(mask_to_json(&inst.visible)),
                    area: inst.visible.area() as f64,
                    bbox: coco_bbox(&inst.visible),
                    iscrowd: (frac < self.cfg.min_visible) as u8,
                    amodal_segmentation: Some(Segmentation::Rle(mask_to_json(&inst.amodal))),
                    rbox: RBox::min_area_of_mask(&inst.amodal).map(|b| b.to_array()),
                    visible_fraction: Some(frac),
                    parts: None,
                }
            })
            .collect()
    }

    /// Writes `scenes` scenes into `out` (`images/NNNNNN.png`,
    /// `annotations.json`, `contact_sheet.png`), in parallel, calling
    /// `progress` after each scene; returns the dataset written.
    pub fn write_dataset(
        &self,
        scenes: usize,
        out: &Path,
        progress: &(dyn Fn() + Sync),
    ) -> Result<Dataset> {
        if scenes == 0 {
            bail!("--scenes must be at least 1");
        }
        let images_dir = out.join("images");
        type Done = (ImageInfo, Vec<Annotation>, Option<Scene>);
        let done: Vec<Done> = (0..scenes)
            .into_par_iter()
            .map(|i| -> Result<Done> {
                let scene = self.scene(i as u64);
                let info = ImageInfo {
                    id: i as u64 + 1,
                    file_name: format!("{i:06}.png"),
                    width: self.cfg.width,
                    height: self.cfg.height,
                };
                crate::fsio::write_png(&images_dir.join(&info.file_name), &scene.image)?;
                let anns = self.annotations(&scene, info.id);
                progress();
                Ok((info, anns, (i < SHEET_SCENES).then_some(scene)))
            })
            .collect::<Result<_>>()?;
        let mut ds = Dataset {
            categories: self
                .classes
                .iter()
                .enumerate()
                .map(|(k, c)| Category {
                    id: self.category_id(k),
                    name: c.name.clone(),
                    supercategory: Some("part".to_string()),
                })
                .collect(),
            ..Dataset::default()
        };
        let mut sheet = Vec::new();
        for (info, anns, scene) in done {
            ds.images.push(info);
            ds.annotations.extend(anns);
            sheet.extend(scene);
        }
        for (k, a) in ds.annotations.iter_mut().enumerate() {
            a.id = k as u64 + 1;
        }
        let sheet_refs: Vec<&Scene> = sheet.iter().collect();
        crate::fsio::write_png(
            &out.join("contact_sheet.png"),
            &contact_sheet::contact_sheet(&sheet_refs, self.cfg.min_visible),
        )?;
        ds.save(&out.join(crate::coco::DatasetDir::ANNOTATIONS))?;
        Ok(ds)
    }
}

/// COCO `[x, y, w, h]` of a mask's pixels (zeros when empty).
fn coco_bbox(m: &Mask) -> [f64; 4] {
    m.bbox()
        .map(|b| [b.x0 as f64, b.y0 as f64, b.w as f64, b.h as f64])
        .unwrap_or([0.0; 4])
}
