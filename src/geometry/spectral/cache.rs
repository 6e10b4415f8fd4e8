//! Eigenpairs on disk: one safetensors file per shape (`values` (k), `vectors` (k, n) — row j is
//! eigenvector j —, `mass` (n), all f64), with the key it was computed for and a content checksum
//! in its metadata. A file whose key differs (another mesh, k or solver version) is not used; one
//! that is damaged (checksum, shapes) is an error, which the callers answer by recomputing.

use std::collections::BTreeMap;
use std::path::Path;

use safetensors::{Dtype, SafeTensors};

use crate::tensor_file::{safetensors_bytes, verify_checksum, TensorBytes};

use super::eigen::{EigenOptions, EigenStats, LaplaceEigen};
use super::SpectralError;
use crate::mesh::Mesh;

/// Bumped whenever the Laplacian or the solver changes what it returns.
const SOLVER_VERSION: &str = "cotan-lumped/shift-invert-block-lanczos/1";

/// blake3 of the mesh (vertex coordinates and faces, little-endian), k, the tolerance, the
/// solver version and the code identity (a rebuilt binary never trusts another build's pairs).
pub fn eigen_cache_key(mesh: &Mesh, opts: &EigenOptions) -> String {
    let mut h = blake3::Hasher::new();
    h.update(SOLVER_VERSION.as_bytes());
    h.update(crate::build_info::CODE_ID.as_bytes());
    h.update(&(mesh.n_vertices() as u64).to_le_bytes());
    for v in mesh.vertices() {
        for c in v.iter() {
            h.update(&c.to_le_bytes());
        }
    }
    h.update(&(mesh.n_faces() as u64).to_le_bytes());
    for f in mesh.faces() {
        for c in f {
            h.update(&c.to_le_bytes());
        }
    }
    h.update(&(opts.k as u64).to_le_bytes());
    h.update(&opts.tol.to_le_bytes());
    h.update(&(opts.block as u64).to_le_bytes());
    h.finalize().to_hex().to_string()
}

fn bytes_of(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Writes `eigen` to `path` atomically, tagged with `key`.
pub fn save_eigen(path: &Path, eigen: &LaplaceEigen, key: &str) -> Result<(), SpectralError> {
    let (n, k) = (eigen.n, eigen.k());
    let io = |source| SpectralError::Io { path: path.to_path_buf(), source };
    let bad = |message: String| SpectralError::BadCache { path: path.to_path_buf(), message };
    if eigen.values.len() != k || eigen.vectors.len() != k * n || eigen.mass.len() != n {
        return Err(bad(format!(
            "{k} values, {} vector entries, {} masses on {n} vertices",
            eigen.vectors.len(),
            eigen.mass.len()
        )));
    }
    let data = [bytes_of(&eigen.values), bytes_of(&eigen.vectors), bytes_of(&eigen.mass)];
    let shapes = [vec![k], vec![k, n], vec![n]];
    let tensors: Vec<(String, TensorBytes)> = ["values", "vectors", "mass"]
        .iter()
        .zip(data.into_iter().zip(shapes))
        .map(|(name, (bytes, shape))| (name.to_string(), TensorBytes { dtype: Dtype::F64, shape, bytes }))
        .collect();
    let stats = serde_json::to_string(&eigen.stats).map_err(|e| bad(e.to_string()))?;
    let header = BTreeMap::from([("key".to_string(), key.to_string()), ("stats".to_string(), stats)]);
    crate::atomic::write_atomic(path, &safetensors_bytes(&tensors, &header)).map_err(io)
}

/// Reads the eigenpairs at `path` when they were saved with `key` and have `n` vertices;
/// `Ok(None)` when the file is missing or holds another key.
pub fn load_eigen(path: &Path, key: &str, n: usize) -> Result<Option<LaplaceEigen>, SpectralError> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => return Err(SpectralError::Io { path: path.to_path_buf(), source }),
    };
    let bad = |message: String| SpectralError::BadCache { path: path.to_path_buf(), message };
    let (_, md) = SafeTensors::read_metadata(&bytes).map_err(|e| bad(e.to_string()))?;
    let header = md.metadata().clone().unwrap_or_default();
    if header.get("key").map(String::as_str) != Some(key) {
        return Ok(None);
    }
    verify_checksum(&bytes).map_err(bad)?;
    let stats: EigenStats = header.get("stats").and_then(|s| serde_json::from_str(s).ok()).unwrap_or_default();
    let st = SafeTensors::deserialize(&bytes).map_err(|e| bad(e.to_string()))?;
    let read = |name: &str| -> Result<(Vec<usize>, Vec<f64>), SpectralError> {
        let t = st.tensor(name).map_err(|e| bad(format!("{name}: {e}")))?;
        if t.dtype() != Dtype::F64 {
            return Err(bad(format!("{name}: dtype {:?}, expected F64", t.dtype())));
        }
        let v = t.data().chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8]))).collect();
        Ok((t.shape().to_vec(), v))
    };
    let (sv, values) = read("values")?;
    let (sx, vectors) = read("vectors")?;
    let (sm, mass) = read("mass")?;
    let k = values.len();
    if sv != [k] || sx != [k, n] || sm != [n] {
        return Err(bad(format!("shapes {sv:?}, {sx:?}, {sm:?} do not fit {k} pairs on {n} vertices")));
    }
    Ok(Some(LaplaceEigen { n, values, vectors, mass, stats }))
}
