//! The preprocessing artifact of one shape and its safetensors file format
//! (`docs/preprocess-format.md`).
//!
//! Tensors (little-endian, row-major):
//! `sub.vertices` F64 `(n, 3)`, `sub.faces` I64 `(F, 3)`, `samples` I64 `(n)`,
//! `geodesics` F32 `(n, n)` (`+inf` between components), for each remeshing k
//! `remesh.{k}.idx` I64 `(n_k)` and `remesh.{k}.faces` I64 `(F_k, 3)`, and, if the shape was
//! normalised, `normalization` F64 `(4)` = centre x, y, z and scale (a tensor, not JSON, so the
//! values survive bit for bit). Everything else is in the string map `__metadata__`.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use super::error::{ArtifactError, ArtifactErrorKind as Kind};
use crate::geometry::geodesic::DistanceMatrix;
use crate::geometry::NormalizeParams;
use crate::math::Vec3;
use crate::mesh::Mesh;
use crate::tensor_file::{safetensors_bytes, TensorBytes};

/// Value of the `format` metadata key.
pub const ARTIFACT_FORMAT: &str = "neuromorph.shape_artifact";
/// Value of the `format_version` metadata key written by this build (and the only one it reads).
pub const ARTIFACT_FORMAT_VERSION: u32 = 1;

/// One remeshed shape `(V_sub[idx], faces)` (spec §1.3), as made by `geometry::random_remeshing`.
pub use crate::geometry::random_remeshing::Remeshing;

/// Everything training and evaluation need from one preprocessed shape.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeArtifact {
    /// Shape name (the input file's stem).
    pub name: String,
    /// blake3 of the input file's bytes, lowercase hex (empty if built from an in-memory mesh).
    pub source_hash: String,
    /// The preprocessing parameters that produced it (the serialised `PreprocessConfig`).
    pub params: serde_json::Value,
    /// Vertices of the full-resolution input mesh.
    pub full_vertex_count: usize,
    /// The normalisation applied to the full mesh before decimation (`None` if disabled).
    pub normalization: Option<NormalizeParams>,
    /// The decimated sub-mesh; its vertices are the (normalised) full vertices `samples`, exactly.
    pub sub: Mesh,
    /// `(n)` full-mesh index of every sub-mesh vertex.
    pub samples: Vec<u32>,
    /// Random remeshings of the sub-mesh.
    pub remeshings: Vec<Remeshing>,
    /// `(n, n)` geodesic distances on the sub-mesh, symmetrised, unclamped.
    pub geodesics: DistanceMatrix,
}

/// A tensor owned for serialisation.
pub type Owned = TensorBytes;

fn indices_i64(values: impl Iterator<Item = u32>) -> Vec<u8> {
    values.flat_map(|v| (v as i64).to_le_bytes()).collect()
}

fn faces_tensor(faces: &[[u32; 3]]) -> Owned {
    Owned { dtype: Dtype::I64, shape: vec![faces.len(), 3], bytes: indices_i64(faces.iter().flatten().copied()) }
}

