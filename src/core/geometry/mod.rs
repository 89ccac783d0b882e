//! Geometry: the ellipse shape, the broad phase (cell list and Verlet pair list with a skin) and
//! the narrow phase (exact overlap, normal and contact point of two ellipses, and of two discs).
//!
//! Nothing here knows about forces or time: it answers "do these two shapes overlap, by how much,
//! along which normal, and where".

pub mod broad_phase;
pub mod ellipse;
pub mod narrow_phase;

pub use ellipse::Ellipse;
pub use narrow_phase::{ContactGeometry, PairWarmStart};
