//! Time per phase from `tracing` spans: a small `Layer` that adds up the busy
//! time of every span by name (enter → exit), for the table printed at the end
//! of a run and for `bench`.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tracing::span::{Attributes, Id};
use tracing::{Subscriber, span};
use tracing_subscriber::layer::{Context, Layer};
use tracing_subscriber::registry::LookupSpan;

#[derive(Clone, Copy, Debug, Default)]
pub struct PhaseTime {
    pub calls: u64,
    pub total: Duration,
    pub max: Duration,
}

/// Shared table of phase times, filled by [`PhaseTimer`].
#[derive(Clone, Default)]
pub struct PhaseTable(Arc<Mutex<BTreeMap<&'static str, PhaseTime>>>);

impl PhaseTable {
    pub fn snapshot(&self) -> BTreeMap<&'static str, PhaseTime> {
        self.0.lock().map(|m| m.clone()).unwrap_or_default()
    }

    pub fn reset(&self) {
        if let Ok(mut m) = self.0.lock() {
            m.clear();
        }
    }

    /// The table as text: phase, calls, total, share, mean.
    pub fn render(&self) -> String {
        let snap = self.snapshot();
        let total: Duration = snap.values().map(|p| p.total).sum();
        let mut s = format!("{:<14} {:>9} {:>11} {:>7} {:>11}\n", "phase", "calls", "total s", "share", "mean µs");
        for (name, p) in &snap {
            let share = if total.is_zero() { 0.0 } else { p.total.as_secs_f64() / total.as_secs_f64() };
            let mean = if p.calls == 0 { 0.0 } else { p.total.as_secs_f64() * 1e6 / p.calls as f64 };
            s += &format!(
                "{name:<14} {:>9} {:>11.3} {:>6.1}% {:>11.1}\n",
                p.calls,
                p.total.as_secs_f64(),
                100.0 * share,
                mean
            );
        }
        s
    }
}

/// The layer. Spans are per phase per step, never per particle (~0.4 µs each).
pub struct PhaseTimer {
    pub table: PhaseTable,
}

struct Entered(Instant);

impl<S> Layer<S> for PhaseTimer
where
    S: Subscriber + for<'a> LookupSpan<'a>,
{
    fn on_new_span(&self, _attrs: &Attributes<'_>, _id: &Id, _ctx: Context<'_, S>) {}

    fn on_enter(&self, id: &span::Id, ctx: Context<'_, S>) {
        if let Some(span) = ctx.span(id) {
            span.extensions_mut().replace(Entered(Instant::now()));
        }
    }

    fn on_exit(&self, id: &span::Id, ctx: Context<'_, S>) {
        if let Some(span) = ctx.span(id) {
            let start = span.extensions_mut().remove::<Entered>();
            if let Some(Entered(t0)) = start {
                let d = t0.elapsed();
                if let Ok(mut m) = self.table.0.lock() {
                    let e = m.entry(span.name()).or_default();
                    e.calls += 1;
                    e.total += d;
                    e.max = e.max.max(d);
                }
            }
        }
    }
}
