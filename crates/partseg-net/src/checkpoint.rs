//! Model files: a folder holding `model.json` (format name and version,
//! the [`NetConfig`], the class names with their COCO category ids, the
//! training step) and `weights.safetensors`; training checkpoints add
//! `optimizer.bin` (Adam moments) so that `--resume` continues exactly,
//! and training with a validation set keeps its best model in `best/`.
//! Every file is written atomically.

use crate::config::NetConfig;
use crate::model::PartNet;
use anyhow::{bail, Context, Result};
use burn::optim::ModuleOptimizer;
use burn::store::{ModuleSnapshot, SafetensorsStore};
use burn::tensor::Device;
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
            val: None,
        }
    }

    /// The aggregation parameters that suit this model: its ε and its
    /// class part counts (by COCO category id).
    pub fn aggregate_params(&self) -> Params {
        Params {
            eps: self.config.roi.aggregate_eps,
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
pub struct Model {
    pub net: PartNet,
    pub info: ModelInfo,
}

/// Writes `net` and `info` (and `optim` when given) into folder `dir`.
pub fn save(
    dir: &Path,
    net: &PartNet,
    info: &ModelInfo,
    optim: Option<&ModuleOptimizer>,
) -> Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("{}: cannot create the model folder", dir.display()))?;
    let mut store = SafetensorsStore::from_bytes(None);
    net.save_into(&mut store)
        .map_err(|e| anyhow::anyhow!("serialising weights: {e}"))?;
    let bytes = store
        .get_bytes()
        .map_err(|e| anyhow::anyhow!("serialising weights: {e}"))?;
    fsio::write_atomic(&dir.join("weights.safetensors"), &bytes)?;
    if let Some(o) = optim {
        let bytes = o
            .into_bytes()
            .map_err(|e| anyhow::anyhow!("serialising the optimizer: {e}"))?;
        fsio::write_atomic(&dir.join("optimizer.bin"), &bytes)?;
    }
    save_info(dir, info)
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
    let mut store = SafetensorsStore::from_file(&path);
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
