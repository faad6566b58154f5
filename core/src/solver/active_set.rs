//! Interval deletion and addition (paper, "Adding and deleting intervals",
//! with the pitfall of the literal reading avoided).
//!
//! The search variables are the durations `d_i = |Δt_i| ≥ 0` with the signs
//! held fixed. Each input keeps a trailing interval of the opposite level,
//! starting at zero length; while it sits at zero and the step would push
//! it below, it is held out of the step (an active bound). An interior
//! interval that reaches zero is deleted and its now same-levelled
//! neighbours are merged.

use crate::schedule::{Arc, Schedule};
use crate::Error;

/// Deletes zero-length intervals, merges same-level neighbours and appends
/// a zero-length trailing interval of the opposite level to every input
/// (when capacity allows). `zero` is the length below which an interval
/// counts as zero.
pub fn tidy<const K: usize>(schedule: &Schedule<K>, zero: f64) -> Result<Schedule<K>, Error> {
    let mut cleaned = schedule.clone();
    for arc in cleaned.arcs_mut() {
        if arc.duration <= zero {
            arc.duration = 0.0;
        }
    }
    let merged = cleaned.normalized();
    let mut out = Schedule::new(schedule.inputs());
    for j in 0..schedule.inputs() {
        let arcs = merged.arcs_of(j);
        let Some(last) = arcs.last() else {
            return Err(Error::InvalidSchedule {
                reason: "every interval of an input shrank to zero length",
            });
        };
        for arc in arcs {
            out.push(*arc)?;
        }
        // Without room for the trailing interval the search goes on with
        // the intervals it has.
        let _ = out.push(Arc {
            input: j,
            level: last.level.opposite(),
            duration: 0.0,
        });
    }
    Ok(out)
}

/// The intervals the step may move: every interval of positive length, and
/// a zero-length one unless `held[i]`.
pub fn free_mask<const K: usize>(schedule: &Schedule<K>, held: &[bool; K]) -> [bool; K] {
    let mut free = [false; K];
    for (i, arc) in schedule.arcs().iter().enumerate() {
        free[i] = arc.duration > 0.0 || !held[i];
    }
    free
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tidy_deletes_merges_and_adds_trailing() {
        let s = Schedule::<8>::from_signed(&[-1.0, 2.0, -1e-15, 3.0]).unwrap();
        let t = tidy(&s, 1e-12).unwrap();
        let signed: std::vec::Vec<f64> = t.signed(0).collect();
        assert_eq!(signed.len(), 3);
        assert_eq!(&signed[..2], &[-1.0, 5.0]);
        assert_eq!(t.arcs()[2].duration, 0.0);
        assert_eq!(t.arcs()[2].level, crate::Level::Lower);
    }
}
