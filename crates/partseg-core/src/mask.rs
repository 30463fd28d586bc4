//! The one binary-mask type of partseg.
//!
//! A [`Mask`] is a set of pixels of an image of known size, stored as a byte
//! per pixel inside a *window* (a rectangle of the image) so that the many
//! small instance and part masks of a crowded scene cost memory and time in
//! proportion to their own size, not the image's. Pixel `(x, y)` covers the
//! square `[x, x+1) × [y, y+1)`; its centre is `(x + 0.5, y + 0.5)`.

use imageproc::distance_transform::euclidean_squared_distance_transform;
use imageproc::region_labelling::{connected_components, Connectivity};

/// An axis-aligned pixel rectangle `[x0, x0+w) × [y0, y0+h)`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Rect {
    pub x0: u32,
    pub y0: u32,
    pub w: u32,
    pub h: u32,
}

impl Rect {
    pub fn new(x0: u32, y0: u32, w: u32, h: u32) -> Self {
        Rect { x0, y0, w, h }
    }
    pub fn x1(&self) -> u32 {
        self.x0 + self.w
    }
    pub fn y1(&self) -> u32 {
        self.y0 + self.h
    }
    pub fn is_empty(&self) -> bool {
        self.w == 0 || self.h == 0
    }
    pub fn area(&self) -> u64 {
        self.w as u64 * self.h as u64
    }
    /// The common part of two rectangles (empty when they do not meet).
    pub fn intersect(&self, o: &Rect) -> Rect {
        let x0 = self.x0.max(o.x0);
        let y0 = self.y0.max(o.y0);
        let x1 = self.x1().min(o.x1());
        let y1 = self.y1().min(o.y1());
        if x1 <= x0 || y1 <= y0 {
            Rect::default()
        } else {
            Rect::new(x0, y0, x1 - x0, y1 - y0)
        }
    }
    /// The smallest rectangle holding both (an empty one is ignored).
    pub fn union(&self, o: &Rect) -> Rect {
        if self.is_empty() {
            return *o;
        }
        if o.is_empty() {
            return *self;
        }
        let x0 = self.x0.min(o.x0);
        let y0 = self.y0.min(o.y0);
        Rect::new(
            x0,
            y0,
            self.x1().max(o.x1()) - x0,
            self.y1().max(o.y1()) - y0,
        )
    }
    /// Grown by `r` pixels on every side, clipped to a `width × height` image.
    pub fn grow(&self, r: u32, width: u32, height: u32) -> Rect {
        let x0 = self.x0.saturating_sub(r);
        let y0 = self.y0.saturating_sub(r);
        let x1 = (self.x1() + r).min(width);
        let y1 = (self.y1() + r).min(height);
        Rect::new(x0, y0, x1.saturating_sub(x0), y1.saturating_sub(y0))
    }
}

/// A set of pixels of a `width × height` image.
#[derive(Clone, Debug)]
pub struct Mask {
    width: u32,
    height: u32,
    win: Rect,
    /// `win.w * win.h` bytes, row-major inside the window, each 0 or 1.
    bits: Vec<u8>,
}

impl PartialEq for Mask {
    /// Two masks are equal when they hold the same pixels of the same image size,
    /// whatever their windows.
    fn eq(&self, o: &Mask) -> bool {
        self.width == o.width
            && self.height == o.height
            && self.area() == o.area()
            && self.intersection_area(o) == self.area()
    }
}
impl Eq for Mask {}

impl Mask {
    /// No pixel set.
    pub fn empty(width: u32, height: u32) -> Mask {
        Mask {
            width,
            height,
            win: Rect::default(),
            bits: Vec::new(),
        }
    }

    /// A mask from a window and its row-major 0/1 bytes (non-zero = set).
    /// Panics if the window leaves the image or the byte count is wrong: callers
    /// that hold user data go through the checked decoders (RLE, PNG).
    pub fn from_window(width: u32, height: u32, win: Rect, bits: Vec<u8>) -> Mask {
        assert!(
            win.x1() <= width && win.y1() <= height,
            "window outside image"
        );
        assert_eq!(bits.len() as u64, win.area(), "window byte count");
        let bits = bits.into_iter().map(|b| (b != 0) as u8).collect();
        Mask {
            width,
            height,
            win,
            bits,
        }
    }

    /// A mask from a whole-image row-major buffer (non-zero = set).
    pub fn from_full(width: u32, height: u32, pixels: &[u8]) -> Mask {
        Mask::from_window(
            width,
            height,
            Rect::new(0, 0, width, height),
            pixels.to_vec(),
        )
        .tight()
    }

