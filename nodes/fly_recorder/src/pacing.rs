//! Playback timing as pure functions of the bag time and a wall time passed in (rosbag2 keeps
//! all of it in one `PlayerClock`; so does this module). No clock is read here.

/// Bad playback settings.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PacingError {
    /// The rate is not a positive finite number.
    #[error("--rate {0} is out of range (a finite number > 0, e.g. 0.5 or 2)")]
    Rate(f64),
    /// The start offset is negative, not finite, or past the end of the bag.
    #[error(
        "--start-offset {offset_s} s is out of range (0 to the bag's duration {duration_s} s)"
    )]
    StartOffset { offset_s: f64, duration_s: f64 },
    /// The /clock rate is not a positive finite number.
    #[error("--clock {0} Hz is out of range (a finite number > 0)")]
    ClockHz(f64),
}

/// Checks a playback rate.
pub fn check_rate(rate: f64) -> Result<f64, PacingError> {
    if rate.is_finite() && rate > 0.0 {
        Ok(rate)
    } else {
        Err(PacingError::Rate(rate))
    }
}

/// Bag time at which playback starts: `start + offset`, checked against the bag's span.
pub fn start_time_ns(
    bag_start_ns: u64,
    bag_end_ns: u64,
    offset_s: f64,
) -> Result<u64, PacingError> {
    let duration_ns = bag_end_ns.saturating_sub(bag_start_ns);
    let err = PacingError::StartOffset {
        offset_s,
        duration_s: duration_ns as f64 * 1e-9,
    };
    if !offset_s.is_finite() || offset_s < 0.0 {
        return Err(err);
    }
    let offset_ns = (offset_s * 1e9).round() as u64;
    if offset_ns > duration_ns {
        return Err(err);
    }
    Ok(bag_start_ns + offset_ns)
}

/// Period of `/clock` publication in wall ns for `hz` at playback `rate` (bag time advances
/// `rate` times faster, so ticks are spaced in bag time by `1/hz * rate`).
pub fn clock_period_bag_ns(hz: f64, rate: f64) -> Result<u64, PacingError> {
    if !(hz.is_finite() && hz > 0.0) {
        return Err(PacingError::ClockHz(hz));
    }
    Ok(((1e9 / hz) * rate).round().max(1.0) as u64)
}

/// Maps bag time to wall time at a rate, with pause and resume.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlayerClock {
    rate: f64,
    bag_anchor_ns: u64,
    wall_anchor_ns: u64,
    paused: bool,
}

impl PlayerClock {
    /// Bag time `bag_ns` plays at wall time `wall_ns`; `rate` bag seconds per wall second.
    pub fn new(bag_ns: u64, wall_ns: u64, rate: f64) -> Result<Self, PacingError> {
        Ok(PlayerClock {
            rate: check_rate(rate)?,
            bag_anchor_ns: bag_ns,
            wall_anchor_ns: wall_ns,
            paused: false,
        })
    }

    /// The bag time at wall time `wall_ns` (frozen while paused).
    pub fn bag_now(&self, wall_ns: u64) -> u64 {
        if self.paused {
            return self.bag_anchor_ns;
        }
        let dt = wall_ns.saturating_sub(self.wall_anchor_ns) as f64 * self.rate;
        self.bag_anchor_ns + dt.round() as u64
    }

    /// Wall time at which bag time `bag_ns` is due (None while paused).
    pub fn wall_deadline(&self, bag_ns: u64) -> Option<u64> {
        if self.paused {
            return None;
        }
        let dt = bag_ns.saturating_sub(self.bag_anchor_ns) as f64 / self.rate;
        Some(self.wall_anchor_ns + dt.round() as u64)
    }

    /// How long to wait at `wall_ns` before publishing a message of bag time `bag_ns`
    /// (0 when due or late; None while paused).
    pub fn wait_ns(&self, bag_ns: u64, wall_ns: u64) -> Option<u64> {
        self.wall_deadline(bag_ns)
            .map(|d| d.saturating_sub(wall_ns))
    }

