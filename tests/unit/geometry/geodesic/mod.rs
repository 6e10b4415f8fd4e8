mod fast_marching;
mod matrix;
