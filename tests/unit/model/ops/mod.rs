mod add_assign;
mod edgeconv_weights;
mod normalize_rows;
mod relu;
mod soft_map;
mod softmax_rows;
mod vertex_max_concat;
