//! Model files: a folder holding `model.json` (format name and version,
//! the [`NetConfig`], the class names with their COCO category ids, the
//! training step) and `weights.safetensors`; training checkpoints add
//! `optimizer.bin` (Adam moments, keyed by the parameter ids that
//! [`PartNet::new`] derives from each parameter's path, so that a network
//! built again finds them) so that `--resume` continues exactly, and
//! training with a validation set keeps its best model in `best/`.
//! Weights are 32-bit floats, or 16-bit in a compacted copy
//! ([`Precision::Half`]); loading reads either. Every file is written
//! atomically.

use crate::config::NetConfig;
use crate::model::PartNet;
use anyhow::{bail, Context, Result};
use burn::optim::ModuleOptimizer;
use burn::store::{FloatCastAdapter, ModuleSnapshot, SafetensorsStore};
use burn::tensor::{DType, Device};
use partseg_core::aggregate::Params;
use partseg_core::coco::Category;
use partseg_core::eval::ClassMetrics;
use partseg_core::fsio;
use serde::{Deserialize, Serialize};
use std::path::Path;

pub const FORMAT: &str = "partseg-model";
/// Version 4: the mask head has one output channel per class. Version 3:
/// the correlation head predicts a sibling map ([`crate::siblings`])
/// instead of K regressed v-slots. Version 2 made it a module of its own
/// with context features (version 1 had it inside the box head).
pub const VERSION: u32 = 4;

/// For serde: a model that was never trained leaves `train_seconds` out.
fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// The JSON side of a model.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ModelInfo {
    pub format: String,
    pub version: u32,
    pub config: NetConfig,
    /// Class `i` of the network is `classes[i]`.
    pub classes: Vec<Category>,
    /// The most parts of one object of class `i`, from the training set:
    /// aggregation caps an object's size by it. Empty when a model.json
    /// omits it (aggregation then caps by the predicted v's).
    #[serde(default)]
    pub class_parts: Vec<usize>,
    /// Training steps done.
    pub step: usize,
    /// Wall-clock seconds of training so far, validations included, over
    /// every run that made the model: a resumed run's `--minutes` and its
    /// learning-rate schedule count them, as `--steps` counts the steps,
    /// so a run cut short continues where it stood. 0 in models saved
    /// before the field.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub train_seconds: f64,
    /// The validation set's class average at `step`, when training had one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub val: Option<ClassMetrics>,
}

impl ModelInfo {
    pub fn new(config: NetConfig, classes: Vec<Category>, class_parts: Vec<usize>) -> ModelInfo {
        ModelInfo {
            format: FORMAT.into(),
            version: VERSION,
            config,
            classes,
            class_parts,
            step: 0,
            train_seconds: 0.0,
            val: None,
        }
    }

    /// The aggregation parameters that suit this model: its ε, its link
    /// order's score weight and its class part counts (by COCO category
    /// id).
    pub fn aggregate_params(&self) -> Params {
        Params {
            eps: self.config.roi.aggregate_eps,
            score_weight: self.config.roi.aggregate_score_weight,
            class_parts: self
                .classes
                .iter()
                .zip(&self.class_parts)
                .map(|(c, &n)| (c.id, n))
                .collect(),
            ..Params::default()
        }
    }
}

/// A loaded model.
#[derive(Clone)]
pub struct Model {
    pub net: PartNet,
    pub info: ModelInfo,
}

/// How `weights.safetensors` stores the weights.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    /// 32-bit floats: what training writes, so that `--resume` continues
    /// exactly.
    Full,
    /// 16-bit floats (`partseg compact`): half the file, for a model to
    /// ship; the network then runs on the rounded weights.
    Half,
}

impl Precision {
    fn dtype(self) -> DType {
        match self {
            Precision::Full => DType::F32,
            Precision::Half => DType::F16,
        }
    }
}

/// Writes `net` and `info` (and `optim` when given) into folder `dir`,
/// the weights at full precision.
pub fn save(
    dir: &Path,
    net: &PartNet,
    info: &ModelInfo,
    optim: Option<&ModuleOptimizer>,
) -> Result<()> {
    save_weights(dir, net, Precision::Full)?;
    if let Some(o) = optim {
        let bytes = o
            .into_bytes()
            .map_err(|e| anyhow::anyhow!("serialising the optimizer: {e}"))?;
        fsio::write_atomic(&dir.join("optimizer.bin"), &bytes)?;
    }
    save_info(dir, info)
}

/// Writes `weights.safetensors` of `net` into folder `dir` (created if
/// need be) at `precision`.
pub fn save_weights(dir: &Path, net: &PartNet, precision: Precision) -> Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("{}: cannot create the model folder", dir.display()))?;
    let mut store =
        SafetensorsStore::from_bytes(None).with_to_adapter(FloatCastAdapter::to(precision.dtype()));
    net.save_into(&mut store)
        .map_err(|e| anyhow::anyhow!("serialising weights: {e}"))?;
    let bytes = store
        .get_bytes()
        .map_err(|e| anyhow::anyhow!("serialising weights: {e}"))?;
    fsio::write_atomic(&dir.join("weights.safetensors"), &bytes)
}

