mod loss_terms;
mod rng;
mod schedule;
mod val_error;
