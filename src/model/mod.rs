//! The NeuroMorph network (spec §2–3) and its losses (spec §4), in candle. Depends only on `math` and candle.

pub mod loss;
pub mod optim;
