//! Per-shape preprocessing (spec §1): normalise, decimate with a vertex map, random remeshings, geodesic matrix, and the artifact format.
