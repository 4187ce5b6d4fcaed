//! `uwbnav topic list|echo|hz`: the topics of a running pipeline, their samples, their rates.
//!
//! Each joins the pipeline as a pure observer ([`crate::observe`]) and ends by itself when the
//! run ends. Rates and jitter come from the publishers' own `publish_mono_ns` stamps and
//! `seq` numbers, so they are the pipeline's, whatever this command's own scheduling: a
//! sample this observer's queue dropped (it is read every 10 ms) shortens no interval and is
//! counted from the `seq` gap.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Result, bail};
use uwbnav_recording::AnySample;

use crate::observe::{AnyInput, Observer, to_json, type_of};

/// Look into the topics of a running pipeline, as its owner.
///
/// `list` shows each topic with its type, its rate and its publishers and subscribers;
/// `echo` prints each sample as one JSON line; `hz` prints the rate and the jitter. They are
/// pure observers: no publisher notifies or waits for them, and they detach when the run
/// ends. Without --domain they look into the one pipeline running.
///
/// Exit codes: 0 done (the run ended, the duration passed, Ctrl-C), 1 `echo --once` saw no
/// sample before the run ended, 2 no such pipeline, an unknown topic, or a usage error.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub command: Sub,
}

/// What to look at.
#[derive(Debug, clap::Subcommand)]
pub enum Sub {
    /// The topics of the pipeline: type, rate (measured over --window), publishers,
    /// subscribers.
    List {
        #[command(flatten)]
        domain: DomainArg,
        /// Measure the rates over this long, s.
        #[arg(long, value_name = "S", default_value_t = 1.0)]
        window: f64,
    },
    /// Print each sample of TOPIC as one JSON line (its fields, names as text).
    Echo {
        /// The topic (`uwbnav topic list` shows them), e.g. estimate/pose.
        topic: String,
        #[command(flatten)]
        domain: DomainArg,
        /// Print the next sample and exit.
        #[arg(long)]
        once: bool,
    },
    /// The rate of TOPIC and the jitter of its period, every second and at the end.
    Hz {
        /// The topic, e.g. estimate/pose.
        topic: String,
        #[command(flatten)]
        domain: DomainArg,
        /// Stop after this long, s (default: when the run ends, or on Ctrl-C).
        #[arg(long, value_name = "S")]
        duration: Option<f64>,
    },
}

/// The pipeline to look into.
#[derive(Debug, clap::Args)]
pub struct DomainArg {
    /// The pipeline's domain (the launch's --domain). Default: the one pipeline running.
    #[arg(long, value_name = "NAME")]
    pub domain: Option<String>,
}

/// Seconds within (0, 24 h], or an error naming `flag`.
fn seconds(flag: &str, s: f64) -> Result<Duration> {
    if !(s.is_finite() && s > 0.0 && s <= 86_400.0) {
        bail!("bad {flag} {s}: expected seconds, 0 < S <= 86400");
    }
    Ok(Duration::from_secs_f64(s))
}

/// Run the command.
pub fn main(args: Args) -> Result<ExitCode> {
    match args.command {
        Sub::List { domain, window } => {
            list(domain.domain.as_deref(), seconds("--window", window)?)
        }
        Sub::Echo {
            topic,
            domain,
            once,
        } => echo(domain.domain.as_deref(), &topic, once),
        Sub::Hz {
            topic,
            domain,
            duration,
        } => {
            let d = duration.map(|d| seconds("--duration", d)).transpose()?;
            hz(domain.domain.as_deref(), &topic, d)
        }
    }
}