/// Rewrites `model.json` of folder `dir` alone (settings chosen after
/// training, `partseg tune`), atomically.
pub fn save_info(dir: &Path, info: &ModelInfo) -> Result<()> {
    fsio::write_json(&dir.join("model.json"), info)
}

/// Reads `model.json` of folder `dir`, checking format and version.
pub fn load_info(dir: &Path) -> Result<ModelInfo> {
    let path = dir.join("model.json");
    if !path.is_file() {
        bail!("{}: not a partseg model (no model.json)", dir.display());
    }
    let v: serde_json::Value = fsio::read_json(&path)?;
    let format = v.get("format").and_then(|f| f.as_str()).unwrap_or("");
    if format != FORMAT {
        bail!(
            "{}: not a partseg model file (format '{format}')",
            path.display()
        );
    }
    let version = v.get("version").and_then(|f| f.as_u64()).unwrap_or(0);
    if version != VERSION as u64 {
        bail!(
            "{}: model format version {version}, this partseg reads version {VERSION}",
            path.display()
        );
    }
    let info: ModelInfo = serde_json::from_value(v)
        .with_context(|| format!("{}: malformed model description", path.display()))?;
    info.config
        .check()
        .with_context(|| format!("{}: bad config", path.display()))?;
    if !info.class_parts.is_empty() && info.class_parts.len() != info.classes.len() {
        bail!(
            "{}: class_parts has {} entries for {} classes",
            path.display(),
            info.class_parts.len(),
            info.classes.len()
        );
    }
    Ok(info)
}

/// Loads the model in folder `dir` onto `device`.
pub fn load(dir: &Path, device: &Device) -> Result<Model> {
    let info = load_info(dir)?;
    let mut net = PartNet::new(&info.config, device);
    let path = dir.join("weights.safetensors");
    if !path.is_file() {
        bail!("{}: missing", path.display());
    }
    // 16-bit files (compacted models) widen to the network's 32 bits.
    let mut store =
        SafetensorsStore::from_file(&path).with_from_adapter(FloatCastAdapter::to(DType::F32));
    let res = net
        .load_from(&mut store)
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    // Unused tensors too: a head that model.json does not describe (say,
    // the `mask_fine` join read by a partseg that ignores the setting)
    // would otherwise be dropped without a word.
    if !res.errors.is_empty() || !res.missing.is_empty() || !res.unused.is_empty() {
        bail!(
            "{}: weights do not fit the network of model.json ({} missing, {} unused, {} errors{})",
            path.display(),
            res.missing.len(),
            res.unused.len(),
            res.errors.len(),
            res.errors
                .first()
                .map(|e| format!(": {e}"))
                .unwrap_or_default()
        );
    }
    Ok(Model {
        net: net.flush_subnormals(),
        info,
    })
}

/// Loads the optimizer state saved beside a model, if any.
pub fn load_optimizer(dir: &Path, optim: ModuleOptimizer) -> Result<ModuleOptimizer> {
    let path = dir.join("optimizer.bin");
    if !path.is_file() {
        return Ok(optim);
    }
    let bytes = std::fs::read(&path).with_context(|| format!("{}: cannot read", path.display()))?;
    optim
        .from_bytes(burn::tensor::Bytes::from_bytes_vec(bytes))
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::module::{Module, ModuleVisitor, Param};
    use burn::tensor::{f16, Tensor};

    /// Every float parameter of a net, in visiting order.
    struct Values(Vec<Vec<f32>>);
    impl ModuleVisitor for Values {
        fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
            self.0
                .push(p.val().into_data().try_to_vec::<f32>().unwrap());
        }
    }

    fn values(net: &PartNet) -> Vec<Vec<f32>> {
        let mut v = Values(Vec::new());
        net.visit(&mut v);
        v.0
    }

    #[test]
    fn half_precision_weights_are_the_rounded_weights_in_half_the_file() {
        let cfg = NetConfig::preset("tiny", 2, 3).unwrap();
        let device = Device::flex();
        let net = PartNet::new(&cfg, &device);
        let cats = (1..=2)
            .map(|id| Category {
                id,
                name: format!("c{id}"),
                supercategory: None,
            })
            .collect();
        let info = ModelInfo::new(cfg, cats, vec![3, 3]);
        let dir = tempfile::tempdir().unwrap();
        let (full, half) = (dir.path().join("full"), dir.path().join("half"));
        save(&full, &net, &info, None).unwrap();
        save_weights(&half, &net, Precision::Half).unwrap();
        save_info(&half, &info).unwrap();
        let size = |d: &Path| {
            std::fs::metadata(d.join("weights.safetensors"))
                .unwrap()
                .len()
        };
        let ratio = size(&half) as f64 / size(&full) as f64;
        assert!((0.45..0.55).contains(&ratio), "half / full size {ratio}");

        let a = values(&load(&full, &device).unwrap().net);
        let b = values(&load(&half, &device).unwrap().net);
        assert_eq!(a.len(), b.len());
        let mut changed = 0;
        for (x, y) in a.iter().flatten().zip(b.iter().flatten()) {
            assert_eq!(*y, f16::from_f32(*x).to_f32());
            changed += usize::from(x != y);
        }
        assert!(changed > 0, "the weights were rounded");
    }
}
