mod cache;
mod eigen;
mod laplacian;
mod zoomout;
