mod augment;
mod evaluate;
mod keypoints;
mod match_pairs;
mod preprocess;
mod refine;