    /// The pixels of `win` (clipped to the image) for which `f(x, y)` holds.
    pub fn from_fn(width: u32, height: u32, win: Rect, f: impl Fn(u32, u32) -> bool) -> Mask {
        let win = win.intersect(&Rect::new(0, 0, width, height));
        let mut bits = Vec::with_capacity(win.area() as usize);
        for y in win.y0..win.y1() {
            for x in win.x0..win.x1() {
                bits.push(f(x, y) as u8);
            }
        }
        Mask {
            width,
            height,
            win,
            bits,
        }
        .tight()
    }

    /// The pixels of a grayscale image that are non-zero.
    pub fn from_gray(img: &image::GrayImage) -> Mask {
        Mask::from_full(img.width(), img.height(), img.as_raw())
    }

    pub fn width(&self) -> u32 {
        self.width
    }
    pub fn height(&self) -> u32 {
        self.height
    }
    /// The storage window: every set pixel lies in it (it need not be tight).
    pub fn window(&self) -> Rect {
        self.win
    }
    /// Row-major bytes of the window.
    pub fn window_bits(&self) -> &[u8] {
        &self.bits
    }

    /// Whether pixel `(x, y)` is set; pixels outside the image are not.
    #[inline]
    pub fn get(&self, x: i64, y: i64) -> bool {
        let w = &self.win;
        if x < w.x0 as i64 || y < w.y0 as i64 || x >= w.x1() as i64 || y >= w.y1() as i64 {
            return false;
        }
        self.bits[((y as u32 - w.y0) * w.w + (x as u32 - w.x0)) as usize] != 0
    }

    /// Number of set pixels.
    pub fn area(&self) -> u64 {
        self.bits.iter().map(|&b| b as u64).sum()
    }
    pub fn is_empty(&self) -> bool {
        self.bits.iter().all(|&b| b == 0)
    }

    /// The tight bounding rectangle of the set pixels (`None` when empty).
    pub fn bbox(&self) -> Option<Rect> {
        let w = &self.win;
        let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
        for (i, row) in self.bits.chunks(w.w.max(1) as usize).enumerate() {
            if let Some(a) = row.iter().position(|&b| b != 0) {
                let b = row.iter().rposition(|&b| b != 0).unwrap_or(a);
                let y = w.y0 + i as u32;
                y0 = y0.min(y);
                y1 = y1.max(y + 1);
                x0 = x0.min(w.x0 + a as u32);
                x1 = x1.max(w.x0 + b as u32 + 1);
            }
        }
        (x0 != u32::MAX).then(|| Rect::new(x0, y0, x1 - x0, y1 - y0))
    }

    /// The same pixels stored in their tight bounding window.
    pub fn tight(self) -> Mask {
        match self.bbox() {
            None => Mask::empty(self.width, self.height),
            Some(b) if b == self.win => self,
            Some(b) => self.crop(b),
        }
    }

    /// The same pixels stored in window `win` (pixels outside it are dropped).
    pub fn crop(&self, win: Rect) -> Mask {
        let win = win.intersect(&Rect::new(0, 0, self.width, self.height));
        let mut bits = vec![0u8; win.area() as usize];
        let common = win.intersect(&self.win);
        for y in common.y0..common.y1() {
            let src = ((y - self.win.y0) * self.win.w + common.x0 - self.win.x0) as usize;
            let dst = ((y - win.y0) * win.w + common.x0 - win.x0) as usize;
            let n = common.w as usize;
            bits[dst..dst + n].copy_from_slice(&self.bits[src..src + n]);
        }
        Mask {
            width: self.width,
            height: self.height,
            win,
            bits,
        }
    }

    /// Iterates the set pixels in row-major order.
    pub fn pixels(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        let w = self.win;
        self.bits
            .iter()
            .enumerate()
            .filter(|(_, &b)| b != 0)
            .map(move |(i, _)| (w.x0 + i as u32 % w.w, w.y0 + i as u32 / w.w))
    }

    /// The mean of the set pixels' centres (`None` when empty).
    pub fn centroid(&self) -> Option<(f64, f64)> {
        let (mut sx, mut sy, mut n) = (0f64, 0f64, 0u64);
        for (x, y) in self.pixels() {
            sx += x as f64 + 0.5;
            sy += y as f64 + 0.5;
            n += 1;
        }
        (n > 0).then(|| (sx / n as f64, sy / n as f64))
    }

