//! Files at the edge of the program: state files (save/load), and the run outputs.

pub mod state_file;
pub mod table;
