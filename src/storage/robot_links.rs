//! The newest report of each robot's FRI link, as stored: the JSON its bridge sent and when.
//! What the JSON holds is the service's ([`crate::service::robot_link`]); storage keeps it whole.

/// A robot's link as its bridge last reported it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StoredLink {
    /// The report, JSON text.
    pub report: String,
    /// RFC 3339, UTC.
    pub reported_at: String,
}
