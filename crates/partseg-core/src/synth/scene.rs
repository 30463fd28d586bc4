//! One copy-paste scene: a background, then objects pasted one after another
//! at random poses (each casting its soft shadow on what lies below), a label
//! map that records which object is on top at every pixel, and the camera's
//! photometric variation on top of it all.
//!
//! Masks are exact by construction: an object's amodal mask is its sprite's
//! "coverage > 0.5" pixels, the label map takes the id of every later object
//! over those same pixels, and an object's visible mask is where the label map
//! still holds its id. So visible ⊆ amodal, visible masks are disjoint, and
//! every pixel is in exactly one visible mask or in the background.

use super::background::{self, Background};
use super::catalog::{CatalogEntry, Jitter};
use super::photometric::Photometric;
use super::render::{apply_shadow, paste, Light, Material, Pose, Sprite};
use super::templates::Template;
use crate::mask::Mask;
use rand::Rng;
use std::f32::consts::TAU;

/// Where a class's instances come from.
pub enum ClassSource {
    Catalog(&'static CatalogEntry),
    /// The user's cut-outs of this class (at least one).
    Templates(Vec<Template>),
}

/// A class of objects to paste.
pub struct ObjectClass {
    pub name: String,
    pub source: ClassSource,
}

/// What a scene is made of.
pub struct SceneSpec<'a> {
    pub width: u32,
    pub height: u32,
    /// Inclusive range of objects per scene.
    pub per_scene: (u32, u32),
    pub classes: &'a [ObjectClass],
    /// Draw every object's class at random; otherwise scene `i` holds only
    /// class `i mod classes` (the paper's one-object-per-dataset scenes).
    pub mixed: bool,
    /// User background photos (procedural bins when empty).
    pub backgrounds: &'a [image::GrayImage],
}

/// One pasted object with its exact masks.
#[derive(Clone, Debug)]
pub struct Instance {
    /// Index into the spec's classes.
    pub class: usize,
    /// The whole object as pasted (pixels of coverage > 0.5).
    pub amodal: Mask,
    /// The part of it no later object hides.
    pub visible: Mask,
}

impl Instance {
    /// Visible area over amodal area (objects lie inside the frame, so the
    /// amodal mask is the whole object).
    pub fn visible_fraction(&self) -> f64 {
        let a = self.amodal.area();
        if a == 0 {
            0.0
        } else {
            self.visible.area() as f64 / a as f64
        }
    }
}

/// A finished scene: the 8-bit camera image and its instances in paste order
/// (bottom first).
pub struct Scene {
    pub image: image::GrayImage,
    pub instances: Vec<Instance>,
}

/// The scene's lamp: up to 35° off the camera axis, from any side.
fn random_light(rng: &mut impl Rng) -> Light {
    let tilt = rng.gen_range(0.0f32..35.0).to_radians();
    let az = rng.gen_range(0.0..TAU);
    Light {
        dir: [tilt.sin() * az.cos(), tilt.sin() * az.sin(), tilt.cos()],
    }
}

/// A centre for an object of half extents `ext` so that it lies on the floor
/// (or, if too big for it, at least inside the image).
fn place(
    ext: (f32, f32),
    bg: &Background,
    width: u32,
    height: u32,
    rng: &mut impl Rng,
) -> (f32, f32) {
    let axis = |lo: u32, hi: u32, full: u32, e: f32, rng: &mut dyn rand::RngCore| {
        let (a, b) = (lo as f32 + e, hi as f32 - e);
        let (a, b) = if a < b { (a, b) } else { (e, full as f32 - e) };
        if a < b {
            rng.gen_range(a..b)
        } else {
            full as f32 / 2.0
        }
    };
    let f = bg.floor;
    (
        axis(f.x0, f.x1(), width, ext.0, rng),
        axis(f.y0, f.y1(), height, ext.1, rng),
    )
}

/// Half extents in the image of a local box of half size `half` at `pose`'s
/// angle and scale.
fn extents(half: (f32, f32), angle: f32, scale: f32) -> (f32, f32) {
    let (s, c) = angle.sin_cos();
    (
        (c.abs() * half.0 + s.abs() * half.1) * scale + 1.0,
        (s.abs() * half.0 + c.abs() * half.1) * scale + 1.0,
    )
}

