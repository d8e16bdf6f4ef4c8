fn main() { eprintln!("rt-loop: not implemented yet"); std::process::exit(2) }
