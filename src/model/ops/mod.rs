//! The network's custom candle ops (CPU, f32 and f64), one op per file with its backward and,
//! where there is one, its slow reference (`*_reference`, candle ops only, any device).
//!
//! candle has no scatter-max, and a chain of small candle ops costs one allocation, one memory
//! pass and, in the backward, one zero-filled gradient buffer per op, mostly on the calling
//! thread; each op here does its stage in one parallel pass over `super::kernels`.
//!
//! | op | forward | backward |
//! |---|---|---|
//! | [`segment_max`] | out_i = max_{e→i} M_e (0 if no edge) | gradient to the first argmax |
//! | [`gather_diff_relu`] | D_e = relu(x_src − x_dst) | scatter ± to both endpoints |
//! | [`edge_hidden`] | H_e = relu(P_{e mod E_P} + u_dst) | mask, segment sum, frame sum |
//! | [`fused_edge_conv`] | the whole fast EdgeConv | written out by hand |
//! | [`packed_edge_weights`] | the fused EdgeConv's weight operand | unpacks onto the two weights |
//! | [`vertex_max_concat`] | [h, max_c h, p] | first maximal channel |
//! | [`add_bias`] | x + 1bᵀ | column sums in one row-major pass |
//! | [`relu_parallel`] | relu(x) | g ∘ 1[x > 0] |
//! | [`softmax_rows`] | row softmax of scale·S | scale·Π∘(g − Σ_row g∘Π) |
//! | [`soft_map`] | softmax_rows(σ·A Bᵀ) in one node | as above, then ∂A, ∂B |
//! | [`normalize_rows`] | f / ‖f‖ per row | (∂y − y ⟨y, ∂y⟩) / ‖f‖ |
//!
//! Backward helpers without autograd: `column_sum`, `add_masked`, `add_assign`.
//!
//! Ties in a max send the whole gradient to the first maximal edge in CSR order (as PyG with
//! torch_scatter does); the graph is deduplicated, so ties are between distinct messages only.
//! All inputs must be contiguous (the wrappers make them so). Off the CPU (and on the CPU with
//! `NEUROMORPH_PORTABLE_OPS=1`, see `kernels::portable`) the ops with a candle-op fallback run it,
//! and the network runs its reference path (see `network::NeuroMorph`), which calls none of the
//! others: every CPU kernel checks that it is not on that path.

#[doc(hidden)]
pub mod add_assign;
mod add_bias;
mod add_masked;
mod column_sum;
mod edge_hidden;
mod edgeconv;
#[doc(hidden)]
pub mod edgeconv_weights;
mod gather_diff_relu;
#[doc(hidden)]
pub mod normalize_rows;
#[doc(hidden)]
pub mod relu;
mod segment_max;
#[doc(hidden)]
pub mod soft_map;
#[doc(hidden)]
pub mod softmax_rows;
#[doc(hidden)]
pub mod vertex_max_concat;

pub use add_bias::add_bias;
pub use edge_hidden::edge_hidden;
pub use edgeconv::fused_edge_conv;
pub use edgeconv_weights::{packed_edge_weights, Collapse};
pub use gather_diff_relu::gather_diff_relu;
pub use normalize_rows::{normalize_rows, normalize_rows_reference};
pub use relu::relu_parallel;
pub use segment_max::{segment_max, segment_max_reference};
pub use soft_map::soft_map;
pub use softmax_rows::softmax_rows;
pub use vertex_max_concat::vertex_max_concat;

// The backward kernels on their own, for the unit tests that check them against the tiled fusion.
#[doc(hidden)]
pub use edge_hidden::edge_hidden_bwd;
#[doc(hidden)]
pub use gather_diff_relu::gather_diff_relu_bwd;