    /// The set pixel farthest from every unset one (outside the image counts
    /// as unset) and that distance in pixels: the centre of the largest disc
    /// in the mask, where a suction cup or a gripper finds the most material
    /// (a ring's centroid lies in its hole). Of equally deep pixels, the
    /// nearest to the centroid. `None` when empty.
    pub fn deepest_point(&self) -> Option<((u32, u32), f64)> {
        let c = self.centroid()?;
        let w = self.win;
        // Unset everywhere but the set pixels, with a margin of one: the
        // window's own border is an edge of the mask.
        let unset = image::GrayImage::from_fn(w.w + 2, w.h + 2, |x, y| {
            let set = (1..=w.w).contains(&x)
                && (1..=w.h).contains(&y)
                && self.bits[((y - 1) * w.w + x - 1) as usize] != 0;
            image::Luma([if set { 0 } else { 255 }])
        });
        let d2 = euclidean_squared_distance_transform(&unset);
        let off_centre =
            |x: u32, y: u32| (x as f64 + 0.5 - c.0).powi(2) + (y as f64 + 0.5 - c.1).powi(2);
        let (x, y, depth) = self
            .pixels()
            .map(|(x, y)| (x, y, d2.get_pixel(x - w.x0 + 1, y - w.y0 + 1).0[0]))
            .max_by(|a, b| {
                a.2.total_cmp(&b.2)
                    .then(off_centre(b.0, b.1).total_cmp(&off_centre(a.0, a.1)))
            })?;
        Some(((x, y), depth.sqrt()))
    }

    /// Number of pixels set in both masks.
    pub fn intersection_area(&self, o: &Mask) -> u64 {
        let c = self.win.intersect(&o.win);
        let mut n = 0u64;
        for y in c.y0..c.y1() {
            let a = ((y - self.win.y0) * self.win.w + c.x0 - self.win.x0) as usize;
            let b = ((y - o.win.y0) * o.win.w + c.x0 - o.win.x0) as usize;
            let len = c.w as usize;
            n += self.bits[a..a + len]
                .iter()
                .zip(&o.bits[b..b + len])
                .map(|(&p, &q)| (p & q) as u64)
                .sum::<u64>();
        }
        n
    }

    /// Intersection over union (0 when both are empty).
    pub fn iou(&self, o: &Mask) -> f64 {
        let i = self.intersection_area(o);
        let u = self.area() + o.area() - i;
        if u == 0 {
            0.0
        } else {
            i as f64 / u as f64
        }
    }

    /// `op` of the two masks' bytes over `win` (both copied into it by
    /// rows: no per-pixel window lookups).
    fn combine(&self, o: &Mask, win: Rect, op: impl Fn(u8, u8) -> u8) -> Mask {
        assert!(
            self.width == o.width && self.height == o.height,
            "image sizes differ"
        );
        let (a, b) = (self.crop(win), o.crop(win));
        let bits = a
            .bits
            .iter()
            .zip(&b.bits)
            .map(|(&p, &q)| op(p, q))
            .collect();
        a.in_window(a.win, bits)
    }
    /// Pixels in either mask.
    pub fn or(&self, o: &Mask) -> Mask {
        self.combine(o, self.win.union(&o.win), |a, b| a | b)
    }
    /// Pixels in both masks.
    pub fn and(&self, o: &Mask) -> Mask {
        self.combine(o, self.win.intersect(&o.win), |a, b| a & b)
    }
    /// Pixels of `self` not in `o`.
    pub fn and_not(&self, o: &Mask) -> Mask {
        self.combine(o, self.win, |a, b| a & (b ^ 1))
    }