impl ShapeArtifact {
    /// Serialises to safetensors bytes. Fails (naming `path`, used only for messages) if the
    /// parts are inconsistent.
    pub fn to_bytes(&self, path: &Path) -> Result<Vec<u8>, ArtifactError> {
        self.check(path)?;
        let n = self.sub.n_vertices();
        let mut tensors: Vec<(String, Owned)> = vec![
            (
                "sub.vertices".into(),
                Owned {
                    dtype: Dtype::F64,
                    shape: vec![n, 3],
                    bytes: self
                        .sub
                        .vertices()
                        .iter()
                        .flat_map(|v| [v.x, v.y, v.z])
                        .flat_map(f64::to_le_bytes)
                        .collect(),
                },
            ),
            ("sub.faces".into(), faces_tensor(self.sub.faces())),
            (
                "samples".into(),
                Owned { dtype: Dtype::I64, shape: vec![n], bytes: indices_i64(self.samples.iter().copied()) },
            ),
        ];
        if let Some(p) = &self.normalization {
            let values = [p.center[0], p.center[1], p.center[2], p.scale];
            tensors.push((
                "normalization".into(),
                Owned {
                    dtype: Dtype::F64,
                    shape: vec![4],
                    bytes: values.iter().flat_map(|x| x.to_le_bytes()).collect(),
                },
            ));
        }
        for (k, r) in self.remeshings.iter().enumerate() {
            tensors.push((
                format!("remesh.{k}.idx"),
                Owned { dtype: Dtype::I64, shape: vec![r.idx.len()], bytes: indices_i64(r.idx.iter().copied()) },
            ));
            tensors.push((format!("remesh.{k}.faces"), faces_tensor(&r.faces)));
        }
        // Last, so every 8-byte element before it stays 8-byte aligned.
        tensors.push((
            "geodesics".into(),
            Owned {
                dtype: Dtype::F32,
                shape: vec![n, n],
                bytes: self.geodesics.data.iter().flat_map(|d| d.to_le_bytes()).collect(),
            },
        ));
        let meta: BTreeMap<String, String> = [
            ("format", ARTIFACT_FORMAT.to_string()),
            ("format_version", ARTIFACT_FORMAT_VERSION.to_string()),
            ("tool", format!("neuromorph {}", env!("CARGO_PKG_VERSION"))),
            ("name", self.name.clone()),
            ("source_hash", self.source_hash.clone()),
            ("params", self.params.to_string()),
            ("full_vertex_count", self.full_vertex_count.to_string()),
            ("normalized", self.normalization.is_some().to_string()),
            ("n_remeshings", self.remeshings.len().to_string()),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        Ok(safetensors_bytes(&tensors, &meta))
    }

    /// Writes the artifact to `path` atomically (temporary file + rename).
    pub fn save(&self, path: &Path) -> Result<(), ArtifactError> {
        let bytes = self.to_bytes(path)?;
        crate::atomic::write_atomic(path, &bytes).map_err(|e| ArtifactError::new(path, Kind::Io(e)))
    }

    /// Reads and validates an artifact file.
    pub fn load(path: &Path) -> Result<Self, ArtifactError> {
        let bytes = std::fs::read(path).map_err(|e| ArtifactError::new(path, Kind::Io(e)))?;
        Self::from_bytes(&bytes, path)
    }

    /// Parses and validates artifact bytes (`path` names the file in errors). Checks the format
    /// and version, every tensor's dtype and shape, that every index is in range, and that no
    /// unknown tensor is present.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, ArtifactError> {
        let err = |kind| ArtifactError::new(path, kind);
        let st_err = |e: safetensors::SafeTensorError| err(Kind::Safetensors(e.to_string()));
        let (_, header) = SafeTensors::read_metadata(bytes).map_err(st_err)?;
        crate::tensor_file::verify_checksum(bytes).map_err(|e| err(Kind::Checksum(e)))?;
        let st = SafeTensors::deserialize(bytes).map_err(st_err)?;
        let empty = HashMap::new();
        let meta = header.metadata().as_ref().unwrap_or(&empty);
        let get =
            |key: &'static str| meta.get(key).ok_or_else(|| err(Kind::Metadata { key, problem: "missing".into() }));
        let format = get("format")?;
        let version = get("format_version")?;
        if format != ARTIFACT_FORMAT || version.parse::<u32>().ok() != Some(ARTIFACT_FORMAT_VERSION) {
            return Err(err(Kind::Format {
                found: format.clone(),
                version: version.clone(),
                expected: ARTIFACT_FORMAT,
                expected_version: ARTIFACT_FORMAT_VERSION,
            }));
        }
        let parse_usize = |key: &'static str| -> Result<usize, ArtifactError> {
            let v = get(key)?;
            v.parse().map_err(|_| err(Kind::Metadata { key, problem: format!("{v:?} is not a count") }))
        };
        let json = |key: &'static str| -> Result<serde_json::Value, ArtifactError> {
            serde_json::from_str(get(key)?).map_err(|e| err(Kind::Metadata { key, problem: e.to_string() }))
        };
        let name = get("name")?.clone();
        let source_hash = get("source_hash")?.clone();
        let params = json("params")?;
        let full_vertex_count = parse_usize("full_vertex_count")?;
        let n_remeshings = parse_usize("n_remeshings")?;
        let normalized = match get("normalized")?.as_str() {
            "true" => true,
            "false" => false,
            other => {
                return Err(err(Kind::Metadata { key: "normalized", problem: format!("{other:?} is not a bool") }))
            }
        };

        let reader = Reader { st: &st, path };
        let (vshape, vdata) = reader.tensor("sub.vertices", Dtype::F64)?;
        let n = reader.rows(&vshape, "sub.vertices", Some(3))?;
        let vertices: Vec<Vec3> = vdata
            .chunks_exact(24)
            .map(|c| {
                let f = |k: usize| f64::from_le_bytes(c[8 * k..8 * k + 8].try_into().unwrap_or([0; 8]));
                Vec3::new(f(0), f(1), f(2))
            })
            .collect();
        let faces = reader.faces("sub.faces", n)?;
        let sub = Mesh::new(vertices, faces).map_err(|e| err(Kind::Mesh(e)))?;
        let samples = reader.indices("samples", full_vertex_count)?;
        if samples.len() != n {
            return Err(err(Kind::Shape {
                name: "samples".into(),
                found: vec![samples.len()],
                expected: format!("[{n}]"),
            }));
        }
        let (gshape, gdata) = reader.tensor("geodesics", Dtype::F32)?;
        if gshape != [n, n] {
            return Err(err(Kind::Shape { name: "geodesics".into(), found: gshape, expected: format!("[{n}, {n}]") }));
        }
        let data = gdata.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        let geodesics = DistanceMatrix { n, data };
        let normalization = if normalized {
            let (shape, data) = reader.tensor("normalization", Dtype::F64)?;
            if shape != [4] {
                return Err(err(Kind::Shape { name: "normalization".into(), found: shape, expected: "[4]".into() }));
            }
            let x: Vec<f64> =
                data.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8]))).collect();
            Some(NormalizeParams { center: [x[0], x[1], x[2]], scale: x[3] })
        } else {
            None
        };
        let mut remeshings = Vec::with_capacity(n_remeshings);
        for k in 0..n_remeshings {
            let idx = reader.indices(&format!("remesh.{k}.idx"), n)?;
            let faces = reader.faces(&format!("remesh.{k}.faces"), idx.len())?;
            remeshings.push(Remeshing { idx, faces });
        }
        let expected = 4 + usize::from(normalized) + 2 * n_remeshings;
        if st.len() != expected {
            let known = |s: &str| {
                ["sub.vertices", "sub.faces", "samples", "geodesics"].contains(&s)
                    || (normalized && s == "normalization")
                    || (0..n_remeshings).any(|k| s == format!("remesh.{k}.idx") || s == format!("remesh.{k}.faces"))
            };
            let name = st.names().into_iter().find(|s| !known(s)).unwrap_or("?").to_string();
            return Err(err(Kind::UnexpectedTensor { name }));
        }
        Ok(Self { name, source_hash, params, full_vertex_count, normalization, sub, samples, remeshings, geodesics })
    }

    /// Consistency of the parts (the checks `from_bytes` makes on a file).
    fn check(&self, path: &Path) -> Result<(), ArtifactError> {
        let err = |kind| ArtifactError::new(path, kind);
        let n = self.sub.n_vertices();
        if self.samples.len() != n {
            return Err(err(Kind::Shape {
                name: "samples".into(),
                found: vec![self.samples.len()],
                expected: format!("[{n}]"),
            }));
        }
        if let Some((p, &i)) = self.samples.iter().enumerate().find(|(_, &i)| i as usize >= self.full_vertex_count) {
            return Err(err(Kind::IndexOutOfRange {
                name: "samples".into(),
                position: p,
                index: i as i64,
                bound: self.full_vertex_count,
            }));
        }
        if self.geodesics.n != n || self.geodesics.data.len() != n * n {
            let found = vec![self.geodesics.n, self.geodesics.data.len()];
            return Err(err(Kind::Shape { name: "geodesics".into(), found, expected: format!("[{n}, {n}]") }));
        }
        for (k, r) in self.remeshings.iter().enumerate() {
            if let Some((p, &i)) = r.idx.iter().enumerate().find(|(_, &i)| i as usize >= n) {
                return Err(err(Kind::IndexOutOfRange {
                    name: format!("remesh.{k}.idx"),
                    position: p,
                    index: i as i64,
                    bound: n,
                }));
            }
            let m = r.idx.len();
            if let Some((p, &i)) = r.faces.iter().flatten().enumerate().find(|(_, &i)| i as usize >= m) {
                return Err(err(Kind::IndexOutOfRange {
                    name: format!("remesh.{k}.faces"),
                    position: p,
                    index: i as i64,
                    bound: m,
                }));
            }
        }
        Ok(())
    }
}

