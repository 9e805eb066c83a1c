//! servo-sim CLI.
fn main() {}