    /// The window plus a margin as a grayscale image (255 = set), with its origin.
    fn padded_gray(&self, r: u32) -> (image::GrayImage, Rect) {
        let win = self
            .bbox()
            .unwrap_or_default()
            .grow(r, self.width, self.height);
        let img = image::GrayImage::from_fn(win.w, win.h, |x, y| {
            image::Luma([if self.get((win.x0 + x) as i64, (win.y0 + y) as i64) {
                255
            } else {
                0
            }])
        });
        (img, win)
    }
    /// Morphological dilation by a disc of radius `r` (Euclidean: the
    /// offsets with dx² + dy² ≤ r², imageproc's `Norm::L2` rule).
    ///
    /// Why by rows and not imageproc's distance transform: the disc is one
    /// run of half-width ⌊√(r² − dy²)⌋ per row offset dy, so a pixel is set
    /// when some row in reach has a set pixel within its run — two
    /// prefix-sum reads per (pixel, dy). For the radii used (1–3) that is
    /// several times faster, and aggregation closes every instance it makes.
    pub fn dilate(&self, r: u32) -> Mask {
        let Some(bb) = self.bbox() else {
            return self.clone();
        };
        if r == 0 {
            return self.clone();
        }
        let win = bb.grow(r, self.width, self.height);
        let runs = RowRuns::new(self, bb, win, r);
        let mut bits = vec![0u8; win.area() as usize];
        for (oy, out) in bits.chunks_mut(win.w as usize).enumerate() {
            for dy in 0..runs.reach.len() {
                if let Some((lo, hi, _)) = runs.disc_row(win.y0 + oy as u32, dy) {
                    for ((o, &a), &b) in out.iter_mut().zip(lo).zip(hi) {
                        *o |= (b > a) as u8;
                    }
                }
            }
        }
        self.in_window(win, bits)
    }

    /// Morphological erosion by a disc of radius `r`: a pixel stays when
    /// every pixel of the disc around it is set; outside the image counts
    /// as unset (imageproc's `Norm::L2` rule on a frame of background).
    pub fn erode(&self, r: u32) -> Mask {
        let Some(bb) = self.bbox() else {
            return self.clone();
        };
        if r == 0 {
            return self.clone();
        }
        let runs = RowRuns::new(self, bb, bb, r);
        let mut bits = vec![1u8; bb.area() as usize];
        for (oy, out) in bits.chunks_mut(bb.w as usize).enumerate() {
            for dy in 0..runs.reach.len() {
                let Some((lo, hi, full)) = runs.disc_row(bb.y0 + oy as u32, dy) else {
                    out.fill(0);
                    break;
                };
                for ((o, &a), &b) in out.iter_mut().zip(lo).zip(hi) {
                    *o &= (b - a == full) as u8;
                }
            }
        }
        self.in_window(bb, bits)
    }

    /// A mask of this image size from window `win` and its 0/1 bytes.
    fn in_window(&self, win: Rect, bits: Vec<u8>) -> Mask {
        Mask {
            width: self.width,
            height: self.height,
            win,
            bits,
        }
        .tight()
    }

    /// Closing (dilate, then erode): fills gaps narrower than about `2r`.
    pub fn close(&self, r: u32) -> Mask {
        self.dilate(r).erode(r)
    }

    /// The 8-connected components, largest first.
    pub fn components(&self) -> Vec<Mask> {
        let Some(bb) = self.bbox() else {
            return Vec::new();
        };
        // imageproc's labelling panics on a 1 × 1 image; one pixel is one component.
        if bb.area() == 1 {
            return vec![self.clone().tight()];
        }
        let (img, win) = self.padded_gray(0);
        debug_assert_eq!(win, bb);
        let labels = connected_components(&img, Connectivity::Eight, image::Luma([0u8]));
        let n = labels.pixels().map(|p| p.0[0]).max().unwrap_or(0) as usize;
        let mut parts: Vec<Mask> = (1..=n)
            .map(|k| {
                let bits = labels
                    .pixels()
                    .map(|p| (p.0[0] as usize == k) as u8)
                    .collect();
                Mask::from_window(self.width, self.height, win, bits).tight()
            })
            .collect();
        parts.sort_by_key(|m| std::cmp::Reverse(m.area()));
        parts
    }

    /// The whole image as a grayscale picture, 255 where set.
    pub fn to_gray(&self) -> image::GrayImage {
        image::GrayImage::from_fn(self.width, self.height, |x, y| {
            image::Luma([if self.get(x as i64, y as i64) { 255 } else { 0 }])
        })
    }

    /// The corners of the pixel squares on the mask's boundary, in image
    /// coordinates: their convex hull is the exact convex hull of the pixel set,
    /// which is what rotated boxes and solidity are measured on.
    pub fn boundary_corners(&self) -> Vec<(f64, f64)> {
        let mut pts = Vec::new();
        for (x, y) in self.pixels() {
            let (xi, yi) = (x as i64, y as i64);
            let inner = self.get(xi - 1, yi)
                && self.get(xi + 1, yi)
                && self.get(xi, yi - 1)
                && self.get(xi, yi + 1);
            if !inner {
                let (fx, fy) = (x as f64, y as f64);
                pts.extend([
                    (fx, fy),
                    (fx + 1.0, fy),
                    (fx, fy + 1.0),
                    (fx + 1.0, fy + 1.0),
                ]);
            }
        }
        pts
    }
}

