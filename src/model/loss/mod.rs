//! Training losses (spec §4): ARAP path energy (with a batched 3×3 SVD custom op), alignment, geodesic.
