//! partseg-core: everything of partseg that needs no deep-learning framework —
//! masks and RLE, contours and hulls, rotated boxes, COCO and labelme I/O,
//! the synthetic scene generator, label decoupling, part aggregation, one
//! owner per pixel and COCO-style evaluation. See `shared/DESIGN.md` for the pipeline.

pub mod aggregate;
pub mod bench;
pub mod coco;
pub mod concavity;
pub mod decouple;
pub mod draw;
pub mod eval;
pub mod exclusive;
pub mod fsio;
pub mod hull;
pub mod hungarian;
pub mod import;
pub mod mask;
pub mod rbox;
pub mod rle;
pub mod synth;
