//! Drawing options: how particles are coloured, and whether the force network is drawn.

use super::colormap::{self, Linear, OrientationMap};
use crate::measure::frame::ParticleShape;

pub use crate::scene::ColourMode;

/// Drawing options of one scene.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SceneStyle {
    /// Particle colours.
    pub colour: ColourMode,
    /// Draw the force network (the snapshot must carry it).
    pub forces: bool,
}

impl SceneStyle {
    /// The linear-light colour of a particle.
    pub fn colour_of(&self, p: &ParticleShape, map: &OrientationMap) -> Linear {
        if p.wall {
            return colormap::hex(colormap::WALL_SRGB);
        }
        match self.colour {
            ColourMode::Orientation => map.colour(p.dir[0], p.dir[1]),
            ColourMode::Contacts => colormap::contact_colour(p.contacts),
            ColourMode::None => colormap::hex(colormap::PLAIN_SRGB),
        }
    }

    /// The same as sRGB bytes.
    pub fn srgb_of(&self, p: &ParticleShape, map: &OrientationMap) -> [u8; 3] {
        let c = self.colour_of(p, map);
        let e = |v: f32| (colormap::linear_to_srgb(v) * 255.0).round() as u8;
        [e(c[0]), e(c[1]), e(c[2])]
    }
}
