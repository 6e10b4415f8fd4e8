mod io;
mod topology;
mod trimesh;