/// Half-widths of a disc of radius `r`, one per row offset −r..=r.
fn disc_reach(r: u32) -> Vec<usize> {
    let r = r as i64;
    (-r..=r)
        .map(|dy| {
            let left = r * r - dy * dy;
            // ⌊√left⌋ exactly, whatever the float rounding.
            let mut k = (left as f64).sqrt() as i64;
            while k * k > left {
                k -= 1;
            }
            while (k + 1) * (k + 1) <= left {
                k += 1;
            }
            k as usize
        })
        .collect()
}

/// Per-row prefix sums of a mask's set pixels, for counting the set pixels
/// of a row run with two reads and no bounds arithmetic: row `y` of the
/// mask's tight box `bb` is summed over the columns of the output window
/// `win` widened by `r` on both sides, so that every run a disc of radius
/// `r` centred in `win` reaches lies inside it.
struct RowRuns {
    r: u32,
    /// Half-widths of the disc, one per row offset −r..=r.
    reach: Vec<usize>,
    bb: Rect,
    /// `win.w + 2r + 1` sums per row of `bb`: entry `j` counts the set
    /// pixels among the columns `win.x0 − r .. win.x0 − r + j`.
    sums: Vec<u32>,
    len: usize,
}

impl RowRuns {
    fn new(m: &Mask, bb: Rect, win: Rect, r: u32) -> RowRuns {
        let len = (win.w + 2 * r + 1) as usize;
        let mut sums = vec![0u32; len * bb.h as usize];
        // Where bb's columns start in the widened frame.
        let at = (bb.x0 + r - win.x0) as usize;
        for (y, out) in (bb.y0..bb.y1()).zip(sums.chunks_mut(len)) {
            let src = ((y - m.win.y0) * m.win.w + bb.x0 - m.win.x0) as usize;
            let row = &m.bits[src..src + bb.w as usize];
            let mut n = 0;
            for (j, o) in out.iter_mut().enumerate().skip(1) {
                if let Some(&b) = (j - 1).checked_sub(at).and_then(|i| row.get(i)) {
                    n += b as u32;
                }
                *o = n;
            }
        }
        RowRuns {
            r,
            reach: disc_reach(r),
            bb,
            sums,
            len,
        }
    }

