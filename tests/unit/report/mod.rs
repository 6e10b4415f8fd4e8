mod colormap;
mod history;
mod mesh_svg;
mod plots;
mod training;
