//! The built-in catalog: the paper's six low-solidity objects (T-screw,
//! wrench, tri-sleeve, L-connector, valve hand wheel, handle) and two
//! high-solidity ones (nut, bushing) for the single-part case, each a
//! parametric top view.
//!
//! Sizes are pixels at the 640×480 reference resolution (the scene scales them
//! with the image), chosen from real parts as a bin camera ~1 m above the bin
//! sees them (about 0.6 px/mm): an M10×160 T-bolt is ~120 px long, a 17/19 mm
//! double open-end wrench ~185 px. Every dimension is jittered per instance
//! (a few percent, as between batches and makers), and discrete features too
//! (a wheel's spoke count, a fitting's arm angles).

use super::shape::{Prim, Profile, Shape};
use rand::Rng;
use std::f32::consts::{PI, TAU};

/// Draws jittered dimensions; with no RNG every value is its nominal one (the
/// catalog's reference shapes, on which `--list` measures solidity).
pub struct Jitter<'a> {
    rng: Option<&'a mut dyn rand::RngCore>,
}

impl<'a> Jitter<'a> {
    pub fn nominal() -> Jitter<'static> {
        Jitter { rng: None }
    }
    pub fn random(rng: &'a mut dyn rand::RngCore) -> Jitter<'a> {
        Jitter { rng: Some(rng) }
    }
    /// `nominal` varied by up to `± rel` (relative).
    fn f(&mut self, nominal: f32, rel: f32) -> f32 {
        match self.rng.as_mut() {
            Some(r) => nominal * (1.0 + r.gen_range(-rel..=rel)),
            None => nominal,
        }
    }
    /// An angle varied by up to `± deg` degrees (result in radians).
    fn angle(&mut self, nominal_deg: f32, deg: f32) -> f32 {
        let d = match self.rng.as_mut() {
            Some(r) => r.gen_range(-deg..=deg),
            None => 0.0,
        };
        (nominal_deg + d).to_radians()
    }
    /// One of `choices`, the first when nominal.
    fn pick<T: Copy>(&mut self, choices: &[T]) -> T {
        match self.rng.as_mut() {
            Some(r) => choices[r.gen_range(0..choices.len())],
            None => choices[0],
        }
    }
}

/// How a catalog object's metal looks (linear reflectance, before photometry).
#[derive(Clone, Copy, Debug)]
pub struct Finish {
    /// Diffuse grey level range of the metal.
    pub albedo: (f32, f32),
    /// Strength of the specular highlight.
    pub gloss: f32,
}

/// One object of the catalog.
pub struct CatalogEntry {
    pub name: &'static str,
    pub description: &'static str,
    pub finish: Finish,
    build: fn(&mut Jitter) -> Shape,
}

impl CatalogEntry {
    /// A shape of this object; jittered when `j` holds an RNG.
    pub fn shape(&self, j: &mut Jitter) -> Shape {
        (self.build)(j)
    }
}

const STEEL: Finish = Finish {
    albedo: (0.45, 0.65),
    gloss: 0.9,
};
const ZINC: Finish = Finish {
    albedo: (0.55, 0.75),
    gloss: 0.6,
};
const CHROME: Finish = Finish {
    albedo: (0.42, 0.6),
    gloss: 0.9,
};
const CAST_IRON: Finish = Finish {
    albedo: (0.4, 0.6),
    gloss: 0.7,
};

/// The paper's six objects (its Table II), the first six of [`CATALOG`].
pub const PAPER_OBJECTS: [&str; 6] = [
    "t-screw",
    "wrench",
    "tri-sleeve",
    "l-connector",
    "valve",
    "handle",
];

/// The catalog, in `--list` order.
pub const CATALOG: &[CatalogEntry] = &[
    CatalogEntry {
        name: "t-screw",
        description: "T-head bolt: long threaded shank, hammer head across its end",
        finish: ZINC,
        build: t_screw,
    },
    CatalogEntry {
        name: "wrench",
        description: "double open-end wrench: flat bar, jaws angled 15° at both ends",
        finish: CHROME,
        build: wrench,
    },
    CatalogEntry {
        name: "tri-sleeve",
        description: "three-way pipe sleeve (Y fitting) with socket collars",
        finish: STEEL,
        build: tri_sleeve,
    },
    CatalogEntry {
        name: "l-connector",
        description: "90° pipe elbow with unequal arms and socket collars",
        finish: STEEL,
        build: l_connector,
    },
    CatalogEntry {
        name: "valve",
        description: "valve hand wheel: rim, 3-5 spokes, hub with a square stem hole",
        finish: CAST_IRON,
        build: valve,
    },
    CatalogEntry {
        name: "handle",
        description: "bow (U) pull handle lying on its side, with mounting feet",
        finish: CHROME,
        build: handle,
    },
    CatalogEntry {
        name: "nut",
        description: "M30 hex nut lying flat",
        finish: ZINC,
        build: nut,
    },
    CatalogEntry {
        name: "bushing",
        description: "short thick-walled bushing standing on its end",
        finish: STEEL,
        build: bushing,
    },
];

