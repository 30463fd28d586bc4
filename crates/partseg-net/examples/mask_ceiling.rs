//! Ceiling of the mask head's resolution: every ground-truth part mask is
//! turned into its `side × side` target in its own rotated box, grown by
//! `margin` · √(wh) on every side as [`partseg_net::detector::mask_box`]
//! does, and pasted back; the IoU with the original is what a perfect head
//! on a perfect box could reach. `cargo run --release -p partseg-net
//! --example mask_ceiling -- DATA [SIDE [MARGIN]]` (28 and 0 by default).

use partseg_core::coco::DatasetDir;
use partseg_core::rbox::RBox;
use partseg_core::rle::json_to_mask;
use partseg_net::config::NetConfig;
use partseg_net::detector::mask_box;
use partseg_net::frame::{mask_target, paste};
use std::collections::BTreeMap;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let ds = DatasetDir::load(&args[1])?;
    let side: usize = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(28);
    let mut cfg = NetConfig::preset("default", 1, 1)?;
    cfg.roi.mask_margin = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(0.0);
    let mut per: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
    for a in &ds.coco.annotations {
        let info = ds.coco.images.iter().find(|i| i.id == a.image_id);
        let info = info.ok_or_else(|| anyhow::anyhow!("annotation {} has no image", a.id))?;
        for p in a.parts.iter().flatten().filter(|p| p.has_mask) {
            let m = json_to_mask(&p.segmentation)?;
            let [cx, cy, w, h, t] = p.rbox;
            let b = mask_box(&cfg, &RBox::new(cx, cy, w, h, t));
            let tgt: Vec<f32> = mask_target(&m, &b, side)
                .iter()
                .map(|&v| v as f32)
                .collect();
            let back = paste(&tgt, side, &b, info.width, info.height, 0.5);
            let i = back.intersection_area(&m) as f64;
            let u = (back.area() + m.area()) as f64 - i;
            per.entry(a.category_id).or_default().push(i / u.max(1.0));
        }
    }
    for (c, v) in &mut per {
        v.sort_by(f64::total_cmp);
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let f75 = v.iter().filter(|&&x| x >= 0.75).count() as f64 / n;
        let name = ds
            .coco
            .categories
            .iter()
            .find(|k| k.id == *c)
            .map_or("?", |k| &k.name);
        println!(
            "{name:12} n {:5} mean IoU {mean:.3} p10 {:.3} >=0.75 {f75:.3}",
            v.len(),
            v[v.len() / 10]
        );
    }
    Ok(())
}
