//! Files at the edge of the program: state files (save/load), CSV tables, PNG frames and MP4
//! movies (feature `render`), Rerun recordings (feature `rrd`), extended-XYZ trajectories (OVITO),
//! and the cache of prepared states.

#[cfg(feature = "render")]
pub mod mp4;
pub mod plot;
pub mod png;
pub mod prepared;
#[cfg(feature = "rrd")]
pub mod rrd;
pub mod state_file;
pub mod table;
pub mod xyz;
