//! The one progress display of every long step (simulate, run, figures, optimize): a bar on stderr when it
//! is a terminal; otherwise (a file, a pipe, a CI log) one line at every tenth of the work, with the rate
//! and the time left, so `| tee` and CI logs show that something is happening.
use std::io::IsTerminal;
use std::time::Instant;

/// Progress of one step, in `unit`s (frames, messages, iterations).
#[derive(Debug)]
pub struct Progress {
    label: String,
    unit: &'static str,
    bar: Option<indicatif::ProgressBar>,
    started: Instant,
    /// Tenths already reported (line mode).
    reported: u64,
}

impl Progress {
    /// Starts showing `label`.
    pub fn new(label: impl Into<String>, unit: &'static str) -> Self {
        let label = label.into();
        let bar = std::io::stderr().is_terminal().then(|| {
            let template = format!("{{msg}} [{{bar:40}}] {{pos}}/{{len}} {unit} ({{per_sec}}, eta {{eta}})");
            let style = indicatif::ProgressStyle::with_template(&template)
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> ");
            let bar = indicatif::ProgressBar::new(0).with_style(style);
            bar.set_message(label.clone());
            bar
        });
        Progress { label, unit, bar, started: Instant::now(), reported: 0 }
    }

    /// `done` of `total` units are finished.
    pub fn set(&mut self, done: u64, total: u64) {
        if let Some(bar) = &self.bar {
            bar.set_length(total);
            bar.set_position(done);
            return;
        }
        if total == 0 {
            return;
        }
        let tenths = (done.min(total) * 10 / total).min(10);
        if tenths > self.reported {
            self.reported = tenths;
            eprintln!("{}", self.line(done, total));
        }
    }

    /// The line printed at each tenth.
    fn line(&self, done: u64, total: u64) -> String {
        let elapsed = self.started.elapsed().as_secs_f64();
        let rate = done as f64 / elapsed.max(1e-9);
        let left = if done > 0 { (total - done.min(total)) as f64 / rate } else { f64::NAN };
        format!(
            "cogmap: {}: {:3}% ({done}/{total} {}, {:.0} s, {rate:.0} {}/s, {left:.0} s left)",
            self.label,
            done * 100 / total,
            self.unit,
            elapsed,
            self.unit
        )
    }

    /// Removes the bar (line mode has printed its last line at 100 %).
    pub fn finish(self) {
        if let Some(bar) = self.bar {
            bar.finish_and_clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_mode_reports_each_tenth_once() {
        let mut p = Progress { label: "x".into(), unit: "frames", bar: None, started: Instant::now(), reported: 0 };
        let mut tenths = Vec::new();
        for done in 0..=1000 {
            let before = p.reported;
            p.set(done, 1000);
            if p.reported != before {
                tenths.push(p.reported);
            }
        }
        assert_eq!(tenths, (1..=10).collect::<Vec<_>>());
        let l = p.line(250, 1000);
        assert!(l.starts_with("cogmap: x:  25% (250/1000 frames,"), "{l}");
    }
}
