mod quadric;
mod rule;
