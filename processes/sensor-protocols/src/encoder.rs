//! uwbnav's wheel-encoder line protocol, and ticks to (v, ω).
//!
//! # The protocol
//! The encoder board prints one ASCII line per sample, at any rate (uwbnav's encoder-reader
//! publishes odometry every Ts from the samples it has):
//!
//! ```text
//! ENC,<device_time_us>,<left_ticks>,<right_ticks>[*<checksum>]
//! ENC,1234567,40211,40388*5C
//! ```
//!
//! - `device_time_us`: the board's clock in microseconds, an unsigned 32-bit counter that
//!   wraps (every 71.6 minutes);
//! - `left_ticks`, `right_ticks`: the wheels' cumulative tick counters, unsigned, wrapping at
//!   `2^counter_bits` (16 or 32 on common boards), counting up when the wheel drives the robot
//!   forward;
//! - `*<checksum>` (optional): two hex digits, the XOR of every byte before the `*`. When
//!   present it must match.
//!
//! # Ticks to velocities
//! With `ticks_per_rev`, `wheel_radius` r and `wheel_base` b, the distance per tick is
//! `2πr / ticks_per_rev`; between two samples the wheels travel `d_l`, `d_r` in `Δt`, so
//! `v = (d_l + d_r) / (2 Δt)` and `ω = (d_r - d_l) / (b Δt)`. Tick and time differences are
//! taken modulo their counter width, as signed numbers, so wrap-around is invisible.
//! A sample with the same or an earlier device time, or implying a wheel speed above
//! `max_wheel_speed`, is rejected (counted by the caller), never turned into a NaN or a spike.

/// One encoder sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EncoderSample {
    /// Device time, µs (wrapping u32).
    pub time_us: u32,
    /// Left counter.
    pub left: u64,
    /// Right counter.
    pub right: u64,
}

/// Why a line or a sample was rejected.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum EncoderError {
    /// Not an `ENC` line, or a field is missing or not a number.
    #[error("malformed encoder line")]
    Malformed,
    /// The checksum does not match.
    #[error("checksum mismatch")]
    Checksum,
    /// A counter does not fit the configured counter width.
    #[error("tick counter wider than the configured counter_bits")]
    CounterWidth,
    /// Same device time as the previous sample.
    #[error("duplicate device timestamp")]
    Duplicate,
    /// Device time went backwards.
    #[error("device timestamp went backwards")]
    Backwards,
    /// Implied wheel speed above the limit.
    #[error("odometry spike: wheel speed {0:.1} m/s above the limit")]
    Spike(f64),
}

/// Parse one line (without its line end).
pub fn parse_enc(line: &str) -> Result<EncoderSample, EncoderError> {
    let line = line.trim();
    let body = match line.split_once('*') {
        Some((body, sum)) => {
            let want = u8::from_str_radix(sum.trim(), 16).map_err(|_| EncoderError::Malformed)?;
            if sum.trim().len() != 2 {
                return Err(EncoderError::Malformed);
            }
            let got = body.bytes().fold(0u8, |a, b| a ^ b);
            if got != want {
                return Err(EncoderError::Checksum);
            }
            body
        }
        None => line,
    };
    let mut f = body.split(',');
    if f.next() != Some("ENC") {
        return Err(EncoderError::Malformed);
    }
    let time_us: u32 = f
        .next()
        .and_then(|s| s.parse().ok())
        .ok_or(EncoderError::Malformed)?;
    let left: u64 = f
        .next()
        .and_then(|s| s.parse().ok())
        .ok_or(EncoderError::Malformed)?;
    let right: u64 = f
        .next()
        .and_then(|s| s.parse().ok())
        .ok_or(EncoderError::Malformed)?;
    if f.next().is_some() {
        return Err(EncoderError::Malformed);
    }
    Ok(EncoderSample {
        time_us,
        left,
        right,
    })
}

/// Checksum of a line body: the XOR of its bytes (for devices and fakes that print lines).
pub fn checksum(body: &str) -> u8 {
    body.bytes().fold(0, |a, b| a ^ b)
}

/// The robot's wheels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelGeometry {
    /// Ticks per wheel revolution.
    pub ticks_per_rev: f64,
    /// Wheel radius, m.
    pub wheel_radius: f64,
    /// Distance between the wheels, m.
    pub wheel_base: f64,
    /// Width of the tick counters, bits (1-64).
    pub counter_bits: u32,
    /// Largest plausible wheel speed, m/s; above it a sample is a spike.
    pub max_wheel_speed: f64,
}

impl WheelGeometry {
    /// Distance a wheel travels per tick, m: `2πr / ticks_per_rev` (the one place this
    /// scale is computed: the odometer and the motor board's commands share it).
    pub fn metres_per_tick(&self) -> f64 {
        2.0 * std::f64::consts::PI * self.wheel_radius / self.ticks_per_rev
    }