/// The catalog entry called `name`.
pub fn lookup(name: &str) -> Option<&'static CatalogEntry> {
    CATALOG.iter().find(|e| e.name == name)
}

fn polar(r: f32, a: f32) -> (f32, f32) {
    (r * a.cos(), r * a.sin())
}

fn t_screw(j: &mut Jitter) -> Shape {
    let len = j.f(112.0, 0.12);
    let r = j.f(6.0, 0.08);
    let head_half = (j.f(6.5, 0.1), j.f(22.0, 0.1));
    let neck = len * j.f(0.3, 0.2);
    let mut s = Shape::default();
    s.add(
        Prim::Rect {
            c: (0.0, 0.0),
            half: head_half,
            angle: 0.0,
            round: 2.5,
        },
        Profile::Round { r: head_half.0 },
    );
    // Smooth neck under the head, then the thread to a chamfered tip.
    let x0 = head_half.0;
    s.add(
        Prim::Rect {
            c: (x0 + neck / 2.0, 0.0),
            half: (neck / 2.0, r * 0.92),
            angle: 0.0,
            round: 0.0,
        },
        Profile::Round { r: r * 0.92 },
    );
    s.add_threaded(
        Prim::Rect {
            c: (x0 + neck + (len - neck) / 2.0, 0.0),
            half: ((len - neck) / 2.0, r),
            angle: 0.0,
            round: 1.5,
        },
        r,
        j.f(2.6, 0.1),
    );
    s
}

fn wrench(j: &mut Jitter) -> Shape {
    let span = j.f(145.0, 0.08);
    let bar = j.f(6.0, 0.1);
    let mut s = Shape::default();
    let flat = Profile::Flat { bevel: 3.0 };
    // A tapering bar: wider towards the larger head.
    s.add(
        Prim::Rect {
            c: (0.0, 0.0),
            half: (span / 2.0, bar),
            angle: 0.0,
            round: 2.0,
        },
        flat,
    );
    for (end, head_r, jaw) in [(-1.0f32, 16.0, 6.0), (1.0, 18.0, 7.0)] {
        let head_r = j.f(head_r, 0.06);
        let jaw = j.f(jaw, 0.06);
        let c = (end * span / 2.0, 0.0);
        // The jaw opens outwards, turned 15° off the bar's axis.
        let dir = if end < 0.0 { PI } else { 0.0 } + j.angle(15.0, 2.0);
        s.add(Prim::Disc { c, r: head_r }, flat);
        let neck_c = (c.0 - end * head_r * 0.9, 0.0);
        s.add(
            Prim::Rect {
                c: neck_c,
                half: (head_r * 0.5, bar * 1.5),
                angle: 0.0,
                round: 3.0,
            },
            flat,
        );
        let off = polar(head_r, dir);
        s.hole(Prim::Rect {
            c: (c.0 + off.0, c.1 + off.1),
            half: (head_r, jaw),
            angle: dir,
            round: 0.0,
        })
        .hole(Prim::Disc { c, r: jaw });
    }
    s
}

/// A pipe arm from the hub along `dir` of length `len` and radius `r`,
/// ending in a socket collar.
fn pipe_arm(s: &mut Shape, dir: f32, len: f32, r: f32, collar: (f32, f32)) {
    let mid = polar(len / 2.0, dir);
    s.add(
        Prim::Rect {
            c: mid,
            half: (len / 2.0, r),
            angle: dir,
            round: 0.0,
        },
        Profile::Round { r },
    );
    let cc = polar(len - collar.0, dir);
    s.add(
        Prim::Rect {
            c: cc,
            half: collar,
            angle: dir,
            round: 1.5,
        },
        Profile::Round { r: collar.1 },
    );
}

