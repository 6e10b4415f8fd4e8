mod edgeconv_sparse;
mod edgeconv_tiled;
mod fast_exp;
mod fill;
mod gemm;
mod segment_max;
mod split_k;