    /// The geometry of a launch file's `[robot]` (validated there: present and positive
    /// wherever wheels are read or driven), with counters `counter_bits` wide.
    pub fn of_launch_file(
        lf: &uwbnav_types::LaunchFile,
        counter_bits: u32,
    ) -> Result<Self, MissingKey> {
        let need = |v: Option<f64>, key: &'static str| v.ok_or(MissingKey(key));
        Ok(Self {
            ticks_per_rev: need(lf.robot.ticks_per_rev, "robot.ticks_per_rev")?,
            wheel_radius: need(lf.robot.wheel_radius, "robot.wheel_radius")?,
            wheel_base: need(lf.robot.wheel_base, "robot.wheel_base")?,
            counter_bits,
            max_wheel_speed: lf.robot.max_wheel_speed,
        })
    }
}

/// A wheel-geometry key the launch file does not set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{0} is not set")]
pub struct MissingKey(pub &'static str);

/// Mean forward and turn rate over the interval between two samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelRates {
    /// Forward speed, m/s.
    pub v: f64,
    /// Turn rate, rad/s.
    pub omega: f64,
    /// Interval, s.
    pub dt: f64,
}

impl WheelRates {
    /// Distance the robot's centre travelled over the interval, m (`v·dt`, the mean of the
    /// wheels' travels).
    pub fn distance(&self) -> f64 {
        self.v * self.dt
    }

    /// Heading change over the interval, rad (`ω·dt`).
    pub fn turn(&self) -> f64 {
        self.omega * self.dt
    }
}

/// Turns successive samples into rates.
#[derive(Debug, Clone)]
pub struct Odometer {
    geometry: WheelGeometry,
    prev: Option<EncoderSample>,
}

fn signed_diff(now: u64, prev: u64, bits: u32) -> i64 {
    if bits >= 64 {
        return now.wrapping_sub(prev) as i64;
    }
    let modulus = 1u64 << bits;
    let d = now.wrapping_sub(prev) & (modulus - 1);
    if d >= modulus / 2 {
        d as i64 - modulus as i64
    } else {
        d as i64
    }
}

impl Odometer {
    /// An odometer that has seen no sample.
    pub fn new(geometry: WheelGeometry) -> Self {
        Self {
            geometry,
            prev: None,
        }
    }

    /// Forget the previous sample (after a reopen).
    pub fn reset(&mut self) {
        self.prev = None;
    }

    /// Feed a sample: `Ok(None)` for the first one, `Ok(Some(rates))` afterwards.
    pub fn update(&mut self, s: EncoderSample) -> Result<Option<WheelRates>, EncoderError> {
        let g = self.geometry;
        if g.counter_bits < 64 && (s.left >> g.counter_bits != 0 || s.right >> g.counter_bits != 0)
        {
            return Err(EncoderError::CounterWidth);
        }
        let Some(prev) = self.prev else {
            self.prev = Some(s);
            return Ok(None);
        };
        let dt_us = s.time_us.wrapping_sub(prev.time_us) as i32;
        if dt_us == 0 {
            return Err(EncoderError::Duplicate);
        }
        if dt_us < 0 {
            return Err(EncoderError::Backwards);
        }
        self.prev = Some(s);
        let dt = dt_us as f64 * 1e-6;
        let per_tick = g.metres_per_tick();
        let dl = signed_diff(s.left, prev.left, g.counter_bits) as f64 * per_tick;
        let dr = signed_diff(s.right, prev.right, g.counter_bits) as f64 * per_tick;
        let fastest = dl.abs().max(dr.abs()) / dt;
        if !fastest.is_finite() || fastest > g.max_wheel_speed {
            return Err(EncoderError::Spike(fastest));
        }
        Ok(Some(WheelRates {
            v: 0.5 * (dl + dr) / dt,
            omega: (dr - dl) / (g.wheel_base * dt),
            dt,
        }))
    }
}

/// The wheel rates of the samples between two publications, accumulated: their mean
/// weighted by interval, over the sum of their intervals.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RateWindow {
    v_dt: f64,
    omega_dt: f64,
    dt: f64,
    samples: u32,
}

impl RateWindow {
    /// Add the rates of one sample's interval.
    pub fn add(&mut self, r: WheelRates) {
        self.v_dt += r.v * r.dt;
        self.omega_dt += r.omega * r.dt;
        self.dt += r.dt;
        self.samples += 1;
    }

    /// Samples accumulated.
    pub fn samples(&self) -> u32 {
        self.samples
    }

