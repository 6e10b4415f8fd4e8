mod artifact;
mod shape;
