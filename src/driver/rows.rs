//! One row type per output table — `timeseries.csv` ([`TimeseriesRow`]), `cycles.csv`
//! ([`CycleRow`]) and `halfcycles.csv` ([`HalfCycleRow`]) — each built from what the driver
//! produces (a [`Sample`], a [`CycleRecord`]). The column list is the struct: the CSV header,
//! the cells of a row and the read-back by column name (`--resume`) are all generated from it
//! by `row_type!` (below), so a column is added or renamed in one place.

use super::sampler::CycleRecord;
use crate::measure::cycle::CycleSample;
use crate::measure::instant::Sample;
use crate::measure::instant::ShearStress;

/// One field of a row as written: an integer, or a float (non-finite floats are written as
/// empty fields).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    /// An integer column.
    Int(u64),
    /// A float column.
    Float(f64),
}

/// A field type of a row: how it is written and read back from a float column (empty fields
/// read as NaN).
pub trait Field: Copy {
    /// The value as written.
    fn value(self) -> Value;
    /// The value read back.
    fn from_f64(v: f64) -> Self;
}

impl Field for u64 {
    fn value(self) -> Value {
        Value::Int(self)
    }
    fn from_f64(v: f64) -> Self {
        if v.is_finite() && v >= 0.0 { v as u64 } else { 0 }
    }
}

impl Field for f64 {
    fn value(self) -> Value {
        Value::Float(self)
    }
    fn from_f64(v: f64) -> Self {
        v
    }
}

/// A row of an output table.
pub trait Row: Sized {
    /// The column names, in order (the CSV header).
    const COLUMNS: &'static [&'static str];
    /// The row's values, in column order.
    fn values(&self) -> Vec<Value>;
    /// The row from a lookup of its columns by name.
    fn from_columns(column: impl Fn(&str) -> f64) -> Self;
}

/// Define a row struct whose field names are its columns, and its [`Row`] implementation.
macro_rules! row_type {
    ($(#[$m:meta])* pub struct $name:ident { $($(#[$fm:meta])* $field:ident : $ty:ty,)* }) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct $name { $($(#[$fm])* pub $field: $ty,)* }

        impl Row for $name {
            const COLUMNS: &'static [&'static str] = &[$(stringify!($field)),*];
            fn values(&self) -> Vec<Value> {
                vec![$(Field::value(self.$field)),*]
            }
            fn from_columns(column: impl Fn(&str) -> f64) -> Self {
                $name { $($field: Field::from_f64(column(stringify!($field))),)* }
            }
        }
    };
}

row_type! {
    /// A row of `timeseries.csv`: one sample.
    pub struct TimeseriesRow {
        /// Steps taken.
        step: u64,
        /// Time t (η_f/P).
        time: f64,
        /// Imposed strain γ(t).
        strain: f64,
        /// Accumulated strain γ_acc = ∫|γ̇| dt.
        accumulated_strain: f64,
        /// Shear rate γ̇ (P/η_f).
        shear_rate: f64,
        /// Packing fraction φ of the window.
        packing_fraction: f64,
        /// Contact number Z of the window.
        contact_number: f64,
        /// Z without rattlers.
        contact_number_nonrattler: f64,
        /// Nematic order S2.
        nematic_order: f64,
        /// Mean angle θ_{e·ŷ} (degrees).
        mean_angle_deg: f64,
        /// Contact stress σ_xx (P).
        sigma_xx: f64,
        /// Contact stress σ_xy.
        sigma_xy: f64,
        /// Contact stress σ_yy.
        sigma_yy: f64,
        /// Wall gap h (d̄).
        wall_gap: f64,
        /// Contact stress σ_yx.
        sigma_yx: f64,
        /// Shear force per length on the bottom wall.
        wall_shear_bottom: f64,
        /// Shear force per length on the top wall (sign flipped).
        wall_shear_top: f64,
    }
}

row_type! {
    /// A row of `cycles.csv`: one completed oscillation period.
    pub struct CycleRow {
        /// Cycles completed before this one.
        cycle: u64,
        /// γ_acc at the cycle's end.
        accumulated_strain: f64,
        /// J' of the cycle.
        viscous_number: f64,
        /// μ' (viscous part of μ*).
        mu_prime: f64,
        /// μ'' (elastic part).
        mu_double_prime: f64,
        /// |μ*|.
        mu_abs: f64,
        /// η'/η_f.
        eta_prime: f64,
        /// η''/η_f.
        eta_double_prime: f64,
        /// |η*|/η_f.
        eta_abs: f64,
        /// Shear-rate-averaged φ.
        packing_fraction: f64,
        /// Shear-rate-averaged Z.
        contact_number: f64,
        /// Shear-rate-averaged S2.
        nematic_order: f64,
    }
}

