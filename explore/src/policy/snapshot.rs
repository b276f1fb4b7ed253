//! What the explorer reads of the SLAM state: one [`MapSnapshot`] per update (pose, covariance,
//! map lines, corner links, and the chains built from them at most once). The explorer never
//! holds the filter itself, so any estimator (or a replayed run) can drive it. Entry points:
//! [`MapSnapshot::from_slam`], [`MapSnapshot::chains_with`].

use nalgebra::Matrix3;
use smartrob_slam::chain::{build_chains_with_sides, Chain, ChainConfig, SideCoverage};
use smartrob_slam::filter::Slam;
use smartrob_slam::map::{LineId, MapLine};
use smartrob_slam::Pose2;
use std::cell::OnceCell;

/// The SLAM estimate and map at one update, as the explorer sees it.
#[derive(Debug, Clone)]
pub struct MapSnapshot {
    /// Robot pose, map frame.
    pub pose: Pose2,
    /// Pose covariance (x, y, φ): m², m·rad, rad².
    pub covariance: Matrix3<f64>,
    /// The map lines, sorted by id.
    pub lines: Vec<MapLine>,
    /// Pairs of lines an extracted corner linked (smaller id first).
    pub links: Vec<(LineId, LineId)>,
    /// Rules for joining lines into chains.
    pub chain_config: ChainConfig,
    chains: OnceCell<Vec<Chain>>,
}

impl MapSnapshot {
    /// A snapshot from its parts.
    #[must_use]
    pub fn new(
        pose: Pose2,
        covariance: Matrix3<f64>,
        lines: Vec<MapLine>,
        links: Vec<(LineId, LineId)>,
        chain_config: ChainConfig,
    ) -> Self {
        MapSnapshot { pose, covariance, lines, links, chain_config, chains: OnceCell::new() }
    }

    /// The filter's current estimate and map. Chains are not built here but on first use.
    #[must_use]
    pub fn from_slam(slam: &Slam) -> Self {
        MapSnapshot::new(slam.pose(), slam.pose_covariance(), slam.lines(), slam.corner_links(), slam.config().chain)
    }

    /// The σ of the map's heading that its lines give together, radians: `(Σ 1/σ²_α)^-½` over
    /// the lines' marginal α variances (each line alone fixes the heading to its σ_α). It treats
    /// the lines as independent, which is optimistic where the filter correlates them (two
    /// lines of one wall count twice); a line of zero variance makes it 0, non-finite or
    /// negative variances are left out, and it is infinite without lines.
    #[must_use]
    pub fn heading_sigma(&self) -> f64 {
        let information: f64 = self
            .lines
            .iter()
            .map(|l| l.covariance[(0, 0)])
            .filter(|v| v.is_finite() && *v >= 0.0)
            .map(|v| 1.0 / v)
            .sum();
        if information > 0.0 {
            information.sqrt().recip()
        } else {
            f64::INFINITY
        }
    }

    /// The chains and open ends of this snapshot, with the thin-wall tips that `sides` closes
    /// ([`build_chains_with_sides`]). Built on the first call; later calls return the same chains
    /// whatever they pass (one snapshot serves one step of one explorer).
    #[must_use]
    pub fn chains_with(&self, sides: &SideCoverage) -> &[Chain] {
        self.chains.get_or_init(|| build_chains_with_sides(&self.lines, &self.links, sides, &self.chain_config))
    }
}
