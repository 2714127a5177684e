//! `wec-top`: a live terminal view of a deployment (see `wec-top --help`).

fn main() -> std::process::ExitCode {
    wec_top::run::main()
}