fn tri_sleeve(j: &mut Jitter) -> Shape {
    let r = j.f(9.0, 0.08);
    let collar = (j.f(6.0, 0.1), r + j.f(2.5, 0.2));
    let mut s = Shape::default();
    s.add(
        Prim::Disc {
            c: (0.0, 0.0),
            r: r * 1.25,
        },
        Profile::Round { r: r * 1.25 },
    );
    for (k, spread) in [(0.0, 0.0), (120.0, 8.0), (240.0, 8.0)] {
        let dir = j.angle(k, spread);
        pipe_arm(&mut s, dir, j.f(46.0, 0.1), r, collar);
    }
    s
}

fn l_connector(j: &mut Jitter) -> Shape {
    let r = j.f(8.0, 0.08);
    let collar = (j.f(6.0, 0.1), r + j.f(2.5, 0.2));
    let mut s = Shape::default();
    // The rounded outer corner of the bend.
    s.add(Prim::Disc { c: (0.0, 0.0), r }, Profile::Round { r });
    pipe_arm(&mut s, 0.0, j.f(78.0, 0.1), r, collar);
    pipe_arm(&mut s, j.angle(90.0, 2.0), j.f(60.0, 0.1), r, collar);
    s
}

fn valve(j: &mut Jitter) -> Shape {
    let r_out = j.f(36.0, 0.08);
    let rim = j.f(6.0, 0.1);
    let hub = j.f(9.0, 0.1);
    let spokes = j.pick(&[4usize, 3, 5]);
    let spoke_r = j.f(3.0, 0.1);
    let mut s = Shape::default();
    s.add(
        Prim::Ring {
            c: (0.0, 0.0),
            r_in: r_out - rim,
            r_out,
        },
        Profile::Round { r: rim / 2.0 },
    );
    s.add(
        Prim::Disc {
            c: (0.0, 0.0),
            r: hub,
        },
        Profile::Flat { bevel: 2.5 },
    );
    let phase = j.angle(0.0, 180.0);
    for k in 0..spokes {
        let a = phase + k as f32 * TAU / spokes as f32;
        s.add(
            Prim::Capsule {
                a: polar(hub * 0.8, a),
                b: polar(r_out - rim * 0.5, a),
                r: spoke_r,
            },
            Profile::Round { r: spoke_r },
        );
    }
    let stem = j.f(3.5, 0.1);
    s.hole(Prim::Rect {
        c: (0.0, 0.0),
        half: (stem, stem),
        angle: phase,
        round: 0.5,
    });
    s
}

fn handle(j: &mut Jitter) -> Shape {
    let span = j.f(112.0, 0.1);
    let height = j.f(30.0, 0.12);
    let r = j.f(5.5, 0.08);
    let sag = j.f(5.0, 0.5);
    let mut s = Shape::default();
    let round = Profile::Round { r };
    // The grip: a shallow bow through four segments.
    let grip = |t: f32| {
        let x = -span / 2.0 + t * span;
        (x, -sag * (1.0 - (2.0 * t - 1.0).powi(2)))
    };
    for k in 0..4 {
        let (a, b) = (grip(k as f32 / 4.0), grip((k + 1) as f32 / 4.0));
        s.add(Prim::Capsule { a, b, r }, round);
    }
    for x in [-span / 2.0, span / 2.0] {
        s.add(
            Prim::Capsule {
                a: (x, 0.0),
                b: (x, height),
                r,
            },
            round,
        );
        // The mounting foot: a wider boss at the leg's end, where the screw goes.
        s.add(
            Prim::Rect {
                c: (x, height),
                half: (r * 1.35, r * 0.9),
                angle: 0.0,
                round: r * 0.5,
            },
            Profile::Round { r: r * 1.35 },
        );
    }
    s
}

fn nut(j: &mut Jitter) -> Shape {
    let r = j.f(23.0, 0.06);
    let mut s = Shape::default();
    s.add(
        Prim::Hexagon {
            c: (0.0, 0.0),
            r,
            angle: 0.0,
        },
        Profile::Flat { bevel: 3.5 },
    )
    .hole(Prim::Disc {
        c: (0.0, 0.0),
        r: r * j.f(0.45, 0.05),
    });
    s
}

fn bushing(j: &mut Jitter) -> Shape {
    let r_out = j.f(26.0, 0.1);
    let mut s = Shape::default();
    s.add(
        Prim::Ring {
            c: (0.0, 0.0),
            r_in: r_out * j.f(0.42, 0.08),
            r_out,
        },
        Profile::Flat { bevel: 3.0 },
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_objects_lead_the_catalog() {
        let names: Vec<&str> = CATALOG.iter().take(6).map(|e| e.name).collect();
        assert_eq!(names, PAPER_OBJECTS);
    }
}
