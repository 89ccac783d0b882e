//! The integration tests, one binary (one link of wgpu, eframe and rerun instead of one per file).
//! Each module is one former `tests/*.rs` file; run one with `cargo test --release --test it MODULE::`.

mod common;

mod accuracy;
mod contact_solver;
mod determinism;
mod dump;
mod free_particle;
mod measurements;
mod outputs;
mod packing;
mod pair_list;
mod run_command;
mod stability;
mod sweep;
mod torques;
mod two_body;
mod viewer_protocol;
mod viewer_window;
