mod graph;
mod kernels;
mod ops;