    /// For the output pixels of image row `y` and the disc's row `dy`
    /// (offset `dy − r`): the sums at each pixel's run start and end, `lo[x]`
    /// and `hi[x]` (the run's set pixels are `hi[x] − lo[x]`), and the run's
    /// length. `None` when that row holds no set pixel (outside `bb`).
    fn disc_row(&self, y: u32, dy: usize) -> Option<(&[u32], &[u32], u32)> {
        let sy = (y + dy as u32).checked_sub(self.r)?;
        if sy < self.bb.y0 || sy >= self.bb.y1() {
            return None;
        }
        let row = &self.sums[(sy - self.bb.y0) as usize * self.len..][..self.len];
        let (r, k) = (self.r as usize, self.reach[dy]);
        Some((&row[r - k..], &row[r + k + 1..], 2 * k as u32 + 1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(x0: u32, y0: u32, s: u32) -> Mask {
        Mask::from_fn(20, 20, Rect::new(x0, y0, s, s), |_, _| true)
    }

    #[test]
    fn area_bbox_centroid_of_a_square() {
        let m = square(2, 3, 4);
        assert_eq!(m.area(), 16);
        assert_eq!(m.bbox(), Some(Rect::new(2, 3, 4, 4)));
        assert_eq!(m.centroid(), Some((4.0, 5.0)));
    }

    #[test]
    fn the_deepest_point_is_the_centre_of_the_largest_disc_inside() {
        // A 9 × 5 bar: its middle pixel, 3 from the nearest unset pixel.
        let bar = Mask::from_fn(20, 20, Rect::new(4, 6, 9, 5), |_, _| true);
        assert_eq!(bar.deepest_point(), Some(((8, 8), 3.0)));
        // A ring of radii 4.5 and 8.5 about (10, 10) (its centroid, in the
        // hole, is unset): a pixel on the band's mid-line, 2 deep.
        let ring = Mask::from_fn(21, 21, Rect::new(0, 0, 21, 21), |x, y| {
            let r = ((x as f64 - 10.0).powi(2) + (y as f64 - 10.0).powi(2)).sqrt();
            (4.5..=8.5).contains(&r)
        });
        let ((x, y), depth) = ring.deepest_point().unwrap();
        assert!(ring.get(x as i64, y as i64) && !ring.get(10, 10));
        let r = ((x as f64 - 10.0).powi(2) + (y as f64 - 10.0).powi(2)).sqrt();
        assert!(
            (5.5..=7.5).contains(&r) && (2.0..=3.0).contains(&depth),
            "{r} {depth}"
        );
        // Cut by the image's edge: the edge counts as the mask's border.
        let edge = Mask::from_fn(6, 20, Rect::new(0, 0, 6, 20), |_, _| true);
        assert_eq!(edge.deepest_point().map(|p| p.1), Some(3.0));
        assert_eq!(Mask::empty(5, 5).deepest_point(), None);
    }

    #[test]
    fn set_algebra_and_iou() {
        let a = square(0, 0, 4);
        let b = square(2, 2, 4);
        assert_eq!(a.intersection_area(&b), 4);
        assert_eq!(a.or(&b).area(), 28);
        assert_eq!(a.and(&b).area(), 4);
        assert_eq!(a.and_not(&b).area(), 12);
        assert!((a.iou(&b) - 4.0 / 28.0).abs() < 1e-12);
        assert_eq!(a.iou(&Mask::empty(20, 20)), 0.0);
    }

    #[test]
    fn equality_ignores_the_window() {
        let a = square(5, 5, 3);
        assert_eq!(a.crop(Rect::new(0, 0, 20, 20)), a);
        assert_ne!(a, square(5, 5, 2));
    }

    #[test]
    fn dilate_erode_close() {
        let a = square(8, 8, 3);
        assert_eq!(a.dilate(1).area(), 9 + 12); // L2 disc of radius 1 is a cross
        assert_eq!(a.erode(1).area(), 1);
        let gap = square(2, 2, 5).or(&square(8, 2, 5));
        assert_eq!(gap.components().len(), 2);
        assert_eq!(gap.close(1).components().len(), 1);
        // The image border erodes like background.
        let corner = square(0, 0, 3);
        assert_eq!(corner.erode(1).area(), 1);
    }

    /// imageproc's distance-transform morphology, the reference: dilation
    /// on the window grown by `r`, erosion on it framed by background.
    fn reference(m: &Mask, r: u32, dilate: bool) -> Mask {
        use imageproc::distance_transform::Norm;
        let (img, win) = m.padded_gray(if dilate { r } else { 0 });
        let mut framed = image::GrayImage::new(win.w + 2, win.h + 2);
        image::imageops::overlay(&mut framed, &img, 1, 1);
        let out = if dilate {
            imageproc::morphology::dilate(&framed, Norm::L2, r as u8)
        } else {
            imageproc::morphology::erode(&framed, Norm::L2, r as u8)
        };
        let inner = image::imageops::crop_imm(&out, 1, 1, win.w, win.h).to_image();
        Mask::from_window(m.width, m.height, win, inner.into_raw())
    }

    #[test]
    fn morphology_equals_imageprocs_distance_transform() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for case in 0..60 {
            // Blobs and speckle, some against the image border.
            let (w, h) = (rng.gen_range(8..40), rng.gen_range(8..40));
            let (cx, cy) = (rng.gen_range(0..w) as f64, rng.gen_range(0..h) as f64);
            let rad = rng.gen_range(2.0..12.0);
            let noise: Vec<bool> = (0..w * h).map(|_| rng.gen_bool(0.15)).collect();
            let m = Mask::from_fn(w, h, Rect::new(0, 0, w, h), |x, y| {
                let d = ((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)).sqrt();
                (d < rad) ^ noise[(y * w + x) as usize]
            });
            for r in 0..6 {
                assert_eq!(
                    m.dilate(r),
                    reference(&m, r, true),
                    "case {case} dilate {r}"
                );
                assert_eq!(m.erode(r), reference(&m, r, false), "case {case} erode {r}");
            }
        }
        assert!(Mask::empty(5, 5).dilate(2).is_empty());
        assert!(Mask::empty(5, 5).erode(2).is_empty());
    }

    #[test]
    fn components_of_a_single_pixel() {
        let m = Mask::from_fn(5, 5, Rect::new(2, 2, 1, 1), |_, _| true);
        assert_eq!(m.components(), vec![m.clone()]);
    }

    #[test]
    fn components_largest_first() {
        let m = square(0, 0, 2).or(&square(10, 10, 3));
        let c = m.components();
        assert_eq!(c.len(), 2);
        assert_eq!(c[0].area(), 9);
        assert_eq!(c[1].area(), 4);
    }
}
