//! Prints the layer table of a preset: `cargo run --release -p foresee-net --example net_info -- paper`

fn main() {
    let name = std::env::args().nth(1).unwrap_or_else(|| "paper".into());
    match foresee_net::info(&name) {
        Ok(table) => print!("{table}"),
        Err(e) => eprintln!("{e}"),
    }
}
