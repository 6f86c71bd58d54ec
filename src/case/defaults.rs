//! Defaults that changed between builds. A checkpoint records the epoch of
//! the defaults its run started with (`EPOCH` then); a run resumed from it
//! keeps, for every key its case file does not set, the default of that
//! epoch, so that an upgrade does not change the physics mid-run
//! (`checkpoint::restore`). To take a new default, start afresh. Add an
//! entry here, and raise [`EPOCH`], whenever a default changes.

use super::CaseFile;

/// The epoch of this build's defaults: the number of changes below.
pub const EPOCH: u64 = 3;

/// One change of a default.
pub struct DefaultChange {
    /// The epoch from which the new default holds.
    pub epoch: u64,
    /// The table and key in the case file.
    pub table: &'static str,
    pub key: &'static str,
    /// The value before, as the case file would spell it, and when it changed.
    pub old: &'static str,
    pub since: &'static str,
    /// Whether the case is one the change affects.
    pub applies: fn(&CaseFile) -> bool,
    /// Sets the key to its old default.
    pub restore: fn(&mut CaseFile),
}

/// Every change of a default, oldest first.
pub const CHANGES: &[DefaultChange] = &[
    DefaultChange {
        epoch: 1,
        table: "pressure",
        key: "hydrostatic_rows",
        old: "false",
        since: "session 33",
        applies: |c| c.pressure.free_surface,
        restore: |c| c.pressure.hydrostatic_rows = false,
    },
    DefaultChange {
        epoch: 2,
        table: "walls",
        key: "no_penetration",
        old: "false",
        since: "session 34",
        applies: |c| c.pressure.free_surface,
        restore: |c| c.walls.no_penetration = Some(false),
    },
    DefaultChange {
        epoch: 3,
        table: "time",
        key: "positions",
        old: "\"central\"",
        since: "session 34",
        applies: |c| c.pressure.free_surface,
        restore: |c| c.time.positions = Some(super::model::PositionUpdate::Central),
    },
];

impl DefaultChange {
    /// `[table] key = old`, for messages.
    pub fn describe(&self) -> String {
        format!("[{}] {} = {} (the default until {})", self.table, self.key, self.old, self.since)
    }
}

/// Whether the case text sets `[table] key`. Text that does not parse sets nothing.
fn sets(text: &str, table: &str, key: &str) -> bool {
    let Ok(doc) = text.parse::<toml::Table>() else { return false };
    doc.get(table).and_then(|t| t.as_table()).is_some_and(|t| t.contains_key(key))
}

/// Gives `case` (read from `text`) the old default of every change after
/// `epoch` that applies to it and whose key `text` does not set. Returns
/// the changes so kept.
pub fn keep_old(case: &mut CaseFile, text: &str, epoch: u64) -> Vec<&'static DefaultChange> {
    let mut kept = Vec::new();
    for change in CHANGES.iter().filter(|c| c.epoch > epoch) {
        if (change.applies)(case) && !sets(text, change.table, change.key) {
            (change.restore)(case);
            kept.push(change);
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_epoch_counts_the_changes() {
        assert_eq!(EPOCH, CHANGES.len() as u64);
        for (k, c) in CHANGES.iter().enumerate() {
            assert_eq!(c.epoch, k as u64 + 1, "{}", c.describe());
        }
    }

    #[test]
    fn a_key_set_in_the_text_is_kept_as_set() {
        assert!(sets("[pressure]\nhydrostatic_rows = true\n", "pressure", "hydrostatic_rows"));
        assert!(!sets("[pressure]\nfree_surface = true\n", "pressure", "hydrostatic_rows"));
        assert!(!sets("hydrostatic_rows = true\n", "pressure", "hydrostatic_rows"));
    }
}