/// Renders one object of class `class` at a random pose.
fn random_object<R: Rng>(
    spec: &SceneSpec,
    class: usize,
    bg: &Background,
    light: &Light,
    rng: &mut R,
) -> Sprite {
    let (w, h) = (spec.width, spec.height);
    let angle = rng.gen_range(0.0..TAU);
    let flip = rng.gen_bool(0.5);
    // The object of half-extents `half` at `scale`, placed where it fits.
    let pose = |half, scale, rng: &mut R| Pose {
        centre: place(extents(half, angle, scale), bg, w, h, rng),
        angle,
        flip,
        scale,
    };
    match &spec.classes[class].source {
        ClassSource::Catalog(entry) => {
            let shape = entry.shape(&mut Jitter::random(rng));
            let (lo, hi) = shape.bounds();
            // Catalog sizes are for 640×480; a bigger image sees the same bin.
            let scale = (w as f32 / 640.0).min(h as f32 / 480.0);
            let half = ((hi.0 - lo.0) / 2.0, (hi.1 - lo.1) / 2.0);
            let pose = pose(half, scale, rng);
            let mat = Material {
                albedo: rng.gen_range(entry.finish.albedo.0..entry.finish.albedo.1),
                gloss: entry.finish.gloss * rng.gen_range(0.7..1.2),
                grain_seed: rng.gen(),
                tilt: {
                    let (a, m) = (rng.gen_range(0.0..TAU), rng.gen_range(0.0..0.45f32));
                    (m * a.cos(), m * a.sin())
                },
            };
            Sprite::of_shape(&shape, &pose, &mat, light, w, h)
        }
        ClassSource::Templates(ts) => {
            let t = &ts[rng.gen_range(0..ts.len())];
            let scale = rng.gen_range(0.92..1.08);
            let half = (t.width as f32 / 2.0, t.height as f32 / 2.0);
            let pose = pose(half, scale, rng);
            t.sprite(&pose, rng.gen_range(0.85..1.15), w, h)
        }
    }
}

/// Generates the scene with RNG `rng` (one RNG per scene keeps a dataset the
/// same whatever the thread count). `scene_class` is the class of a
/// non-mixed scene.
pub fn compose(spec: &SceneSpec, scene_class: usize, rng: &mut impl Rng) -> Scene {
    let (w, h) = (spec.width, spec.height);
    let mut bg = if spec.backgrounds.is_empty() {
        background::procedural(w, h, rng)
    } else {
        background::crop(spec.backgrounds, w, h, rng)
    };
    let light = random_light(rng);
    let scale = (w as f32 / 640.0).min(h as f32 / 480.0);
    let lift = rng.gen_range(2.5..6.0) * scale;
    let offset = (
        (-light.dir[0] / light.dir[2] * lift).round() as i32,
        (-light.dir[1] / light.dir[2] * lift).round() as i32,
    );
    let blur = (rng.gen_range(2.0..4.0f32) * scale).round().max(1.0) as u32;
    let strength = rng.gen_range(0.35..0.65);

    let n = rng.gen_range(spec.per_scene.0..=spec.per_scene.1) as usize;
    let mut labels = vec![0u16; (w * h) as usize];
    let mut amodal = Vec::with_capacity(n);
    let mut classes = Vec::with_capacity(n);
    for k in 0..n {
        let class = if spec.mixed {
            rng.gen_range(0..spec.classes.len())
        } else {
            scene_class
        };
        let sprite = random_object(spec, class, &bg, &light, rng);
        let (swin, shadow) = sprite.shadow(offset, blur, w, h);
        apply_shadow(&mut bg.canvas, w, swin, &shadow, strength);
        paste(&mut bg.canvas, &mut labels, w, &sprite, k as u16 + 1);
        amodal.push(sprite.mask(w, h));
        classes.push(class);
    }
    let instances = amodal
        .into_iter()
        .zip(classes)
        .enumerate()
        .map(|(k, (amodal, class))| {
            let id = k as u16 + 1;
            let visible = Mask::from_fn(w, h, amodal.window(), |x, y| {
                labels[(y * w + x) as usize] == id
            });
            Instance {
                class,
                amodal,
                visible,
            }
        })
        .collect();
    let image = Photometric::random(rng).apply(&bg.canvas, w, h, rng);
    Scene { image, instances }
}