    /// The mean rates over the window, and start a new one; `None` when it is empty.
    pub fn take(&mut self) -> Option<WheelRates> {
        let out = (self.samples > 0 && self.dt > 0.0).then(|| WheelRates {
            v: self.v_dt / self.dt,
            omega: self.omega_dt / self.dt,
            dt: self.dt,
        });
        *self = Self::default();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::G;
    use proptest::prelude::*;

    fn line(t: u32, l: u64, r: u64) -> String {
        let body = format!("ENC,{t},{l},{r}");
        format!("{body}*{:02X}", checksum(&body))
    }

    #[test]
    fn parses_with_and_without_checksum() {
        assert_eq!(
            parse_enc("ENC,10,20,30").unwrap(),
            EncoderSample {
                time_us: 10,
                left: 20,
                right: 30
            }
        );
        assert_eq!(parse_enc(&line(1, 2, 3)).unwrap().right, 3);
        let mut bad = line(1, 2, 3);
        bad.replace_range(4..5, "7");
        assert_eq!(parse_enc(&bad), Err(EncoderError::Checksum));
        for s in [
            "",
            "ENC",
            "ENC,1,2",
            "ENC,1,2,3,4",
            "ENC,-1,2,3",
            "ENC,a,b,c",
            "ENC,1,2,3*",
            "ENC,1,2,3*XYZ",
            "XXX,1,2,3",
        ] {
            assert!(parse_enc(s).is_err(), "{s}");
        }
    }

    #[test]
    fn straight_and_turning_rates() {
        let mut o = Odometer::new(G);
        assert_eq!(o.update(parse_enc(&line(0, 100, 100)).unwrap()), Ok(None));
        // 100 ticks each in 0.1 s: 2π·0.05/1000·100 = 0.0314 m -> 0.314 m/s
        let r = o
            .update(parse_enc(&line(100_000, 200, 200)).unwrap())
            .unwrap()
            .unwrap();
        assert!((r.v - 0.1 * std::f64::consts::PI).abs() < 1e-12 && r.omega.abs() < 1e-12);
        let r = o
            .update(parse_enc(&line(200_000, 200, 300)).unwrap())
            .unwrap()
            .unwrap();
        assert!((r.omega - 0.0314159265 / 0.3 / 0.1).abs() < 1e-6);
    }

    #[test]
    fn counters_and_clock_wrap_around() {
        let mut o = Odometer::new(G);
        o.update(EncoderSample {
            time_us: u32::MAX - 50_000,
            left: 65_500,
            right: 65_530,
        })
        .unwrap();
        let r = o
            .update(EncoderSample {
                time_us: 50_000 - 1,
                left: 64,
                right: 94,
            })
            .unwrap()
            .unwrap();
        assert!((r.dt - 0.1).abs() < 1e-9);
        assert!((r.v - 0.1 * std::f64::consts::PI).abs() < 1e-9, "{r:?}");
        // driving backwards across zero
        let mut o = Odometer::new(G);
        o.update(EncoderSample {
            time_us: 0,
            left: 10,
            right: 10,
        })
        .unwrap();
        let r = o
            .update(EncoderSample {
                time_us: 100_000,
                left: 65_446,
                right: 65_446,
            })
            .unwrap()
            .unwrap();
        assert!((r.v + 0.1 * std::f64::consts::PI).abs() < 1e-9, "{r:?}");
    }

    #[test]
    fn bad_samples_are_rejected() {
        let mut o = Odometer::new(G);
        o.update(EncoderSample {
            time_us: 1000,
            left: 0,
            right: 0,
        })
        .unwrap();
        assert_eq!(
            o.update(EncoderSample {
                time_us: 1000,
                left: 1,
                right: 1
            }),
            Err(EncoderError::Duplicate)
        );
        assert_eq!(
            o.update(EncoderSample {
                time_us: 900,
                left: 1,
                right: 1
            }),
            Err(EncoderError::Backwards)
        );
        assert!(matches!(
            o.update(EncoderSample {
                time_us: 2000,
                left: 30_000,
                right: 0
            }),
            Err(EncoderError::Spike(_))
        ));
        assert_eq!(
            o.update(EncoderSample {
                time_us: 3000,
                left: 1 << 20,
                right: 0
            }),
            Err(EncoderError::CounterWidth)
        );
    }

    #[test]
    fn a_window_averages_its_samples_by_interval() {
        let mut w = RateWindow::default();
        assert_eq!(w.take(), None);
        w.add(WheelRates {
            v: 1.0,
            omega: 0.0,
            dt: 0.03,
        });
        w.add(WheelRates {
            v: 0.0,
            omega: 2.0,
            dt: 0.01,
        });
        assert_eq!(w.samples(), 2);
        let r = w.take().unwrap();
        assert!((r.v - 0.75).abs() < 1e-12 && (r.omega - 0.5).abs() < 1e-12);
        assert!((r.dt - 0.04).abs() < 1e-12);
        assert_eq!(w, RateWindow::default());
    }

    proptest! {
        #[test]
        fn never_panics(s in ".{0,80}") {
            let _ = parse_enc(&s);
        }
        #[test]
        fn rates_are_finite(samples in prop::collection::vec((any::<u32>(), 0u64..65536, 0u64..65536), 1..50)) {
            let mut o = Odometer::new(G);
            for (t, l, r) in samples {
                if let Ok(Some(w)) = o.update(EncoderSample { time_us: t, left: l, right: r }) {
                    prop_assert!(w.v.is_finite() && w.omega.is_finite() && w.dt > 0.0);
                }
            }
        }
    }
}
