//! Software rendering of meshes to images (orthographic z-buffer), for checks and reports.
