//! Helpers shared by the engine's physics tests.

use dem::contact::ContactParams;
use dem::ledger::Zones;

/// A zone layout for small test boxes (the zones only split the ledger).
pub const ZONES: Zones = Zones {
    ring_edges: [0.04, 0.07],
    band_edges: [-0.1, 0.1],
};

/// Linear contact with stiffness k (normal and shear), friction mu, damping ratio beta.
pub fn params(beta: f64, mu: f64, k: f64) -> ContactParams {
    ContactParams {
        kn: k,
        ks: k,
        friction: mu,
        damping_ratio: beta,
        rolling_friction: 0.0,
    }
}
