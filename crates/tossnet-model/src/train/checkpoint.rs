//! Checkpoints: weights as safetensors (with a canonical header, so that the same weights give
//! the same bytes), Adam's state beside the last checkpoint, and JSON files, all written
//! atomically.

use super::run_dir::RunDir;
use crate::ModelError;
use burn::prelude::*;
use burn::store::{ModuleSnapshot, SafetensorsStore};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What `last.optim.json` holds.
#[derive(Serialize, Deserialize)]
struct OptimizerIds {
    epoch: usize,
    param_ids: Vec<u64>,
}

/// The model's float-parameter ids in visiting order.
fn param_ids<M: Module>(model: &M) -> Vec<u64> {
    struct Ids(Vec<u64>);
    impl burn::module::ModuleVisitor for Ids {
        fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
            self.0.push(param.id.val());
        }
    }
    let mut v = Ids(Vec::new());
    model.visit(&mut v);
    v.0
}

/// `model` with its float parameters' ids replaced, in visiting order, by `ids` (parameter ids
/// are random per process, and the optimizer state is keyed by them).
fn with_param_ids<M: Module>(model: M, ids: &[u64]) -> Option<M> {
    struct Remap<'a>(&'a [u64], usize);
    impl burn::module::ModuleMapper for Remap<'_> {
        fn map_float<const D: usize>(
            &mut self,
            param: burn::module::Param<Tensor<D>>,
        ) -> burn::module::Param<Tensor<D>> {
            let (id, value, mapper) = param.consume();
            let new = self
                .0
                .get(self.1)
                .map_or(id, |&v| burn::module::ParamId::from(v));
            self.1 += 1;
            burn::module::Param::from_mapped_value(new, value, mapper)
        }
    }
    if param_ids(&model).len() != ids.len() {
        return None;
    }
    let mut m = Remap(ids, 0);
    Some(model.map(&mut m))
}

/// Save the optimizer's state for `epoch` beside the last checkpoint, atomically.
pub(crate) fn save_optimizer<M: Module>(
    files: &RunDir,
    model: &M,
    optim: &burn::optim::ModuleOptimizer,
    epoch: usize,
) -> Result<(), ModelError> {
    let path = files.optimizer();
    let bytes = optim
        .to_record()
        .into_bytes()
        .map_err(|e| ModelError::file(&path, format!("{e:?}")))?;
    tossnet_data::dataset::write_atomic(&path, &bytes)?;
    write_json(
        &files.optimizer_ids(),
        &OptimizerIds {
            epoch,
            param_ids: param_ids(model),
        },
    )
}

/// The optimizer state saved for `epoch`, and the model re-keyed to it; None if the run has
/// none for that epoch (saved before optimizer checkpoints existed, or killed between the
/// writes): Adam then restarts.
pub(crate) fn load_optimizer<M: Module>(
    files: &RunDir,
    model: M,
    optim: burn::optim::ModuleOptimizer,
    epoch: usize,
) -> Result<(M, burn::optim::ModuleOptimizer, bool), ModelError> {
    let (ids_path, path) = (files.optimizer_ids(), files.optimizer());
    if !ids_path.exists() || !path.exists() {
        return Ok((model, optim, false));
    }
    let ids: OptimizerIds = read_json(&ids_path)?;
    if ids.epoch != epoch {
        return Ok((model, optim, false));
    }
    let Some(model) = with_param_ids(model, &ids.param_ids) else {
        return Err(ModelError::file(
            &ids_path,
            format!(
                "holds {} parameters, the model has others",
                ids.param_ids.len()
            ),
        ));
    };
    let bytes = std::fs::read(&path).map_err(|e| ModelError::file(&path, format!("{e}")))?;
    let record =
        burn::optim::OptimizerRecord::from_bytes(burn::tensor::Bytes::from_bytes_vec(bytes))
            .map_err(|e| ModelError::file(&path, format!("corrupt optimizer state: {e:?}")))?;
    Ok((model, optim.load_record(record), true))
}

/// Write `v` as pretty JSON, atomically.
pub fn write_json(path: &Path, v: &impl Serialize) -> Result<(), ModelError> {
    Ok(tossnet_data::dataset::write_atomic(
        path,
        &serde_json::to_vec_pretty(v).map_err(|e| ModelError::file(path, e))?,
    )?)
}