/// Typed access to the tensors of one file.
struct Reader<'a, 'd> {
    st: &'a SafeTensors<'d>,
    path: &'a Path,
}

impl<'d> Reader<'_, 'd> {
    fn err(&self, kind: Kind) -> ArtifactError {
        ArtifactError::new(self.path, kind)
    }

    fn tensor(&self, name: &str, dtype: Dtype) -> Result<(Vec<usize>, &'d [u8]), ArtifactError> {
        let t: TensorView<'d> =
            self.st.tensor(name).map_err(|_| self.err(Kind::MissingTensor { name: name.to_string() }))?;
        if t.dtype() != dtype {
            let expected = match dtype {
                Dtype::F64 => "F64",
                Dtype::F32 => "F32",
                _ => "I64",
            };
            return Err(self.err(Kind::Dtype { name: name.into(), found: format!("{:?}", t.dtype()), expected }));
        }
        Ok((t.shape().to_vec(), t.data()))
    }

    /// Number of rows of a `(rows, cols)` tensor (or of a vector when `cols` is `None`).
    fn rows(&self, shape: &[usize], name: &str, cols: Option<usize>) -> Result<usize, ArtifactError> {
        match (shape, cols) {
            ([r, c], Some(k)) if *c == k => Ok(*r),
            ([r], None) => Ok(*r),
            _ => Err(self.err(Kind::Shape {
                name: name.into(),
                found: shape.to_vec(),
                expected: cols.map_or("[n]".into(), |k| format!("[rows, {k}]")),
            })),
        }
    }

    fn checked_indices(&self, name: &str, data: &[u8], bound: usize) -> Result<Vec<u32>, ArtifactError> {
        data.chunks_exact(8)
            .enumerate()
            .map(|(position, c)| {
                let index = i64::from_le_bytes(c.try_into().unwrap_or([0; 8]));
                if index < 0 || index as u64 >= bound as u64 {
                    Err(self.err(Kind::IndexOutOfRange { name: name.into(), position, index, bound }))
                } else {
                    Ok(index as u32)
                }
            })
            .collect()
    }

    /// A `(n)` I64 index vector with every entry in `0..bound`.
    fn indices(&self, name: &str, bound: usize) -> Result<Vec<u32>, ArtifactError> {
        let (shape, data) = self.tensor(name, Dtype::I64)?;
        self.rows(&shape, name, None)?;
        self.checked_indices(name, data, bound)
    }

    /// A `(F, 3)` I64 face tensor with every entry in `0..bound`.
    fn faces(&self, name: &str, bound: usize) -> Result<Vec<[u32; 3]>, ArtifactError> {
        let (shape, data) = self.tensor(name, Dtype::I64)?;
        self.rows(&shape, name, Some(3))?;
        let flat = self.checked_indices(name, data, bound)?;
        Ok(flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
    }
}
