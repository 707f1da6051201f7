//! Parameters and optimiser state in the safetensors format: one tensor per parameter, named
//! and shaped as PyTorch names them (`fc1.weight` `[64, obs]`, `lstm.weight_ih_l0`
//! `[256, 64]`, ...), little-endian `F32` or `F64`, plus string metadata. Loading is strict:
//! every tensor of the network must be in the file with its exact shape and dtype, and the file
//! may hold no other tensor; the error names the offending tensor. Nothing is written into the
//! network unless the whole file checks out.

use crate::error::NnError;
use crate::float::Float;
use crate::params::{ParamLayout, ParamStore};
use safetensors::{Dtype, SafeTensors, View};
use std::borrow::Cow;
use std::collections::HashMap;
use std::path::Path;

struct Raw {
    dtype: Dtype,
    shape: Vec<usize>,
    data: Vec<u8>,
}

impl View for &Raw {
    fn dtype(&self) -> Dtype {
        self.dtype
    }
    fn shape(&self) -> &[usize] {
        &self.shape
    }
    fn data(&self) -> Cow<'_, [u8]> {
        Cow::Borrowed(&self.data)
    }
    fn data_len(&self) -> usize {
        self.data.len()
    }
}

/// One group of tensors to write: names get `prefix` prepended.
pub(crate) struct Group<'a, F> {
    pub prefix: &'a str,
    pub layout: &'a ParamLayout,
    pub values: &'a [F],
}

/// Serialises groups of tensors and the metadata to safetensors bytes.
pub(crate) fn encode<F: Float>(groups: &[Group<'_, F>], metadata: HashMap<String, String>) -> Result<Vec<u8>, NnError> {
    let mut raws = Vec::new();
    for g in groups {
        assert_eq!(g.values.len(), g.layout.len(), "values do not match their layout");
        for t in g.layout.tensors() {
            let mut data = Vec::with_capacity(t.len() * F::BYTES);
            for &v in &g.values[t.range()] {
                v.extend_le_bytes(&mut data);
            }
            raws.push((format!("{}{}", g.prefix, t.name), Raw { dtype: F::DTYPE, shape: t.shape.clone(), data }));
        }
    }
    let views = raws.iter().map(|(n, r)| (n.as_str(), r));
    let meta = if metadata.is_empty() { None } else { Some(metadata) };
    let mut bytes = safetensors::serialize(views, meta)?;
    canonical_header(&mut bytes);
    Ok(bytes)
}

/// Rewrite the JSON header with its keys sorted, so that the same parameters always give the
/// same bytes (the metadata is a `HashMap`, whose order differs from one process to the next).
/// Sorting keeps the header's length and the data offsets, so the file stays valid.
fn canonical_header(bytes: &mut [u8]) {
    fn sorted(value: serde_json::Value) -> serde_json::Value {
        match value {
            serde_json::Value::Object(map) => {
                let mut entries: Vec<(String, serde_json::Value)> = map.into_iter().collect();
                entries.sort_by(|a, b| a.0.cmp(&b.0));
                serde_json::Value::Object(entries.into_iter().map(|(k, v)| (k, sorted(v))).collect())
            }
            other => other,
        }
    }
    let Some(length) = bytes.get(..8).map(|b| u64::from_le_bytes(b.try_into().expect("eight bytes")) as usize) else { return };
    let Some(header) = bytes.get(8..8 + length) else { return };
    let Ok(value) = serde_json::from_slice::<serde_json::Value>(header) else { return };
    let Ok(mut canonical) = serde_json::to_vec(&sorted(value)) else { return };
    if canonical.len() <= length {
        canonical.resize(length, b' ');
        bytes[8..8 + length].copy_from_slice(&canonical);
    }
}

/// Checks `bytes` against the groups (strictly) and, only if all is well, decodes the tensors
/// into `values`. Returns the file's metadata.
pub(crate) fn decode<F: Float>(bytes: &[u8], groups: &[(&str, &ParamLayout)], values: &mut [&mut [F]]) -> Result<HashMap<String, String>, NnError> {
    assert_eq!(groups.len(), values.len());
    let st = SafeTensors::deserialize(bytes)?;
    let mut expected = 0;
    for (prefix, layout) in groups {
        for t in layout.tensors() {
            expected += 1;
            let name = format!("{prefix}{}", t.name);
            let view = st.tensor(&name).map_err(|_| NnError::MissingTensor { name: name.clone() })?;
            if view.dtype() != F::DTYPE {
                return Err(NnError::DtypeMismatch { name, expected: format!("{:?}", F::DTYPE), found: format!("{:?}", view.dtype()) });
            }
            if view.shape() != t.shape.as_slice() {
                return Err(NnError::ShapeMismatch { name, expected: t.shape.clone(), found: view.shape().to_vec() });
            }
        }
    }
    if st.len() != expected {
        let known: Vec<String> = groups.iter().flat_map(|(p, l)| l.tensors().iter().map(move |t| format!("{p}{}", t.name))).collect();
        let mut names = st.names();
        names.sort();
        let extra = names.into_iter().find(|n| !known.iter().any(|k| k == n)).unwrap_or("?");
        return Err(NnError::UnexpectedTensor { name: extra.to_string() });
    }
    for ((prefix, layout), vals) in groups.iter().zip(values.iter_mut()) {
        for t in layout.tensors() {
            let view = st.tensor(&format!("{prefix}{}", t.name))?;
            for (v, chunk) in vals[t.range()].iter_mut().zip(view.data().chunks_exact(F::BYTES)) {
                *v = F::from_le_slice(chunk);
            }
        }
    }
    let (_, meta) = SafeTensors::read_metadata(bytes)?;
    Ok(meta.metadata().clone().unwrap_or_default())
}

/// Writes `bytes` to `path` atomically ([`readerlab_io::write_atomic`]), the error naming the file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), NnError> {
    readerlab_io::write_atomic(path, bytes).map_err(|source| NnError::Io { path: path.to_path_buf(), source })
}

/// Reads a whole file.
pub fn read_file(path: &Path) -> Result<Vec<u8>, NnError> {
    std::fs::read(path).map_err(|source| NnError::Io { path: path.to_path_buf(), source })
}

impl<F: Float> ParamStore<F> {
    /// The parameter values as safetensors bytes, with `metadata` in the header.
    pub fn to_safetensors(&self, metadata: HashMap<String, String>) -> Result<Vec<u8>, NnError> {
        encode(&[Group { prefix: "", layout: self.layout(), values: self.values() }], metadata)
    }

    /// Loads values from safetensors bytes (strict: names, shapes and dtype must match exactly;
    /// nothing is changed on error). Returns the file's metadata.
    pub fn load_safetensors(&mut self, bytes: &[u8]) -> Result<HashMap<String, String>, NnError> {
        let (layout, values) = self.layout_and_values_mut();
        decode(bytes, &[("", layout)], &mut [values])
    }

    /// [`ParamStore::to_safetensors`] into a file, atomically.
    pub fn save_file(&self, path: impl AsRef<Path>, metadata: HashMap<String, String>) -> Result<(), NnError> {
        write_atomic(path.as_ref(), &self.to_safetensors(metadata)?)
    }

    /// [`ParamStore::load_safetensors`] from a file.
    pub fn load_file(&mut self, path: impl AsRef<Path>) -> Result<HashMap<String, String>, NnError> {
        self.load_safetensors(&read_file(path.as_ref())?)
    }
}
