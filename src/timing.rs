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

thread_local! {
    /// The spans entered on this thread and not yet exited, with their start
    /// (spans are guards: they exit in reverse order, on the thread that
    /// entered them). A stack that keeps its capacity: entering a span
    /// allocates nothing, where the span's extensions boxed each start, the
    /// only allocations of a weakly compressible step.
    static ENTERED: std::cell::RefCell<Vec<(Id, Instant)>> = const { std::cell::RefCell::new(Vec::new()) };
}

impl<S> Layer<S> for PhaseTimer
where
    S: Subscriber + for<'a> LookupSpan<'a>,
{
    fn on_new_span(&self, _attrs: &Attributes<'_>, _id: &Id, _ctx: Context<'_, S>) {}

    fn on_enter(&self, id: &span::Id, _ctx: Context<'_, S>) {
        ENTERED.with(|st| st.borrow_mut().push((id.clone(), Instant::now())));
    }

    fn on_exit(&self, id: &span::Id, ctx: Context<'_, S>) {
        // The latest entry of this span: the top of the stack, unless spans
        // exited out of order.
        let start = ENTERED.with(|st| {
            let mut st = st.borrow_mut();
            st.iter().rposition(|(e, _)| e == id).map(|i| st.remove(i).1)
        });
        if let (Some(span), Some(t0)) = (ctx.span(id), start) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use tracing_subscriber::layer::SubscriberExt;

    /// Nested spans, a span entered again, and spans exited out of order
    /// (entered, then exited in the order they were entered) are all timed.
    #[test]
    fn nested_repeated_and_out_of_order_spans_are_timed() {
        let table = PhaseTable::default();
        let subscriber = tracing_subscriber::registry().with(PhaseTimer { table: table.clone() });
        tracing::subscriber::with_default(subscriber, || {
            for _ in 0..3 {
                let _outer = tracing::info_span!("outer").entered();
                let _inner = tracing::info_span!("inner").entered();
                std::thread::sleep(Duration::from_millis(1));
            }
            let (a, b) = (tracing::info_span!("first"), tracing::info_span!("second"));
            let ga = a.enter();
            let gb = b.enter();
            drop(ga);
            drop(gb);
        });
        let t = table.snapshot();
        assert_eq!(t["outer"].calls, 3);
        assert_eq!(t["inner"].calls, 3);
        assert!(t["outer"].total >= t["inner"].total && t["inner"].total >= Duration::from_millis(3), "{t:?}");
        assert_eq!((t["first"].calls, t["second"].calls), (1, 1), "{t:?}");
        ENTERED.with(|st| assert!(st.borrow().is_empty(), "entries left on the stack"));
    }
}