    /// Whether playback is paused.
    pub fn is_paused(&self) -> bool {
        self.paused
    }

    /// Freezes bag time at its value at `wall_ns`.
    pub fn pause(&mut self, wall_ns: u64) {
        if !self.paused {
            self.bag_anchor_ns = self.bag_now(wall_ns);
            self.wall_anchor_ns = wall_ns;
            self.paused = true;
        }
    }

    /// Continues from the frozen bag time at `wall_ns`.
    pub fn resume(&mut self, wall_ns: u64) {
        if self.paused {
            self.wall_anchor_ns = wall_ns;
            self.paused = false;
        }
    }

    /// Pause if playing, resume if paused (the space key).
    pub fn toggle(&mut self, wall_ns: u64) {
        if self.paused {
            self.resume(wall_ns)
        } else {
            self.pause(wall_ns)
        }
    }

    /// Changes the rate from `wall_ns` on without a jump in bag time.
    pub fn set_rate(&mut self, rate: f64, wall_ns: u64) -> Result<(), PacingError> {
        let rate = check_rate(rate)?;
        self.bag_anchor_ns = self.bag_now(wall_ns);
        self.wall_anchor_ns = wall_ns;
        self.rate = rate;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    #[test]
    fn double_rate_halves_the_wall_time() {
        let c = PlayerClock::new(100 * S, 5 * S, 2.0).unwrap();
        assert_eq!(c.wall_deadline(102 * S), Some(6 * S));
        assert_eq!(c.wait_ns(102 * S, 5 * S + S / 2), Some(S / 2));
        assert_eq!(
            c.wait_ns(102 * S, 7 * S),
            Some(0),
            "late messages go at once"
        );
        assert_eq!(c.bag_now(6 * S), 102 * S);
    }

    #[test]
    fn pause_freezes_bag_time_and_resume_continues_without_a_jump() {
        let mut c = PlayerClock::new(0, 0, 1.0).unwrap();
        c.toggle(3 * S);
        assert!(c.is_paused());
        assert_eq!(c.bag_now(10 * S), 3 * S);
        assert_eq!(c.wait_ns(4 * S, 10 * S), None);
        c.toggle(10 * S);
        assert_eq!(c.bag_now(11 * S), 4 * S);
        assert_eq!(c.wall_deadline(5 * S), Some(12 * S));
    }

    #[test]
    fn rate_change_keeps_bag_time_continuous() {
        let mut c = PlayerClock::new(0, 0, 1.0).unwrap();
        c.set_rate(0.5, 4 * S).unwrap();
        assert_eq!(c.bag_now(4 * S), 4 * S);
        assert_eq!(c.bag_now(6 * S), 5 * S);
        assert!(c.set_rate(0.0, 0).is_err());
    }

    #[test]
    fn bad_settings_name_the_range() {
        assert!(PlayerClock::new(0, 0, -1.0)
            .unwrap_err()
            .to_string()
            .contains("> 0"));
        assert!(check_rate(f64::NAN).is_err());
        let e = start_time_ns(10 * S, 12 * S, 3.0).unwrap_err().to_string();
        assert!(e.contains("0 to the bag's duration 2 s"), "{e}");
        assert_eq!(start_time_ns(10 * S, 12 * S, 1.5).unwrap(), 11 * S + S / 2);
        assert!(start_time_ns(0, S, -0.1).is_err());
        assert!(clock_period_bag_ns(0.0, 1.0).is_err());
    }

    #[test]
    fn clock_period_scales_with_rate() {
        assert_eq!(clock_period_bag_ns(100.0, 1.0).unwrap(), 10_000_000);
        assert_eq!(clock_period_bag_ns(100.0, 2.0).unwrap(), 20_000_000);
    }
}
