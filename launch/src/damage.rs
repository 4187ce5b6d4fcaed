//! What the commands that read a recording whole (`uwbnav evaluate`, `latency`, `diff`) do
//! with one that is not intact, said by each in the same words.
//!
//! A damaged recording (records that fail their checks: a flipped bit, a torn write) is
//! refused unless the user passes `--allow-damaged`; then the command reads every record
//! that checks. A truncated one (it stops without its summary: a recorder killed mid-file)
//! is read up to where it stops when the command accepts that: always, for the figures a
//! missing end cannot falsify (`evaluate`, `latency`), with `--allow-truncated` for `diff`.
//! Either way the command says on standard error which file, what is wrong with it and
//! what it does instead, and points at `uwbnav recover`, which rebuilds an intact file.

use std::path::Path;

use anyhow::{Result, bail};
use uwbnav_recording::Recording;

/// What a command accepts besides a complete, intact recording.
#[derive(Debug, Clone, Copy, Default)]
pub struct Accept {
    /// A truncated recording: what is readable before it stops.
    pub truncated: bool,
    /// A damaged (or truncated) recording: every record that checks.
    pub damaged: bool,
}

/// Refuse `rec` (read from `file`) when it is damaged or truncated in a way the command
/// `who` does not `accept`; else say on standard error what the command reads of it. `doing`
/// names what the command does, as a verb and its -ing form: `("compare", "comparing")`.
pub fn check(
    rec: &Recording,
    file: &Path,
    who: &str,
    (verb, ing): (&str, &str),
    accept: Accept,
) -> Result<()> {
    let f = file.display();
    if let Some(d) = rec.damage_summary() {
        if !accept.damaged {
            bail!(
                "{f} is damaged ({d}): `uwbnav recover` rebuilds an intact file from it, or \
                 pass --allow-damaged to {verb} every record that checks"
            );
        }
        eprintln!("uwbnav {who}: {f} is damaged ({d}): {ing} every record that checks");
    }
    if let Some(t) = &rec.truncation {
        let at = format!(
            "{f} is truncated at byte {} of {} ({})",
            t.offset, t.file_len, t.reason
        );
        if !(accept.truncated || accept.damaged) {
            bail!(
                "{at}: `uwbnav recover` rebuilds an indexed file from it, or pass \
                 --allow-truncated to {verb} what is readable"
            );
        }
        eprintln!(
            "uwbnav {who}: {at}: {ing} its {} complete chunks",
            rec.chunks
        );
    }
    Ok(())
}
