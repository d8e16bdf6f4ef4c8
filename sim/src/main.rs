fn main() { eprintln!("sim: not implemented yet"); std::process::exit(2) }
