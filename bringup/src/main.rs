//! robot: the operator tool.
fn main() { eprintln!("robot: not implemented yet"); std::process::exit(2) }
