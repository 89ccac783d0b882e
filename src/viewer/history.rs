//! The viewer's observer of `arrest run`'s sampler: appends every sample to the plot history
//! (thinned two to one beyond a cap, so a long session keeps a bounded history), fits the
//! relaxation of the cycle-averaged S2 once enough cycles exist, keeps the last sample for the
//! overlay, and logs to the optional Rerun recording.

use super::protocol::History;
use crate::core::Evaluated;
#[cfg(feature = "rrd")]
use crate::driver::frame_info;
use crate::driver::{CycleRecord, Observer};
#[cfg(feature = "rrd")]
use crate::measure::frame::{CaptureOptions, FrameSnapshot};
use crate::measure::instant::Sample;
use crate::measure::relaxation::{Relaxation, fit_exponential};
use crate::scene::Preset;
use anyhow::Result;
use std::sync::Arc;

/// Most samples kept in full; older ones are thinned two to one beyond this.
const HISTORY_CAP: usize = 12_000;
/// Cycles needed before fitting the relaxation.
const MIN_FIT_CYCLES: usize = 5;

/// The viewer's observer of the shared sampler: the plot history, the relaxation fit of the
/// cycle-averaged S2, the last sample (for the overlay), and the optional Rerun recording.
pub(super) struct HistoryObserver<'a> {
    pub(super) preset: &'a Preset,
    pub(super) label: &'a str,
    pub(super) history: &'a mut Arc<History>,
    pub(super) relaxation: &'a mut Option<Relaxation>,
    pub(super) last_sample: &'a mut Option<Sample>,
    /// Frames logged to the recording every 0.1 of accumulated strain.
    #[cfg_attr(not(feature = "rrd"), allow(dead_code))]
    pub(super) next_rrd_frame: &'a mut f64,
    #[cfg(feature = "rrd")]
    pub(super) rrd: &'a Option<(crate::io::rrd::RrdRecorder, String)>,
    #[cfg(feature = "rrd")]
    pub(super) map: &'a crate::render::colormap::OrientationMap,
}

impl Observer for HistoryObserver<'_> {
    fn sample(&mut self, system: Evaluated<'_>, _index: u64, s: &Sample) -> Result<()> {
        let h = Arc::make_mut(self.history);
        h.accumulated_strain.push(s.accumulated_strain);
        h.strain.push(s.strain);
        h.nematic_order.push(s.nematic_order);
        h.mean_angle_deg.push(s.mean_angle_deg);
        h.packing_fraction.push(s.packing_fraction);
        h.contact_number.push(s.contact_number);
        h.stress_ratio.push(s.shear_stress / crate::core::units::PRESSURE);
        if h.len() > HISTORY_CAP {
            thin(h);
        }
        #[cfg(feature = "rrd")]
        if let Some((r, prefix)) = self.rrd {
            r.log_sample(prefix, s)?;
            if s.accumulated_strain + 1e-12 >= *self.next_rrd_frame {
                *self.next_rrd_frame = s.accumulated_strain + 0.1;
                let style = crate::render::SceneStyle::default();
                let info = frame_info(self.preset, self.label, &system, s);
                let f = FrameSnapshot::capture(system, CaptureOptions::default(), info);
                r.log_frame(prefix, s, &f, |k| style.srgb_of(&f.particles[k], self.map))?;
            }
        }
        #[cfg(not(feature = "rrd"))]
        let _ = (system, self.preset, self.label);
        *self.last_sample = Some(*s);
        Ok(())
    }

    fn cycle(&mut self, r: &CycleRecord<'_>) -> Result<()> {
        let (s, c) = (r.at, &r.averages);
        let h = Arc::make_mut(self.history);
        h.cycle_nematic_order.push([s.accumulated_strain, c.nematic_order]);
        h.cycle_mean_angle.push([s.accumulated_strain, c.mean_angle_deg]);
        #[cfg(feature = "rrd")]
        if let Some((rec, prefix)) = self.rrd {
            rec.log_cycle(prefix, s.step, s.time, s.accumulated_strain, c)?;
        }
        if h.cycle_nematic_order.len() >= MIN_FIT_CYCLES {
            let (x, y): (Vec<f64>, Vec<f64>) =
                h.cycle_nematic_order.iter().map(|p| (p[0], p[1])).unzip();
            let fit = fit_exponential(&x, &y);
            *self.relaxation = fit.resolved.then_some(fit);
        }
        Ok(())
    }
}

/// Halve the resolution of the older half of the history (the newest samples stay whole, for
/// the Lissajous loop).
fn thin(h: &mut History) {
    let half = h.len() / 2;
    for v in [
        &mut h.accumulated_strain,
        &mut h.strain,
        &mut h.nematic_order,
        &mut h.mean_angle_deg,
        &mut h.packing_fraction,
        &mut h.contact_number,
        &mut h.stress_ratio,
    ] {
        let recent = v.split_off(half);
        let old: Vec<f64> = v.iter().step_by(2).copied().collect();
        *v = old;
        v.extend(recent);
    }
}