row_type! {
    /// A row of `halfcycles.csv`: the forward and backward half of one period.
    pub struct HalfCycleRow {
        /// Cycles completed before this one.
        cycle: u64,
        /// γ_acc at the cycle's end.
        accumulated_strain: f64,
        /// Mean |σ| over the forward half.
        forward_mean_abs_stress: f64,
        /// Mean |σ| over the backward half.
        backward_mean_abs_stress: f64,
        /// (forward − backward) / their mean.
        asymmetry: f64,
    }
}

impl From<&Sample> for TimeseriesRow {
    fn from(s: &Sample) -> Self {
        TimeseriesRow {
            step: s.step,
            time: s.time,
            strain: s.strain,
            accumulated_strain: s.accumulated_strain,
            shear_rate: s.shear_rate,
            packing_fraction: s.packing_fraction,
            contact_number: s.contact_number,
            contact_number_nonrattler: s.contact_number_nonrattler,
            nematic_order: s.nematic_order,
            mean_angle_deg: s.mean_angle_deg,
            sigma_xx: s.stress.xx,
            sigma_xy: s.stress.xy,
            sigma_yy: s.stress.yy,
            wall_gap: s.wall_gap,
            sigma_yx: s.stress.yx,
            wall_shear_bottom: s.wall_shear.0,
            wall_shear_top: s.wall_shear.1,
        }
    }
}

impl TimeseriesRow {
    /// What a cycle average needs of this sample, with the shear stress in `reading` (the one
    /// the run sampled with, [`Sample::shear_stress`]).
    pub fn cycle_sample(&self, reading: ShearStress) -> CycleSample {
        CycleSample {
            time: self.time,
            strain: self.strain,
            shear_rate: self.shear_rate,
            shear_stress: reading.of(self.sigma_xy, self.sigma_yx),
            packing_fraction: self.packing_fraction,
            contact_number: self.contact_number,
            nematic_order: self.nematic_order,
            mean_angle_deg: self.mean_angle_deg,
        }
    }
}

impl From<&CycleRecord<'_>> for CycleRow {
    fn from(r: &CycleRecord<'_>) -> Self {
        let c = &r.averages;
        CycleRow {
            cycle: r.index,
            accumulated_strain: r.at.accumulated_strain,
            viscous_number: c.viscous_number,
            mu_prime: c.mu_prime,
            mu_double_prime: c.mu_double_prime,
            mu_abs: c.mu_abs,
            eta_prime: c.eta_prime,
            eta_double_prime: c.eta_double_prime,
            eta_abs: c.eta_abs,
            packing_fraction: c.packing_fraction,
            contact_number: c.contact_number,
            nematic_order: c.nematic_order,
        }
    }
}

impl From<&CycleRecord<'_>> for HalfCycleRow {
    fn from(r: &CycleRecord<'_>) -> Self {
        HalfCycleRow {
            cycle: r.index,
            accumulated_strain: r.at.accumulated_strain,
            forward_mean_abs_stress: r.half.forward,
            backward_mean_abs_stress: r.half.backward,
            asymmetry: r.half.asymmetry,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_row_reads_back_from_its_own_columns() {
        let row = TimeseriesRow::from_columns(|name| {
            let k = TimeseriesRow::COLUMNS.iter().position(|c| *c == name).unwrap();
            if name == "step" { 12345.0 } else { 0.5 + k as f64 }
        });
        assert_eq!(row.step, 12345);
        assert_eq!(row.wall_shear_top, 0.5 + 16.0);
        let values = row.values();
        assert_eq!(values.len(), TimeseriesRow::COLUMNS.len());
        let back = TimeseriesRow::from_columns(|name| {
            let k = TimeseriesRow::COLUMNS.iter().position(|c| *c == name).unwrap();
            match values[k] {
                Value::Int(v) => v as f64,
                Value::Float(v) => v,
            }
        });
        assert_eq!(back, row);
    }
}
