//! The remaining time the render's progress bar shows.
//!
//! indicatif's own `{eta}` divides the remaining steps by a rate smoothed twice with a 15 s
//! time constant. In a render of a few seconds that rate is mostly the first tiles', and
//! those (the rows of sky above a model) cost a fraction of the later ones: a 7 s render
//! showed "eta 2s" from 29 % to 77 %. [`Eta`] instead measures the rate over a trailing
//! window, a third of the time elapsed and at least [`MIN_WINDOW_S`], so it follows a change
//! of cost within half the time that led up to it, and does not shake from tile to tile.

use indicatif::ProgressState;
use indicatif::style::ProgressTracker;
use std::collections::VecDeque;
use std::time::Instant;

/// Shortest window of the rate, seconds: some dozens of tiles in a typical render.
pub const MIN_WINDOW_S: f64 = 1.0;

/// Progress seen so far: (seconds since the start, fraction done) at each update, from the
/// start's (0, 0).
#[derive(Clone, Debug)]
pub struct Eta {
    samples: VecDeque<(f64, f64)>,
}

impl Default for Eta {
    fn default() -> Eta {
        Eta {
            samples: VecDeque::from([(0.0, 0.0)]),
        }
    }
}

impl Eta {
    /// Notes that `done` (0..=1) of the work was finished `t` seconds after the start; times
    /// do not decrease.
    pub fn record(&mut self, t: f64, done: f64) {
        if self
            .samples
            .back()
            .is_some_and(|&(t0, d0)| t <= t0 || done < d0)
        {
            return;
        }
        self.samples.push_back((t, done));
        // Keep the last sample at or before the window's start: the start only moves forward
        // (t - max(MIN_WINDOW_S, t / 3) grows with t).
        let start = t - window(t);
        while self.samples.len() > 2 && self.samples[1].0 <= start {
            self.samples.pop_front();
        }
    }

    /// Seconds still to go after the last update, at the rate of the window before it; None
    /// before any progress was seen.
    pub fn remaining(&self) -> Option<f64> {
        let &(t, done) = self.samples.back()?;
        let start = t - window(t);
        let &(t0, d0) = self
            .samples
            .iter()
            .rev()
            .find(|s| s.0 <= start)
            .or(self.samples.front())?;
        let rate = (done - d0) / (t - t0);
        (rate > 0.0).then(|| (1.0 - done).max(0.0) / rate)
    }
}

fn window(t: f64) -> f64 {
    MIN_WINDOW_S.max(t / 3.0)
}

/// The `{eta}` of the render's template: [`Eta`] fed by indicatif's ticks.
#[derive(Clone, Debug, Default)]
pub struct EtaKey(Eta);

impl ProgressTracker for EtaKey {
    fn clone_box(&self) -> Box<dyn ProgressTracker> {
        Box::new(self.clone())
    }

    fn tick(&mut self, state: &ProgressState, _: Instant) {
        self.0
            .record(state.elapsed().as_secs_f64(), f64::from(state.fraction()));
    }

    fn reset(&mut self, _: &ProgressState, _: Instant) {
        self.0 = Eta::default();
    }

    fn write(&self, _: &ProgressState, w: &mut dyn std::fmt::Write) {
        let _ = match self.0.remaining() {
            None => write!(w, "?"),
            Some(s) if s < 60.0 => write!(w, "{:.0}s", s.ceil()),
            Some(s) => {
                let s = s.ceil() as u64;
                write!(w, "{}m {:02}s", s / 60, s % 60)
            }
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rounding of the rate's division and the sums of sample times (a few ulps of seconds).
    const ROUNDING_S: f64 = 1e-9;

    /// Feeds `tiles` tile completions, tile `i` finished at `time(i)`; returns the prediction
    /// and the truth after each.
    fn predictions(tiles: usize, time: impl Fn(usize) -> f64) -> Vec<(f64, f64, f64)> {
        let end = time(tiles);
        let mut eta = Eta::default();
        (1..=tiles)
            .map(|i| {
                let t = time(i);
                eta.record(t, i as f64 / tiles as f64);
                (t, eta.remaining().unwrap(), end - t)
            })
            .collect()
    }

    #[test]
    fn a_steady_render_is_predicted_exactly() {
        // 1024 tiles (512 x 512 in 16-pixel tiles) in 7 s.
        for (t, got, want) in predictions(1024, |i| 7.0 * i as f64 / 1024.0) {
            assert!(
                (got - want).abs() < ROUNDING_S,
                "at {t} s: {got} for {want}"
            );
        }
    }

    #[test]
    fn a_change_of_cost_is_followed_within_half_the_time_before_it() {
        // The defect's render: the first quarter of the tiles (sky) four times as cheap as
        // the rest, 7 s in all. Tiles cost 1 unit then 4; 256 + 768 * 4 = 3328 units.
        let unit = 7.0 / 3328.0;
        let time = |i: usize| unit * if i <= 256 { i } else { 256 + 4 * (i - 256) } as f64;
        let change = time(256);
        for (t, got, want) in predictions(1024, time) {
            // The window reaches back max(1 s, t / 3): past the change once both fit after it.
            if t - window(t) >= change {
                assert!(
                    (got - want).abs() < ROUNDING_S,
                    "at {t} s: {got} for {want}"
                );
            }
        }
        // At 77 % the window's estimate is right; elapsed over fraction done, the average
        // rate, is still more than 10 % short there, so the scenario tells the two apart.
        let (t, got, want) = predictions(1024, time)[788];
        assert!(
            (got - want).abs() < ROUNDING_S,
            "at {t} s: {got} for {want}"
        );
        let done = 789.0 / 1024.0;
        let average = t * (1.0 - done) / done;
        assert!(average < 0.9 * want, "{average} for {want}");
    }

    #[test]
    fn nothing_is_predicted_before_progress() {
        let mut eta = Eta::default();
        assert_eq!(eta.remaining(), None);
        eta.record(0.5, 0.0);
        assert_eq!(eta.remaining(), None);
    }
}
