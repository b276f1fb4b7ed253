//! What one [`Slam::update`](super::Slam::update) did: per observation its gated candidates,
//! its pairing or why it was rejected ([`ObservationOutcome`], [`RejectReason`]), and the map
//! changes of the update in order ([`MapChange`]), all in one [`UpdateReport`].

use crate::map::LineId;
use nalgebra::Vector2;

/// Why an observation was not matched to a map line.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum RejectReason {
    /// The map is empty.
    NoCandidate,
    /// Every map line failed the χ² gate; `best_nis` is the smallest NIS seen.
    OutsideGate {
        /// Smallest NIS over all map lines.
        best_nis: f64,
    },
    /// Some map line passed the gate but its segment does not overlap the observed one.
    NoOverlap {
        /// NIS of the best such line.
        best_nis: f64,
    },
    /// Outside the match gate of a line it overlaps, but inside the new-line band
    /// ([`GatingConfig::new_line_probability`](super::GatingConfig::new_line_probability)): neither fused nor made a new line.
    NearMiss {
        /// NIS against that line.
        best_nis: f64,
    },
    /// Individually compatible with some line, but left out of the jointly compatible
    /// hypothesis (JCBB): treated as spurious, creates no line.
    NotJointlyCompatible {
        /// NIS of its best individual candidate.
        best_nis: f64,
    },
    /// Unmatched and shorter than [`NewLineConfig::min_length`](super::NewLineConfig::min_length): no line created.
    TooShort,
    /// Non-finite numbers or a covariance that is not positive definite.
    InvalidObservation,
    /// The update with this pairing failed numerically (innovation covariance not positive
    /// definite); the observation was not used.
    NumericalFailure,
}

/// What happened to one observation in an update.
#[derive(Debug, PartialEq)]
pub struct ObservationOutcome {
    /// Index into [`Extraction::segments`](crate::features::Extraction::segments).
    pub index: usize,
    /// The map line it was fused into.
    pub matched: Option<LineId>,
    /// Its innovation against the matched line, before the update (rad, m).
    pub innovation: Option<Vector2<f64>>,
    /// Its NIS against the matched line.
    pub nis: Option<f64>,
    /// Why it was not matched.
    pub rejected: Option<RejectReason>,
    /// The line it created, when unmatched.
    pub created: Option<LineId>,
    /// The map lines that passed its individual gate (χ² and segment overlap) with their NIS,
    /// smallest NIS first; empty when it had none (see `rejected`). With a recovery
    /// ([`UpdateReport::recovered`]) these are the candidates of the retry.
    pub candidates: Vec<(LineId, f64)>,
}

impl Clone for ObservationOutcome {
    fn clone(&self) -> Self {
        ObservationOutcome {
            index: self.index,
            matched: self.matched,
            innovation: self.innovation,
            nis: self.nis,
            rejected: self.rejected,
            created: self.created,
            candidates: self.candidates.clone(),
        }
    }

    /// Reuses `candidates`' allocation (the per-step record copies every update's report).
    fn clone_from(&mut self, source: &Self) {
        // Destructured, so that a new field cannot be forgotten here.
        let ObservationOutcome { index, matched, innovation, nis, rejected, created, candidates } = source;
        (self.index, self.matched, self.innovation, self.nis) = (*index, *matched, *innovation, *nis);
        (self.rejected, self.created) = (*rejected, *created);
        self.candidates.clone_from(candidates);
    }
}

/// One change of the map in an update, in the order the update made them. Replaying a report's
/// [`UpdateReport::changes`] on the map of the previous update — insert the lines named by
/// `Created` and `Updated` with their state read from the filter after the update, remove
/// `Merged::from` and `Dropped` — gives [`Slam::lines`](super::Slam::lines) after it. A line created in an update may
/// be merged away or dropped later in the same list; every line named by `Created` or `Updated`
/// and not removed after it exists after the update.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MapChange {
    /// A new line (state augmentation).
    Created(LineId),
    /// A line's estimate, covariance, segment or observation count changed (in the full EKF
    /// every correlated line moves with an update).
    Updated(LineId),
    /// `from` was fused into `into` and no longer exists.
    Merged {
        /// The line that was removed.
        from: LineId,
        /// The line that was kept.
        into: LineId,
    },
    /// A line was removed: seen through, explained by a better-known wall, or a duplicate.
    Dropped(LineId),
}

/// The result of one [`Slam::update`](super::Slam::update). Ids are those assigned during the update: a line named
/// in `observations` or `new_lines` may have been merged away or removed in the same update
/// (see `merged` and `removed`).
#[derive(Debug, PartialEq, Default)]
pub struct UpdateReport {
    /// One entry per extracted segment, in order.
    pub observations: Vec<ObservationOutcome>,
    /// Lines created by this update.
    pub new_lines: Vec<LineId>,
    /// Merges (kept, removed): the second was fused into the first and no longer exists.
    pub merged: Vec<(LineId, LineId)>,
    /// Lines dropped by the contradiction rule ([`DropConfig`](super::DropConfig)) or as
    /// duplicates of a better line ([`MergeConfig::duplicate_distance`](super::MergeConfig::duplicate_distance)).
    pub removed: Vec<LineId>,
    /// True when this update inflated the pose covariance to recover from an odometry failure
    /// (see [`RecoveryConfig`](super::RecoveryConfig)).
    pub recovered: bool,
    /// The map changes of this update, in order (see [`MapChange`] for how to replay them).
    pub changes: Vec<MapChange>,
}

impl Clone for UpdateReport {
    fn clone(&self) -> Self {
        UpdateReport {
            observations: self.observations.clone(),
            new_lines: self.new_lines.clone(),
            merged: self.merged.clone(),
            removed: self.removed.clone(),
            recovered: self.recovered,
            changes: self.changes.clone(),
        }
    }

    /// Reuses every list's allocation, the observations' candidate lists too.
    fn clone_from(&mut self, source: &Self) {
        let UpdateReport { observations, new_lines, merged, removed, recovered, changes } = source;
        self.observations.clone_from(observations);
        self.new_lines.clone_from(new_lines);
        self.merged.clone_from(merged);
        self.removed.clone_from(removed);
        self.recovered = *recovered;
        self.changes.clone_from(changes);
    }
}

impl UpdateReport {
    /// Number of observations fused into existing lines.
    #[must_use]
    pub fn num_matched(&self) -> usize {
        self.observations.iter().filter(|o| o.matched.is_some()).count()
    }

    /// Number of observations that were valid (finite, with a usable covariance).
    #[must_use]
    pub fn num_valid(&self) -> usize {
        self.observations.iter().filter(|o| o.rejected != Some(RejectReason::InvalidObservation)).count()
    }

    /// Whether the association was healthy: no recovery, and at least half the valid
    /// observations paired (the drop rule and the end trim act only then).
    #[must_use]
    pub fn healthy(&self) -> bool {
        !self.recovered && 2 * self.num_matched() >= self.num_valid()
    }
}
