//! Progress bar on stderr: phase, ETA and the current piston force. Hidden when stderr is not a
//! terminal or with --quiet.

use dem::protocol::{Observer, Phase, Progress, Snapshot};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;

pub struct Bar {
    bar: ProgressBar,
    phase: Option<Phase>,
    pub quiet: bool,
    pub snapshots: Option<crate::simulate::VtkWriter>,
    pub checkpoints: Option<crate::simulate::Checkpoints>,
}

impl Bar {
    pub fn new(quiet: bool) -> Bar {
        let bar = ProgressBar::new(1);
        if quiet || !std::io::stderr().is_terminal() {
            bar.set_draw_target(ProgressDrawTarget::hidden());
        }
        bar.set_style(
            ProgressStyle::with_template(
                "{prefix:>8} [{elapsed_precise}] {wide_bar} {pos}/{len} steps, ETA {eta} {msg}",
            )
            .expect("valid template"),
        );
        Bar {
            bar,
            phase: None,
            quiet,
            snapshots: None,
            checkpoints: None,
        }
    }

    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

impl Observer for Bar {
    fn checkpoint_due(&mut self) -> bool {
        self.checkpoints.as_mut().map(|c| c.due()).unwrap_or(false)
    }

    fn interrupted(&self) -> bool {
        self.checkpoints.is_some() && crate::simulate::stop_requested()
    }

    fn checkpoint(&mut self, write: &mut dem::output::WriteFn<'_>) {
        if let Some(c) = self.checkpoints.as_mut() {
            c.write(write);
        }
    }

    fn progress(&mut self, p: &Progress) {
        if self.phase != Some(p.phase) {
            self.phase = Some(p.phase);
            self.bar.reset();
            self.bar.set_length(p.total);
            self.bar.set_prefix(match p.phase {
                Phase::Growth => "growth",
                Phase::Servo => "servo",
                Phase::Loading => "loading",
            });
        }
        self.bar.set_position(p.step);
        if p.phase == Phase::Loading {
            self.bar.set_message(format!("F = {:8.2} kN", p.force_kn));
        }
    }

    fn snapshot_every(&self) -> Option<u64> {
        self.snapshots.as_ref().map(|v| v.every)
    }

    fn snapshot(&mut self, s: &Snapshot) {
        if let Some(v) = self.snapshots.as_mut() {
            v.write(s);
        }
    }
}
