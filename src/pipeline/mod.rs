//! The staged pipeline: TOML spec, stages, manifest, caching and resume. The only layer that knows the output folder layout.