/// Read JSON written by [`write_json`]; errors name the file.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, ModelError> {
    let text = std::fs::read_to_string(path).map_err(|e| ModelError::file(path, format!("{e}")))?;
    serde_json::from_str(&text).map_err(|e| ModelError::file(path, format!("{e}")))
}

/// Save a module's weights as safetensors, atomically.
pub fn save_weights<M: Module>(model: &M, path: &Path) -> Result<(), ModelError> {
    let tmp = path.with_extension("safetensors.tmp");
    let mut store = SafetensorsStore::from_file(&tmp).overwrite(true);
    model
        .save_into(&mut store)
        .map_err(|e| ModelError::file(&tmp, format!("cannot save weights: {e}")))?;
    canonicalize_header(&tmp)?;
    std::fs::rename(&tmp, path).map_err(|e| ModelError::file(path, format!("{e}")))
}

/// Rewrite a safetensors header with its JSON keys sorted: burn writes the `__metadata__`
/// entries from a hash map, in an order that changes from run to run, and the same weights
/// must give the same bytes.
fn canonicalize_header(path: &Path) -> Result<(), ModelError> {
    fn sorted(v: serde_json::Value) -> serde_json::Value {
        match v {
            serde_json::Value::Object(m) => {
                let mut entries: Vec<_> = m.into_iter().collect();
                entries.sort_by(|a, b| a.0.cmp(&b.0));
                serde_json::Value::Object(
                    entries.into_iter().map(|(k, v)| (k, sorted(v))).collect(),
                )
            }
            other => other,
        }
    }
    let at = |e: &dyn std::fmt::Display| ModelError::file(path, format!("header: {e}"));
    let mut bytes = std::fs::read(path).map_err(|e| at(&e))?;
    let n = bytes
        .get(..8)
        .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")) as usize)
        .filter(|&n| bytes.len() >= 8 + n)
        .ok_or_else(|| at(&"truncated"))?;
    let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + n]).map_err(|e| at(&e))?;
    let text = serde_json::to_string(&sorted(header)).map_err(|e| at(&e))?;
    // Same entries, so at most the same length; pad with spaces as the format allows.
    if text.len() > n {
        return Err(at(&"sorted header is longer than the original"));
    }
    bytes[8..8 + n].fill(b' ');
    bytes[8..8 + text.len()].copy_from_slice(text.as_bytes());
    std::fs::write(path, bytes).map_err(|e| at(&e))
}

/// Load weights into `model`; every tensor must be present and match.
pub fn load_weights<M: Module>(model: &mut M, path: &Path) -> Result<(), ModelError> {
    if !path.exists() {
        return Err(ModelError::file(path, "no such checkpoint"));
    }
    let r = model
        .load_from(&mut SafetensorsStore::from_file(path))
        .map_err(|e| ModelError::file(path, format!("corrupt or incompatible checkpoint: {e}")))?;
    if !r.missing.is_empty() || !r.errors.is_empty() {
        return Err(ModelError::file(
            path,
            format!(
                "checkpoint does not match the config ({} tensors missing, {} mismatched{})",
                r.missing.len(),
                r.errors.len(),
                r.errors
                    .first()
                    .map(|e| format!(": {e:?}"))
                    .unwrap_or_default()
            ),
        ));
    }
    Ok(())
}

/// Save a TossNet-like run's configuration and normalization (`RUN/config.json`,
/// `RUN/normalization.json`).
pub fn save_run(
    files: &RunDir,
    cfg: &super::TrainConfig,
    norm: &crate::data::normalization::Normalization,
) -> Result<(), ModelError> {
    write_json(&files.config(), cfg)?;
    write_json(&files.normalization(), norm)
}

/// Read back what [`save_run`] wrote (old configurations migrate).
pub fn read_run(
    files: &RunDir,
) -> Result<
    (
        super::TrainConfig,
        crate::data::normalization::Normalization,
    ),
    ModelError,
> {
    Ok((
        super::TrainConfig::read(&files.config())?,
        read_json(&files.normalization())?,
    ))
}