fn list(domain: Option<&str>, window: Duration) -> Result<ExitCode> {
    let mut obs = Observer::join(domain, "topic-list")?;
    let mut inputs: Vec<(&str, Result<AnyInput>)> = obs
        .live_topics()
        .into_iter()
        .map(|t| (t, obs.subscribe(t)))
        .collect();
    let mut rates: Vec<Rate> = inputs.iter().map(|_| Rate::default()).collect();
    let t0 = Instant::now();
    while t0.elapsed() < window && obs.tick() {
        for ((_, input), rate) in inputs.iter_mut().zip(rates.iter_mut()) {
            if let Ok(input) = input {
                input.poll(|s| rate.add(&s))?;
            }
        }
    }
    let secs = t0.elapsed().as_secs_f64();
    println!(
        "domain {} ({}), rates over {secs:.1} s",
        obs.live.domain, obs.live.owner
    );
    println!(
        "{:<16} {:<32} {:>9} {:>4} {:>4}",
        "TOPIC", "TYPE", "RATE Hz", "PUB", "SUB"
    );
    for ((topic, input), rate) in inputs.iter().zip(rates) {
        match input {
            Ok(input) => {
                let (p, s) = input.ports();
                println!(
                    "{topic:<16} {:<32} {:>9.1} {p:>4} {:>4}",
                    type_of(topic),
                    rate.hz(p <= 1),
                    // not counting this observer
                    s.saturating_sub(1)
                );
            }
            Err(e) => println!("{topic:<16} {:<32} {e:#}", type_of(topic)),
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn echo(domain: Option<&str>, topic: &str, once: bool) -> Result<ExitCode> {
    let mut obs = Observer::join(domain, "topic-echo")?;
    let mut input = obs.subscribe(topic)?;
    let domain = obs.live.domain.clone();
    // the lines are printed by a thread of their own: a reader slower than the topic (a
    // pager, a full pipe) holds up the printing, never the observer, which detaches when
    // the run ends whatever the terminal does; what it has not printed yet is printed after
    let (lines, printed) = std::sync::mpsc::channel::<String>();
    let printer = std::thread::spawn(move || {
        let mut n = 0u64;
        for line in printed {
            println!("{line}");
            n += 1;
        }
        n
    });
    let result = (|| -> Result<()> {
        loop {
            let mut done = false;
            input.poll(|s| {
                if !done {
                    // the printer ends only when this sender goes
                    let _ = lines.send(to_json(&s).to_string());
                    done = once;
                }
            })?;
            if done || !obs.tick() {
                return Ok(());
            }
        }
    })();
    drop(input);
    drop(obs);
    drop(lines);
    let printed = printer.join().unwrap_or(0);
    result?;
    if once && printed == 0 {
        eprintln!(
            "uwbnav topic echo: no sample of {topic} before the run of domain {domain} ended"
        );
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

/// The periods of a topic, from the publishers' stamps.
#[derive(Debug, Default)]
struct Rate {
    /// Samples seen.
    n: u64,
    /// The first and the last publish stamp, ns.
    first_ns: u64,
    last_ns: u64,
    /// Intervals between consecutive samples of the same publisher (no seq gap), ns.
    periods: Vec<f64>,
    last_seq: Option<u64>,
    first_seq: u64,
}

impl Rate {
    fn add(&mut self, s: &AnySample) {
        let h = s.header();
        if self.n == 0 {
            self.first_ns = h.publish_mono_ns;
            self.first_seq = h.seq;
        } else if self.last_seq.is_some_and(|q| h.seq == q + 1) {
            self.periods
                .push(h.publish_mono_ns.saturating_sub(self.last_ns) as f64);
        }
        self.n += 1;
        self.last_ns = h.publish_mono_ns;
        self.last_seq = Some(h.seq);
    }

    /// Samples per second between the first and the last publish stamp: of the one
    /// publisher (`single`), counted by `seq`, so that what this observer missed counts; of
    /// every publisher of the topic otherwise. 0 with fewer than two samples.
    fn hz(&self, single: bool) -> f64 {
        let span = self.last_ns.saturating_sub(self.first_ns);
        let intervals = if single {
            self.last_seq.unwrap_or(0).saturating_sub(self.first_seq)
        } else {
            self.n.saturating_sub(1)
        };
        if self.n < 2 || span == 0 {
            0.0
        } else {
            intervals as f64 * 1e9 / span as f64
        }
    }

    /// `rate ... Hz` with the period's mean, jitter (standard deviation), min and max.
    fn line(&self, topic: &str) -> String {
        if self.periods.is_empty() {
            return format!("{topic}: {} sample(s), no period yet", self.n);
        }
        let m = self.periods.len() as f64;
        let mean = self.periods.iter().sum::<f64>() / m;
        let var = self.periods.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / m;
        let (lo, hi) = self
            .periods
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), p| {
                (lo.min(*p), hi.max(*p))
            });
        format!(
            "{topic}: period {:.2} ms, jitter {:.3} ms (std), min {:.2} ms, max {:.2} ms, {} \
             samples; rate {:.2} Hz",
            mean * 1e-6,
            var.sqrt() * 1e-6,
            lo * 1e-6,
            hi * 1e-6,
            self.n,
            1e9 / mean
        )
    }
}

fn hz(domain: Option<&str>, topic: &str, duration: Option<Duration>) -> Result<ExitCode> {
    let mut obs = Observer::join(domain, "topic-hz")?;
    let mut input = obs.subscribe(topic)?;
    let single = input.ports().0 <= 1;
    let mut rate = Rate::default();
    let t0 = Instant::now();
    let mut shown = Instant::now();
    loop {
        input.poll(|s| rate.add(&s))?;
        if duration.is_some_and(|d| t0.elapsed() >= d) || !obs.tick() {
            break;
        }
        if shown.elapsed() >= Duration::from_secs(1) {
            shown = Instant::now();
            println!("{}", rate.line(topic));
        }
    }
    input.poll(|s| rate.add(&s))?;
    println!("{}", rate.line(topic));
    if single && input.missed() > 0 {
        println!(
            "({} sample(s) passed this observer: its queue was full; the pipeline's own \
             subscribers are not affected)",
            input.missed()
        );
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;
    use uwbnav_types::samples::{Header, PoseEstimate};

    fn estimate(seq: u64, publish_ms: u64) -> AnySample {
        AnySample::Estimate(PoseEstimate {
            header: Header {
                seq,
                publish_mono_ns: publish_ms * 1_000_000,
                ..Header::default()
            },
            ..Default::default()
        })
    }

    #[test]
    fn the_rate_is_the_publishers_and_a_gap_makes_no_period() {
        let mut r = Rate::default();
        for (seq, ms) in [(0, 1000), (1, 1100), (2, 1200), (4, 1400), (5, 1500)] {
            r.add(&estimate(seq, ms));
        }
        // 0→1, 1→2, 4→5: three periods of 100 ms; 2→4 skipped a sample
        assert_eq!(r.periods.len(), 3);
        let line = r.line("estimate/pose");
        assert!(line.ends_with("rate 10.00 Hz"), "{line}");
        assert!(line.contains("jitter 0.000 ms"), "{line}");
        assert!(line.contains("5 samples"), "{line}");
        assert!(Rate::default().line("x").contains("no period yet"));
        // five periods in 500 ms by seq; four samples' intervals counted by samples
        assert!((r.hz(true) - 10.0).abs() < 1e-9, "{}", r.hz(true));
        assert!((r.hz(false) - 8.0).abs() < 1e-9, "{}", r.hz(false));
        assert_eq!(Rate::default().hz(true), 0.0);
    }

    #[test]
    fn durations_outside_their_range_are_refused() {
        assert!(seconds("--duration", 0.0).is_err());
        assert!(seconds("--duration", f64::NAN).is_err());
        assert!(seconds("--duration", 1e9).is_err());
        assert_eq!(
            seconds("--window", 1.5).unwrap(),
            Duration::from_millis(1500)
        );
    }
}
